"""Re-export: the G1's kinematics live in `ressafe_jax.robot` (the one forward kinematics
in `robot.kinematics`, the rotation conventions in `robot.rotations`)."""

from ressafe_jax.robot.kinematics import (BodyState, body_state,  # noqa: F401
                                          center_of_mass, differentiate_qpos, motion_state)
from ressafe_jax.robot.rotations import (GRAVITY_DIR, heading_mat, mat_to_6d,  # noqa: F401
                                         mat_to_quat, quat_conj, quat_mul, quat_to_mat,
                                         quat_to_rotvec, projected_gravity)
