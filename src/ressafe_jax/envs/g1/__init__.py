"""The Unitree G1 (29 DoF) in MJX: motion-tracking env, its config and randomisation.

Exports resolve lazily, so importing one module of the package does not import
MuJoCo; the robot's names and kinematics live in `ressafe_jax.robot`.
"""

import importlib

_EXPORTS = {
    "G1EnvConfig": "config", "ObservationConfig": "config", "PushConfig": "config",
    "RandomizationConfig": "config", "RewardConfig": "config", "StartConfig": "config",
    "TerminationConfig": "config",
    "default_params": "config", "obs_dims": "observations",
    "update_push_curriculum": "randomize", "G1TrackingEnv": "tracking",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
