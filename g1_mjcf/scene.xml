<!--
  Flat-ground scene for the G1 model of g1.xml.

  All robot geoms have contype=conaffinity=0, so the only contacts MuJoCo/MJX
  evaluate are the explicit floor pairs below (a fixed, small contact set:
  8 sole spheres + 7 fall detectors).  No robot self-collision.
-->
<mujoco model="g1_flat_scene">
  <include file="g1.xml"/>

  <statistic center="0 0 0.7" extent="1.4" meansize="0.05"/>

  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <global azimuth="150" elevation="-15" offwidth="1280" offheight="720"/>
    <rgba haze="0.6 0.7 0.8 1"/>
  </visual>

  <asset>
    <material name="ground" rgba="0.42 0.47 0.52 1" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="-0.3 0.2 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <light name="key" pos="1.5 -1.5 3" dir="-0.4 0.4 -1" diffuse="0.4 0.4 0.4" mode="trackcom"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="ground" condim="3"/>
  </worldbody>

  <!--
    Floor contacts, one pair per robot geom (geom names in g1.xml).  All pairs
    are condim 3 (pyramidal friction cone).  Sole spheres: friction 1.  Fall
    detectors (pelvis, torso, head, hands, knees; any of them touching the
    floor counts as a fall): friction 0.8, so a fallen robot comes to rest
    instead of gliding.  MJX always evaluates all 15 pairs: 18 contacts
    (sphere-plane 1, capsule-plane 2), 72 contact rows.
    Friction of these contacts is pair_friction (not geom_friction): domain
    randomisation of floor friction must write model.pair_friction.
  -->
  <contact>
    <pair name="left_foot_1_floor"  geom1="left_foot_1"  geom2="floor" condim="3" friction="1 1"/>
    <pair name="left_foot_2_floor"  geom1="left_foot_2"  geom2="floor" condim="3" friction="1 1"/>
    <pair name="left_foot_3_floor"  geom1="left_foot_3"  geom2="floor" condim="3" friction="1 1"/>
    <pair name="left_foot_4_floor"  geom1="left_foot_4"  geom2="floor" condim="3" friction="1 1"/>
    <pair name="right_foot_1_floor" geom1="right_foot_1" geom2="floor" condim="3" friction="1 1"/>
    <pair name="right_foot_2_floor" geom1="right_foot_2" geom2="floor" condim="3" friction="1 1"/>
    <pair name="right_foot_3_floor" geom1="right_foot_3" geom2="floor" condim="3" friction="1 1"/>
    <pair name="right_foot_4_floor" geom1="right_foot_4" geom2="floor" condim="3" friction="1 1"/>

    <pair name="pelvis_floor"     geom1="pelvis_collision"     geom2="floor" condim="3" friction="0.8 0.8"/>
    <pair name="torso_floor"      geom1="torso_collision"      geom2="floor" condim="3" friction="0.8 0.8"/>
    <pair name="head_floor"       geom1="head_collision"       geom2="floor" condim="3" friction="0.8 0.8"/>
    <pair name="left_hand_floor"  geom1="left_hand_collision"  geom2="floor" condim="3" friction="0.8 0.8"/>
    <pair name="right_hand_floor" geom1="right_hand_collision" geom2="floor" condim="3" friction="0.8 0.8"/>
    <pair name="left_knee_floor"  geom1="left_knee_collision"  geom2="floor" condim="3" friction="0.8 0.8"/>
    <pair name="right_knee_floor" geom1="right_knee_collision" geom2="floor" condim="3" friction="0.8 0.8"/>
  </contact>

  <!--
    home: the nominal standing pose (qpos): hip pitch -0.1, knee 0.3, ankle
    pitch -0.2 (soles flat), shoulder pitch 0.2, shoulder roll +0.2 / -0.2,
    elbow 1.28, everything else 0.

    ctrl is NOT qpos[7:]: it is the set of PD targets that holds exactly that
    pose at rest, i.e. pose + tau_gravity / kp (gravity compensation, solved
    numerically together with the pelvis height/tilt so that qacc = 0 with the
    soles about 1 mm into the floor).  The 10 Hz gains are too soft to hold
    the pose with ctrl = pose: the ankles (2 x 28.5 N m/rad) are far below the
    gravitational stiffness of the body above them (about 200 N m/rad), and
    with ctrl = pose the robot pitches forward and falls within about 1 s.
    Even with this ctrl the pose is an unstable equilibrium (slowest growth
    time about 0.3 s): it stays up for seconds only when nothing disturbs it.
    Largest offsets: ankle pitch +0.187, shoulder roll +/-0.098, shoulder
    pitch +0.041, knee -0.037 rad.  Regenerate after changing masses, foot
    geometry or gains (README.md).
  -->
  <keyframe>
    <key name="home"
      qpos="0 0 0.7856205  0.999999990 -0.000000974 -0.000143717 -0.000007176
            -0.1 0 0 0.3 -0.2 0
            -0.1 0 0 0.3 -0.2 0
            0 0 0
            0.2 0.2 0 1.28 0 0 0
            0.2 -0.2 0 1.28 0 0 0"
      ctrl="-0.117104 -0.003944 0.002641 0.263019 -0.013187 -0.000025
            -0.117164 0.003928 -0.002631 0.263068 -0.013470 -0.000025
            0.000000 0.000928 0.027953
            0.241058 0.298363 0.010078 1.277421 -0.000011 -0.002144 0.002139
            0.241058 -0.298364 -0.010078 1.277421 0.000011 -0.002144 -0.002139"/>
  </keyframe>
</mujoco>
