"""The G1 robot, one module for everyone who needs it (the MJX env in `envs.g1` and the
balance-motion generator in `motions`):

  constants   names and paths of the model (g1_mjcf/): joints, bodies, feet, sites,
              payload links, fall-detector geoms; no MuJoCo or JAX import
  rotations   the quaternion / rotation-matrix conventions (pure jnp)
  kinematics  the kinematic tree read from the MJCF (G1Kinematics) and its one forward
              kinematics (body frames, CoMs, geom and site frames, body velocities,
              floor clearances), the env's BodyState, qvel of a motion by differences

Neither `envs` nor `motions` is imported from here. Submodules load on import only
(`from ressafe_jax.robot import constants` stays light).
"""
