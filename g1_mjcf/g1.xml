<!--
  Unitree G1 humanoid, 29 DoF, hardware revision 1.0: MJCF written for MJX.

  Physical data (body frames, joint axes/ranges, link masses, inertias and
  inertial frames, rotor armature, effort limits) are the Unitree values; see
  README.md in this folder for their provenance.  Everything else (geometry,
  contacts, actuator gains, solver options) is this project's own design:

  * No meshes.  Collision and visual shapes are spheres, capsules and boxes.
    Masses and inertias come only from the <inertial> elements (geoms carry no
    mass: compiler inertiafromgeom="false").
  * No automatic collision detection: every geom has contype=conaffinity=0.
    Contacts exist only as explicit <pair>s with the floor, declared in
    scene.xml (the floor belongs to the scene).  The robot geoms used by those
    pairs are named *_foot_1..4 (sole spheres) and *_collision (fall
    detectors: pelvis, torso, head, hands, knees).
  * PD position actuators, gains from a 10 Hz / damping-ratio-2 rule applied
    to the reflected rotor inertia of each motor group (see "Motor groups").
-->
<mujoco model="g1_29dof_rev_1_0_mjx">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <!--
    Simulation step 5 ms (the environment runs the policy at 50 Hz with 4
    substeps).  Newton converges in very few iterations for a 35-DoF tree with
    a handful of point contacts; 5 outer / 8 line-search iterations is a
    fixed, cheap budget under jit.
  -->
  <option timestep="0.005" solver="Newton" iterations="5" ls_iterations="8" integrator="Euler">
    <flag eulerdamp="disable"/>
  </option>

  <asset>
    <material name="g1_shell" rgba="0.78 0.79 0.81 1"/>
    <material name="g1_joint" rgba="0.22 0.23 0.25 1"/>
    <material name="g1_accent" rgba="0.15 0.45 0.80 1"/>
  </asset>

  <default>
    <default class="g1">
      <!-- No geom takes part in automatic collision detection. -->
      <geom contype="0" conaffinity="0" density="0"/>
      <joint type="hinge" limited="true" damping="0" frictionloss="0"/>
      <site group="5" size="0.01" rgba="1 0.1 0.1 1"/>

      <!-- Looks only (group 2). -->
      <default class="look">
        <geom group="2" material="g1_shell"/>
        <default class="look_dark">
          <geom material="g1_joint"/>
        </default>
      </default>

      <!--
        Shapes used by the floor contact pairs of scene.xml (group 3).  Contact
        parameters (condim, friction) are set on the pairs, not here.
      -->
      <default class="touch">
        <geom group="3" rgba="0.9 0.3 0.1 0.5"/>
        <!-- Four sole spheres per foot, 1 cm radius, at the sole corners. -->
        <default class="sole_ball">
          <geom type="sphere" size="0.01"/>
        </default>
      </default>

      <!--
        Motor groups.  Each class sets the joint armature (reflected rotor
        inertia of the two-stage planetary, r1*(g2*g3)^2 + r2*g3^2 + r3) and the
        matching PD position actuator:
            omega = 2*pi*10 rad/s (10 Hz), zeta = 2
            kp = armature * omega^2
            kv = 2 * zeta * armature * omega = 4 * armature * omega
        forcerange is the motor's peak torque (effort limit).
      -->
      <!-- 7520-14: hip pitch, hip yaw, waist yaw; 88 N m -->
      <default class="m7520_14">
        <joint armature="0.01017752"/>
        <position kp="40.1792" kv="2.55789" forcelimited="true" forcerange="-88 88"/>
      </default>
      <!-- 7520-22: hip roll, knee; 139 N m -->
      <default class="m7520_22">
        <joint armature="0.025101925"/>
        <position kp="99.0984" kv="6.30880" forcelimited="true" forcerange="-139 139"/>
      </default>
      <!-- two 5020 through a linkage: ankle pitch/roll, waist roll/pitch; 50 N m -->
      <default class="m5020_pair">
        <joint armature="0.00721945"/>
        <position kp="28.5012" kv="1.81445" forcelimited="true" forcerange="-50 50"/>
      </default>
      <!-- 5020: shoulders, elbow, wrist roll; 25 N m -->
      <default class="m5020">
        <joint armature="0.003609725"/>
        <position kp="14.2506" kv="0.907223" forcelimited="true" forcerange="-25 25"/>
      </default>
      <!-- 4010: wrist pitch, wrist yaw; 5 N m -->
      <default class="m4010">
        <joint armature="0.00425"/>
        <position kp="16.7783" kv="1.06814" forcelimited="true" forcerange="-5 5"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="pelvis" pos="0 0 0.8" childclass="g1">
      <freejoint name="floating_base_joint"/>
      <inertial pos="0 0 -0.07605" quat="1 0 -0.000399148 0" mass="3.813"
                diaginertia="0.010549 0.0093089 0.0079184"/>
      <camera name="track" mode="trackcom" pos="0 -2.6 0.2" xyaxes="1 0 0 0 0.1 1"/>
      <geom name="pelvis_look" class="look_dark" type="box" pos="0 0 -0.075" size="0.055 0.095 0.045"/>
      <geom name="pelvis_belt_look" class="look" type="capsule" fromto="0 -0.07 -0.035 0 0.07 -0.035" size="0.05"/>
      <geom name="pelvis_collision" class="touch" type="sphere" pos="0 0 -0.075" size="0.075"/>
      <site name="imu" pos="0.04525 0 -0.08339"/>

      <!-- ============================== left leg ============================== -->
      <body name="left_hip_pitch_link" pos="0 0.064452 -0.1027">
        <inertial pos="0.002741 0.047791 -0.02606" quat="0.954862 0.293964 0.0302556 0.030122" mass="1.35"
                  diaginertia="0.00181517 0.00153422 0.00116212"/>
        <joint name="left_hip_pitch_joint" class="m7520_14" axis="0 1 0" range="-2.5307 2.8798"/>
        <geom class="look_dark" type="capsule" fromto="0 0.015 -0.01 0 0.055 -0.03" size="0.04"/>
        <body name="left_hip_roll_link" pos="0 0.052 -0.030465" quat="0.996179 0 -0.0873386 0">
          <inertial pos="0.029812 -0.001045 -0.087934" quat="0.977808 -1.97119e-05 0.205576 -0.0403793" mass="1.52"
                    diaginertia="0.00254986 0.00241169 0.00148755"/>
          <joint name="left_hip_roll_joint" class="m7520_22" axis="1 0 0" range="-0.5236 2.9671"/>
          <geom class="look" type="capsule" fromto="0.02 0 -0.005 0.025 0 -0.09" size="0.05"/>
          <body name="left_hip_yaw_link" pos="0.025001 0 -0.12412">
            <inertial pos="-0.057709 -0.010981 -0.15078" quat="0.600598 0.15832 0.223482 0.751181" mass="1.702"
                      diaginertia="0.00776166 0.00717575 0.00160139"/>
            <joint name="left_hip_yaw_joint" class="m7520_14" axis="0 0 1" range="-2.7576 2.7576"/>
            <geom class="look" type="capsule" fromto="-0.005 0 -0.02 -0.07 0 -0.165" size="0.052"/>
            <body name="left_knee_link" pos="-0.078273 0.0021489 -0.17734" quat="0.996179 0 0.0873386 0">
              <inertial pos="0.005457 0.003964 -0.12074" quat="0.923418 -0.0327699 0.0158246 0.382067" mass="1.932"
                        diaginertia="0.0113804 0.0112778 0.00146458"/>
              <joint name="left_knee_joint" class="m7520_22" axis="0 1 0" range="-0.087267 2.8798"/>
              <geom class="look_dark" type="sphere" pos="0.01 0 0" size="0.048"/>
              <geom class="look" type="capsule" fromto="0.008 0 -0.04 0 0 -0.26" size="0.04"/>
              <geom name="left_knee_collision" class="touch" type="sphere" pos="0.02 0 -0.005" size="0.05"/>
              <body name="left_ankle_pitch_link" pos="0 -9.4445e-05 -0.30001">
                <inertial pos="-0.007269 0 0.011137" quat="0.603053 0.369225 0.369225 0.603053" mass="0.074"
                          diaginertia="1.89e-05 1.40805e-05 6.9195e-06"/>
                <joint name="left_ankle_pitch_joint" class="m5020_pair" axis="0 1 0" range="-0.87267 0.5236"/>
                <geom class="look_dark" type="capsule" fromto="0 -0.02 0 0 0.02 0" size="0.022"/>
                <body name="left_ankle_roll_link" pos="0 0 -0.017558">
                  <inertial pos="0.026505 0 -0.016425" quat="-0.000481092 0.728482 -0.000618967 0.685065" mass="0.608"
                            diaginertia="0.00167218 0.0016161 0.000217621"/>
                  <joint name="left_ankle_roll_joint" class="m5020_pair" axis="1 0 0" range="-0.2618 0.2618"/>
                  <!-- sole plane at z = -0.037 in this frame -->
                  <geom class="look_dark" type="box" pos="0.04 0 -0.024" size="0.095 0.036 0.013"/>
                  <geom name="left_foot_1" class="sole_ball" pos="0.125 0.027 -0.027"/>
                  <geom name="left_foot_2" class="sole_ball" pos="0.125 -0.027 -0.027"/>
                  <geom name="left_foot_3" class="sole_ball" pos="-0.045 0.027 -0.027"/>
                  <geom name="left_foot_4" class="sole_ball" pos="-0.045 -0.027 -0.027"/>
                  <site name="left_foot" pos="0.04 0 -0.037"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ============================== right leg ============================= -->
      <body name="right_hip_pitch_link" pos="0 -0.064452 -0.1027">
        <inertial pos="0.002741 -0.047791 -0.02606" quat="0.954862 -0.293964 0.0302556 -0.030122" mass="1.35"
                  diaginertia="0.00181517 0.00153422 0.00116212"/>
        <joint name="right_hip_pitch_joint" class="m7520_14" axis="0 1 0" range="-2.5307 2.8798"/>
        <geom class="look_dark" type="capsule" fromto="0 -0.015 -0.01 0 -0.055 -0.03" size="0.04"/>
        <body name="right_hip_roll_link" pos="0 -0.052 -0.030465" quat="0.996179 0 -0.0873386 0">
          <inertial pos="0.029812 0.001045 -0.087934" quat="0.977808 1.97119e-05 0.205576 0.0403793" mass="1.52"
                    diaginertia="0.00254986 0.00241169 0.00148755"/>
          <joint name="right_hip_roll_joint" class="m7520_22" axis="1 0 0" range="-2.9671 0.5236"/>
          <geom class="look" type="capsule" fromto="0.02 0 -0.005 0.025 0 -0.09" size="0.05"/>
          <body name="right_hip_yaw_link" pos="0.025001 0 -0.12412">
            <inertial pos="-0.057709 0.010981 -0.15078" quat="0.751181 0.223482 0.15832 0.600598" mass="1.702"
                      diaginertia="0.00776166 0.00717575 0.00160139"/>
            <joint name="right_hip_yaw_joint" class="m7520_14" axis="0 0 1" range="-2.7576 2.7576"/>
            <geom class="look" type="capsule" fromto="-0.005 0 -0.02 -0.07 0 -0.165" size="0.052"/>
            <body name="right_knee_link" pos="-0.078273 -0.0021489 -0.17734" quat="0.996179 0 0.0873386 0">
              <inertial pos="0.005457 -0.003964 -0.12074" quat="0.923439 0.0345276 0.0116333 -0.382012" mass="1.932"
                        diaginertia="0.011374 0.0112843 0.00146452"/>
              <joint name="right_knee_joint" class="m7520_22" axis="0 1 0" range="-0.087267 2.8798"/>
              <geom class="look_dark" type="sphere" pos="0.01 0 0" size="0.048"/>
              <geom class="look" type="capsule" fromto="0.008 0 -0.04 0 0 -0.26" size="0.04"/>
              <geom name="right_knee_collision" class="touch" type="sphere" pos="0.02 0 -0.005" size="0.05"/>
              <body name="right_ankle_pitch_link" pos="0 9.4445e-05 -0.30001">
                <inertial pos="-0.007269 0 0.011137" quat="0.603053 0.369225 0.369225 0.603053" mass="0.074"
                          diaginertia="1.89e-05 1.40805e-05 6.9195e-06"/>
                <joint name="right_ankle_pitch_joint" class="m5020_pair" axis="0 1 0" range="-0.87267 0.5236"/>
                <geom class="look_dark" type="capsule" fromto="0 -0.02 0 0 0.02 0" size="0.022"/>
                <body name="right_ankle_roll_link" pos="0 0 -0.017558">
                  <inertial pos="0.026505 0 -0.016425" quat="0.000481092 0.728482 0.000618967 0.685065" mass="0.608"
                            diaginertia="0.00167218 0.0016161 0.000217621"/>
                  <joint name="right_ankle_roll_joint" class="m5020_pair" axis="1 0 0" range="-0.2618 0.2618"/>
                  <!-- sole plane at z = -0.037 in this frame -->
                  <geom class="look_dark" type="box" pos="0.04 0 -0.024" size="0.095 0.036 0.013"/>
                  <geom name="right_foot_1" class="sole_ball" pos="0.125 0.027 -0.027"/>
                  <geom name="right_foot_2" class="sole_ball" pos="0.125 -0.027 -0.027"/>
                  <geom name="right_foot_3" class="sole_ball" pos="-0.045 0.027 -0.027"/>
                  <geom name="right_foot_4" class="sole_ball" pos="-0.045 -0.027 -0.027"/>
                  <site name="right_foot" pos="0.04 0 -0.037"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ============================ waist, torso ============================ -->
      <body name="waist_yaw_link">
        <inertial pos="0.003494 0.000233 0.018034" quat="0.289697 0.591001 -0.337795 0.672821" mass="0.214"
                  diaginertia="0.000163531 0.000107714 0.000102205"/>
        <joint name="waist_yaw_joint" class="m7520_14" axis="0 0 1" range="-2.618 2.618"/>
        <geom class="look_dark" type="capsule" fromto="0 0 -0.005 0 0 0.03" size="0.045"/>
        <body name="waist_roll_link" pos="-0.0039635 0 0.044">
          <inertial pos="0 2.3e-05 0" quat="0.5 0.5 -0.5 0.5" mass="0.086"
                    diaginertia="8.245e-06 7.079e-06 6.339e-06"/>
          <joint name="waist_roll_joint" class="m5020_pair" axis="1 0 0" range="-0.52 0.52"/>
          <geom class="look_dark" type="capsule" fromto="-0.025 0 0 0.025 0 0" size="0.025"/>
          <body name="torso_link">
            <inertial pos="0.00203158 0.000339683 0.184568" quat="0.999803 -6.03319e-05 0.0198256 0.00131986"
                      mass="7.818" diaginertia="0.121847 0.109825 0.0273735"/>
            <joint name="waist_pitch_joint" class="m5020_pair" axis="0 1 0" range="-0.52 0.52"/>
            <geom class="look" type="capsule" fromto="0 -0.045 0.07 0 0.045 0.07" size="0.05"/>
            <geom class="look" type="box" pos="0 0 0.19" size="0.065 0.088 0.11"/>
            <geom class="look_dark" type="box" pos="0.066 0 0.2" size="0.004 0.05 0.06" material="g1_accent"/>
            <geom class="look_dark" type="capsule" fromto="0 0 0.3 0 0 0.37" size="0.035"/>
            <geom class="look" type="sphere" pos="0.005 0 0.43" size="0.07"/>
            <geom class="look_dark" type="box" pos="0.06 0 0.435" size="0.015 0.045 0.025"/>
            <geom name="torso_collision" class="touch" type="capsule" fromto="0 0 0.09 0 0 0.25" size="0.09"/>
            <geom name="head_collision" class="touch" type="sphere" pos="0.005 0 0.43" size="0.07"/>

            <!-- ============================ left arm ============================ -->
            <body name="left_shoulder_pitch_link" pos="0.0039563 0.10022 0.24778"
                  quat="0.990264 0.139201 1.38722e-05 -9.86868e-05">
              <inertial pos="0 0.035892 -0.011628" quat="0.654152 0.0130458 -0.326267 0.68225" mass="0.718"
                        diaginertia="0.000465864 0.000432842 0.000406394"/>
              <joint name="left_shoulder_pitch_joint" class="m5020" axis="0 1 0" range="-3.0892 2.6704"/>
              <geom class="look_dark" type="capsule" fromto="0 0 0 0 0.03 -0.01" size="0.035"/>
              <body name="left_shoulder_roll_link" pos="0 0.038 -0.013831" quat="0.990268 -0.139172 0 0">
                <inertial pos="-0.000227 0.00727 -0.063243" quat="0.701256 -0.0196223 -0.00710317 0.712604"
                          mass="0.643" diaginertia="0.000691311 0.000618011 0.000388977"/>
                <joint name="left_shoulder_roll_joint" class="m5020" axis="1 0 0" range="-1.5882 2.2515"/>
                <geom class="look" type="capsule" fromto="0 0.004 -0.015 0 0.006 -0.085" size="0.034"/>
                <site name="left_shoulder_payload" pos="-0.000227 0.00727 -0.063243"/>
                <body name="left_shoulder_yaw_link" pos="0 0.00624 -0.1032">
                  <inertial pos="0.010773 -0.002949 -0.072009" quat="0.716879 -0.0964829 -0.0679942 0.687134"
                            mass="0.734" diaginertia="0.00106187 0.00103217 0.000400661"/>
                  <joint name="left_shoulder_yaw_joint" class="m5020" axis="0 0 1" range="-2.618 2.618"/>
                  <geom class="look" type="capsule" fromto="0 0 0 0.012 0 -0.075" size="0.032"/>
                  <body name="left_elbow_link" pos="0.015783 0 -0.080518">
                    <inertial pos="0.064956 0.004454 -0.010062" quat="0.541765 0.636132 0.388821 0.388129" mass="0.6"
                              diaginertia="0.000443035 0.000421612 0.000259353"/>
                    <joint name="left_elbow_joint" class="m5020" axis="0 1 0" range="-1.0472 2.0944"/>
                    <geom class="look_dark" type="capsule" fromto="0 -0.02 0 0 0.02 0" size="0.03"/>
                    <geom class="look" type="capsule" fromto="0.01 0 -0.005 0.095 0 -0.01" size="0.03"/>
                    <site name="left_elbow_payload" pos="0.064956 0.004454 -0.010062"/>
                    <body name="left_wrist_roll_link" pos="0.1 0.00188791 -0.01">
                      <inertial pos="0.0171394 0.000537591 4.8864e-07" quat="0.575338 0.411667 -0.574906 0.411094"
                                mass="0.085445" diaginertia="5.48211e-05 4.96646e-05 3.57798e-05"/>
                      <joint name="left_wrist_roll_joint" class="m5020" axis="1 0 0" range="-1.97222 1.97222"/>
                      <geom class="look" type="capsule" fromto="0 0 0 0.035 0 0" size="0.027"/>
                      <site name="left_wrist_payload" pos="0.0171394 0.000537591 4.8864e-07"/>
                      <body name="left_wrist_pitch_link" pos="0.038 0 0">
                        <inertial pos="0.0229999 -0.00111685 -0.00111658" quat="0.249998 0.661363 0.293036 0.643608"
                                  mass="0.48405" diaginertia="0.000430353 0.000429873 0.000164648"/>
                        <joint name="left_wrist_pitch_joint" class="m4010" axis="0 1 0" range="-1.61443 1.61443"/>
                        <geom class="look_dark" type="capsule" fromto="0.005 0 0 0.042 0 0" size="0.028"/>
                        <body name="left_wrist_yaw_link" pos="0.046 0 0">
                          <inertial pos="0.0708244 0.000191745 0.00161742" quat="0.510571 0.526295 0.468078 0.493188"
                                    mass="0.254576" diaginertia="0.000646113 0.000559993 0.000147566"/>
                          <joint name="left_wrist_yaw_joint" class="m4010" axis="0 0 1" range="-1.61443 1.61443"/>
                          <geom class="look" type="capsule" fromto="0.005 0 0 0.035 0 0" size="0.025"/>
                          <geom class="look_dark" type="box" pos="0.09 0 0" size="0.05 0.018 0.035"/>
                          <geom name="left_hand_collision" class="touch" type="capsule"
                                fromto="0.06 0 0 0.13 0 0" size="0.035"/>
                          <site name="left_hand" pos="0.08 0 0"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>

            <!-- ============================ right arm =========================== -->
            <body name="right_shoulder_pitch_link" pos="0.0039563 -0.10021 0.24778"
                  quat="0.990264 -0.139201 1.38722e-05 9.86868e-05">
              <inertial pos="0 -0.035892 -0.011628" quat="0.68225 -0.326267 0.0130458 0.654152" mass="0.718"
                        diaginertia="0.000465864 0.000432842 0.000406394"/>
              <joint name="right_shoulder_pitch_joint" class="m5020" axis="0 1 0" range="-3.0892 2.6704"/>
              <geom class="look_dark" type="capsule" fromto="0 0 0 0 -0.03 -0.01" size="0.035"/>
              <body name="right_shoulder_roll_link" pos="0 -0.038 -0.013831" quat="0.990268 0.139172 0 0">
                <inertial pos="-0.000227 -0.00727 -0.063243" quat="0.712604 -0.00710317 -0.0196223 0.701256"
                          mass="0.643" diaginertia="0.000691311 0.000618011 0.000388977"/>
                <joint name="right_shoulder_roll_joint" class="m5020" axis="1 0 0" range="-2.2515 1.5882"/>
                <geom class="look" type="capsule" fromto="0 -0.004 -0.015 0 -0.006 -0.085" size="0.034"/>
                <site name="right_shoulder_payload" pos="-0.000227 -0.00727 -0.063243"/>
                <body name="right_shoulder_yaw_link" pos="0 -0.00624 -0.1032">
                  <inertial pos="0.010773 0.002949 -0.072009" quat="0.687134 -0.0679942 -0.0964829 0.716879"
                            mass="0.734" diaginertia="0.00106187 0.00103217 0.000400661"/>
                  <joint name="right_shoulder_yaw_joint" class="m5020" axis="0 0 1" range="-2.618 2.618"/>
                  <geom class="look" type="capsule" fromto="0 0 0 0.012 0 -0.075" size="0.032"/>
                  <body name="right_elbow_link" pos="0.015783 0 -0.080518">
                    <inertial pos="0.064956 -0.004454 -0.010062" quat="0.388129 0.388821 0.636132 0.541765" mass="0.6"
                              diaginertia="0.000443035 0.000421612 0.000259353"/>
                    <joint name="right_elbow_joint" class="m5020" axis="0 1 0" range="-1.0472 2.0944"/>
                    <geom class="look_dark" type="capsule" fromto="0 -0.02 0 0 0.02 0" size="0.03"/>
                    <geom class="look" type="capsule" fromto="0.01 0 -0.005 0.095 0 -0.01" size="0.03"/>
                    <site name="right_elbow_payload" pos="0.064956 -0.004454 -0.010062"/>
                    <body name="right_wrist_roll_link" pos="0.1 -0.00188791 -0.01">
                      <inertial pos="0.0171394 -0.000537591 4.8864e-07" quat="0.411667 0.575338 -0.411094 0.574906"
                                mass="0.085445" diaginertia="5.48211e-05 4.96646e-05 3.57798e-05"/>
                      <joint name="right_wrist_roll_joint" class="m5020" axis="1 0 0" range="-1.97222 1.97222"/>
                      <geom class="look" type="capsule" fromto="0 0 0 0.035 0 0" size="0.027"/>
                      <site name="right_wrist_payload" pos="0.0171394 -0.000537591 4.8864e-07"/>
                      <body name="right_wrist_pitch_link" pos="0.038 0 0">
                        <inertial pos="0.0229999 0.00111685 -0.00111658" quat="0.643608 0.293036 0.661363 0.249998"
                                  mass="0.48405" diaginertia="0.000430353 0.000429873 0.000164648"/>
                        <joint name="right_wrist_pitch_joint" class="m4010" axis="0 1 0" range="-1.61443 1.61443"/>
                        <geom class="look_dark" type="capsule" fromto="0.005 0 0 0.042 0 0" size="0.028"/>
                        <body name="right_wrist_yaw_link" pos="0.046 0 0">
                          <inertial pos="0.0708244 -0.000191745 0.00161742" quat="0.493188 0.468078 0.526295 0.510571"
                                    mass="0.254576" diaginertia="0.000646113 0.000559993 0.000147566"/>
                          <joint name="right_wrist_yaw_joint" class="m4010" axis="0 0 1" range="-1.61443 1.61443"/>
                          <geom class="look" type="capsule" fromto="0.005 0 0 0.035 0 0" size="0.025"/>
                          <geom class="look_dark" type="box" pos="0.09 0 0" size="0.05 0.018 0.035"/>
                          <geom name="right_hand_collision" class="touch" type="capsule"
                                fromto="0.06 0 0 0.13 0 0" size="0.035"/>
                          <site name="right_hand" pos="0.08 0 0"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!--
    One position actuator per hinge, in joint order.  The class supplies kp, kv
    and forcerange (motor group); ctrlrange is the joint range.
  -->
  <actuator>
    <position name="left_hip_pitch"       joint="left_hip_pitch_joint"       class="m7520_14"   ctrlrange="-2.5307 2.8798"/>
    <position name="left_hip_roll"        joint="left_hip_roll_joint"        class="m7520_22"   ctrlrange="-0.5236 2.9671"/>
    <position name="left_hip_yaw"         joint="left_hip_yaw_joint"         class="m7520_14"   ctrlrange="-2.7576 2.7576"/>
    <position name="left_knee"            joint="left_knee_joint"            class="m7520_22"   ctrlrange="-0.087267 2.8798"/>
    <position name="left_ankle_pitch"     joint="left_ankle_pitch_joint"     class="m5020_pair" ctrlrange="-0.87267 0.5236"/>
    <position name="left_ankle_roll"      joint="left_ankle_roll_joint"      class="m5020_pair" ctrlrange="-0.2618 0.2618"/>
    <position name="right_hip_pitch"      joint="right_hip_pitch_joint"      class="m7520_14"   ctrlrange="-2.5307 2.8798"/>
    <position name="right_hip_roll"       joint="right_hip_roll_joint"       class="m7520_22"   ctrlrange="-2.9671 0.5236"/>
    <position name="right_hip_yaw"        joint="right_hip_yaw_joint"        class="m7520_14"   ctrlrange="-2.7576 2.7576"/>
    <position name="right_knee"           joint="right_knee_joint"           class="m7520_22"   ctrlrange="-0.087267 2.8798"/>
    <position name="right_ankle_pitch"    joint="right_ankle_pitch_joint"    class="m5020_pair" ctrlrange="-0.87267 0.5236"/>
    <position name="right_ankle_roll"     joint="right_ankle_roll_joint"     class="m5020_pair" ctrlrange="-0.2618 0.2618"/>
    <position name="waist_yaw"            joint="waist_yaw_joint"            class="m7520_14"   ctrlrange="-2.618 2.618"/>
    <position name="waist_roll"           joint="waist_roll_joint"           class="m5020_pair" ctrlrange="-0.52 0.52"/>
    <position name="waist_pitch"          joint="waist_pitch_joint"          class="m5020_pair" ctrlrange="-0.52 0.52"/>
    <position name="left_shoulder_pitch"  joint="left_shoulder_pitch_joint"  class="m5020"      ctrlrange="-3.0892 2.6704"/>
    <position name="left_shoulder_roll"   joint="left_shoulder_roll_joint"   class="m5020"      ctrlrange="-1.5882 2.2515"/>
    <position name="left_shoulder_yaw"    joint="left_shoulder_yaw_joint"    class="m5020"      ctrlrange="-2.618 2.618"/>
    <position name="left_elbow"           joint="left_elbow_joint"           class="m5020"      ctrlrange="-1.0472 2.0944"/>
    <position name="left_wrist_roll"      joint="left_wrist_roll_joint"      class="m5020"      ctrlrange="-1.97222 1.97222"/>
    <position name="left_wrist_pitch"     joint="left_wrist_pitch_joint"     class="m4010"      ctrlrange="-1.61443 1.61443"/>
    <position name="left_wrist_yaw"       joint="left_wrist_yaw_joint"       class="m4010"      ctrlrange="-1.61443 1.61443"/>
    <position name="right_shoulder_pitch" joint="right_shoulder_pitch_joint" class="m5020"      ctrlrange="-3.0892 2.6704"/>
    <position name="right_shoulder_roll"  joint="right_shoulder_roll_joint"  class="m5020"      ctrlrange="-2.2515 1.5882"/>
    <position name="right_shoulder_yaw"   joint="right_shoulder_yaw_joint"   class="m5020"      ctrlrange="-2.618 2.618"/>
    <position name="right_elbow"          joint="right_elbow_joint"          class="m5020"      ctrlrange="-1.0472 2.0944"/>
    <position name="right_wrist_roll"     joint="right_wrist_roll_joint"     class="m5020"      ctrlrange="-1.97222 1.97222"/>
    <position name="right_wrist_pitch"    joint="right_wrist_pitch_joint"    class="m4010"      ctrlrange="-1.61443 1.61443"/>
    <position name="right_wrist_yaw"      joint="right_wrist_yaw_joint"      class="m4010"      ctrlrange="-1.61443 1.61443"/>
  </actuator>
</mujoco>
