"""Names and paths of the project's G1 model (`g1_mjcf/`): joints, bodies, feet, sites,
payload links, fall-detector geoms and the MJCF path. Ids are looked up by name from
the compiled model (`robot.kinematics.G1Kinematics`, `envs.g1.system`), never hard-coded.
No MuJoCo or JAX import: cheap for code that only needs the names."""

from __future__ import annotations

from ressafe_jax import paths

# g1_mjcf/ sits at the repository's top (the design card); paths.g1_mjcf finds it in a
# checkout or an installed wheel, RESSAFE_G1_MJCF overrides it.
MJCF_DIR = paths.g1_mjcf()
SCENE_XML = MJCF_DIR / "scene.xml"
ROBOT_XML = MJCF_DIR / "g1.xml"

ROOT_BODY = "pelvis"
TORSO_BODY = "torso_link"

# Joint order of qpos[7:], qvel[6:] and the actuators (FACTS.md).
JOINTS = (
    "left_hip_pitch_joint", "left_hip_roll_joint", "left_hip_yaw_joint", "left_knee_joint",
    "left_ankle_pitch_joint", "left_ankle_roll_joint",
    "right_hip_pitch_joint", "right_hip_roll_joint", "right_hip_yaw_joint", "right_knee_joint",
    "right_ankle_pitch_joint", "right_ankle_roll_joint",
    "waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint",
    "left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint",
    "left_elbow_joint", "left_wrist_roll_joint", "left_wrist_pitch_joint", "left_wrist_yaw_joint",
    "right_shoulder_pitch_joint", "right_shoulder_roll_joint", "right_shoulder_yaw_joint",
    "right_elbow_joint", "right_wrist_roll_joint", "right_wrist_pitch_joint",
    "right_wrist_yaw_joint",
)
NUM_JOINTS = len(JOINTS)  # 29
LEG_JOINTS = JOINTS[:12]
UPPER_BODY_JOINTS = JOINTS[12:]  # waist + arms

# The 30 rigid bodies (pelvis + 29 links), in model order.
# Each link is named after its joint, except that waist_pitch_joint moves torso_link.
BODIES = ("pelvis",) + tuple(
    "torso_link" if j == "waist_pitch_joint" else j.replace("_joint", "_link") for j in JOINTS)

FEET = {"left": "left_ankle_roll_link", "right": "right_ankle_roll_link"}
FOOT_SITES = {"left": "left_foot", "right": "right_foot"}
HAND_SITES = {"left": "left_hand", "right": "right_hand"}
IMU_SITE = "imu"
FOOT_GEOMS = {side: tuple(f"{side}_foot_{i}" for i in range(1, 5)) for side in ("left", "right")}

# Payload links of the paper (Table: domain randomisation): L/R wrist, elbow, shoulder.
PAYLOAD_BODIES = (
    "left_shoulder_roll_link", "right_shoulder_roll_link",
    "left_elbow_link", "right_elbow_link",
    "left_wrist_roll_link", "right_wrist_roll_link",
)
PAYLOAD_SITES = tuple(f"{side}_{part}_payload" for part in ("shoulder", "elbow", "wrist")
                      for side in ("left", "right"))

# Geoms whose contact with the floor means a fall (see g1_mjcf/README.md).
FALL_GEOMS = ("pelvis_collision", "torso_collision", "head_collision", "left_hand_collision",
              "right_hand_collision", "left_knee_collision", "right_knee_collision")
FLOOR_GEOM = "floor"

CONTROL_DT = 0.02  # s, policy at 50 Hz
SIM_DT = 0.005  # s, model timestep; 4 substeps per control step
