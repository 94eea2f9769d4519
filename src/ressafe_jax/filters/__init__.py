"""Safety filters around a base env and a frozen reference policy."""

from ressafe_jax.filters.base import SafetyFilter
from ressafe_jax.filters.hyperplane import (
                                            HyperplaneSafetyFilter,
                                            project_to_halfspace,
                                            project_to_safe_set,
)
from ressafe_jax.filters.reference import ReferencePolicy, constant_policy
from ressafe_jax.filters.residual import ResidualSafetyFilter

__all__ = ["SafetyFilter", "HyperplaneSafetyFilter", "project_to_halfspace",
           "project_to_safe_set", "ReferencePolicy", "constant_policy", "ResidualSafetyFilter"]
