"""Re-export: the G1's names and paths live in `ressafe_jax.robot.constants`."""

from ressafe_jax.robot.constants import (BODIES, CONTROL_DT, FALL_GEOMS, FEET,  # noqa: F401
                                         FLOOR_GEOM, FOOT_GEOMS, FOOT_SITES, HAND_SITES,
                                         IMU_SITE, JOINTS, LEG_JOINTS, MJCF_DIR, NUM_JOINTS,
                                         PAYLOAD_BODIES, PAYLOAD_SITES, ROBOT_XML, ROOT_BODY,
                                         SCENE_XML, SIM_DT, TORSO_BODY, UPPER_BODY_JOINTS)
