<mujoco model="g1_flat_scene">
  <compiler angle="radian" inertiafromgeom="false"/>

  <option timestep="0.005" integrator="implicitfast" cone="elliptic" solver="CG" iterations="20" ls_iterations="8">
    <flag eulerdamp="disable"/>
  </option>

  <size nkey="1"/>

  <statistic meansize="0.05" extent="1.4" center="0 0 0.7"/>

  <visual>
    <global azimuth="150" elevation="-15" offwidth="1280" offheight="720"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <rgba haze="0.6 0.7 0.8 1"/>
  </visual>

  <default>
    <default class="g1">
      <joint limited="true"/>
      <geom contype="0" conaffinity="0" density="0"/>
      <site size="0.01 0.005 0.005" group="5" rgba="1 0.1 0.1 1"/>
      <default class="look">
        <geom group="2" material="g1_shell"/>
        <default class="look_dark">
          <geom material="g1_joint"/>
        </default>
      </default>
      <default class="touch">
        <geom group="3" rgba="0.9 0.3 0.1 0.5"/>
        <default class="sole_ball">
          <geom size="0.01 0 0"/>
        </default>
      </default>
      <default class="m7520_14">
        <joint armature="0.0101775"/>
        <general forcelimited="true" forcerange="-88 88" input="pos" biastype="affine" gainprm="40.1792" biasprm="0 -40.1792 -2.55789"/>
      </default>
      <default class="m7520_22">
        <joint armature="0.0251019"/>
        <general forcelimited="true" forcerange="-139 139" input="pos" biastype="affine" gainprm="99.0984" biasprm="0 -99.0984 -6.3088"/>
      </default>
      <default class="m5020_pair">
        <joint armature="0.00721945"/>
        <general forcelimited="true" forcerange="-50 50" input="pos" biastype="affine" gainprm="28.5012" biasprm="0 -28.5012 -1.81445"/>
      </default>
      <default class="m5020">
        <joint armature="0.00360972"/>
        <general forcelimited="true" forcerange="-25 25" input="pos" biastype="affine" gainprm="14.2506" biasprm="0 -14.2506 -0.907223"/>
      </default>
      <default class="m4010">
        <joint armature="0.00425"/>
        <general forcelimited="true" forcerange="-5 5" input="pos" biastype="affine" gainprm="16.7783" biasprm="0 -16.7783 -1.06814"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="g1_shell" rgba="0.78 0.79 0.81 1"/>
    <material name="g1_joint" rgba="0.22 0.23 0.25 1"/>
    <material name="g1_accent" rgba="0.15 0.45 0.8 1"/>
    <material name="ground" rgba="0.42 0.47 0.52 1"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.05" type="plane" material="ground"/>
    <light name="sun" castshadow="false" pos="0 0 5" dir="-0.282216 0.188144 -0.940721" diffuse="0.6 0.6 0.6" type="directional"/>
    <light name="key" pos="1.5 -1.5 3" dir="-0.348155 0.348155 -0.870388" diffuse="0.4 0.4 0.4" mode="trackcom"/>
    <body name="pelvis" childclass="g1" pos="0 0 0.8">
      <inertial pos="0 0 -0.07605" quat="1 0 -0.000399148 0" mass="3.813" diaginertia="0.010549 0.0093089 0.0079184"/>
      <joint name="floating_base_joint" type="free"/>
      <geom name="pelvis_look" class="look_dark" size="0.055 0.095 0.045" pos="0 0 -0.075" type="box" contype="1" conaffinity="1"/>
      <geom name="pelvis_belt_look" class="look" size="0.05 0.07" pos="0 0 -0.035" quat="0.707107 0.707107 0 0" type="capsule" contype="1" conaffinity="1"/>
      <geom name="pelvis_collision" class="touch" size="0.075" pos="0 0 -0.075"/>
      <site name="imu" pos="0.04525 0 -0.08339"/>
      <camera name="track" quat="0.741453 0.671005 0 0" pos="0 -2.6 0.2" mode="trackcom"/>
      <body name="left_hip_pitch_link" pos="0 0.064452 -0.1027">
        <inertial pos="0.002741 0.047791 -0.02606" quat="0.954862 0.293964 0.0302556 0.030122" mass="1.35" diaginertia="0.00181517 0.00153422 0.00116212"/>
        <joint name="left_hip_pitch_joint" class="m7520_14" range="-2.5307 2.8798" armature="0.0132308" damping="0.5" axis="0 1 0"/>
        <geom class="look_dark" size="0.04 0.0223607" pos="0 0.035 -0.02" quat="0.850651 0.525731 0 0" type="capsule" contype="1" conaffinity="1"/>
        <body name="left_hip_roll_link" pos="0 0.052 -0.030465" quat="0.996179 0 -0.0873386 0">
          <inertial pos="0.029812 -0.001045 -0.087934" quat="0.977808 -1.97119e-05 0.205576 -0.0403793" mass="1.52" diaginertia="0.00254986 0.00241169 0.00148755"/>
          <joint name="left_hip_roll_joint" class="m7520_22" range="-0.5236 2.9671" armature="0.0326325" damping="0.5" axis="1 0 0"/>
          <geom class="look" size="0.05 0.0425735" pos="0.0225 0 -0.0475" quat="0.999569 0 -0.0293737 0" type="capsule" contype="1" conaffinity="1"/>
          <body name="left_hip_yaw_link" pos="0.025001 0 -0.12412">
            <inertial pos="-0.057709 -0.010981 -0.15078" quat="0.600598 0.15832 0.223482 0.751181" mass="1.702" diaginertia="0.00776166 0.00717575 0.00160139"/>
            <joint name="left_hip_yaw_joint" class="m7520_14" range="-2.7576 2.7576" armature="0.0132308" damping="0.5"/>
            <geom class="look" size="0.052 0.0794512" pos="-0.0375 0 -0.0925" quat="0.977883 0 0.209154 0" type="capsule" contype="1" conaffinity="1"/>
            <body name="left_knee_link" pos="-0.078273 0.0021489 -0.17734" quat="0.996179 0 0.0873386 0">
              <inertial pos="0.005457 0.003964 -0.12074" quat="0.923418 -0.0327699 0.0158246 0.382067" mass="1.932" diaginertia="0.0113804 0.0112778 0.00146458"/>
              <joint name="left_knee_joint" class="m7520_22" range="-0.087267 2.8798" armature="0.0326325" damping="0.5" axis="0 1 0"/>
              <geom class="look_dark" size="0.048" pos="0.01 0 0" contype="1" conaffinity="1"/>
              <geom class="look" size="0.04 0.110073" pos="0.004 0 -0.15" quat="0.999835 0 0.0181728 0" type="capsule" contype="1" conaffinity="1"/>
              <geom name="left_knee_collision" class="touch" size="0.05" pos="0.02 0 -0.005"/>
              <body name="left_ankle_pitch_link" pos="0 -9.4445e-05 -0.30001">
                <inertial pos="-0.007269 0 0.011137" quat="0.603053 0.369225 0.369225 0.603053" mass="0.074" diaginertia="1.89e-05 1.40805e-05 6.9195e-06"/>
                <joint name="left_ankle_pitch_joint" class="m5020_pair" range="-0.87267 0.5236" armature="0.00938529" damping="0.5" axis="0 1 0"/>
                <geom class="look_dark" size="0.022 0.02" quat="0.707107 0.707107 0 0" type="capsule" contype="1" conaffinity="1"/>
                <body name="left_ankle_roll_link" pos="0 0 -0.017558">
                  <inertial pos="0.026505 0 -0.016425" quat="-0.000481092 0.728482 -0.000618967 0.685065" mass="0.608" diaginertia="0.00167218 0.0016161 0.000217621"/>
                  <joint name="left_ankle_roll_joint" class="m5020_pair" range="-0.2618 0.2618" armature="0.00938529" damping="0.5" axis="1 0 0"/>
                  <geom class="look_dark" size="0.095 0.036 0.013" pos="0.04 0 -0.024" type="box" contype="1" conaffinity="1"/>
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
      <body name="right_hip_pitch_link" pos="0 -0.064452 -0.1027">
        <inertial pos="0.002741 -0.047791 -0.02606" quat="0.954862 -0.293964 0.0302556 -0.030122" mass="1.35" diaginertia="0.00181517 0.00153422 0.00116212"/>
        <joint name="right_hip_pitch_joint" class="m7520_14" range="-2.5307 2.8798" armature="0.0132308" damping="0.5" axis="0 1 0"/>
        <geom class="look_dark" size="0.04 0.0223607" pos="0 -0.035 -0.02" quat="0.850651 -0.525731 0 0" type="capsule" contype="1" conaffinity="1"/>
        <body name="right_hip_roll_link" pos="0 -0.052 -0.030465" quat="0.996179 0 -0.0873386 0">
          <inertial pos="0.029812 0.001045 -0.087934" quat="0.977808 1.97119e-05 0.205576 0.0403793" mass="1.52" diaginertia="0.00254986 0.00241169 0.00148755"/>
          <joint name="right_hip_roll_joint" class="m7520_22" range="-2.9671 0.5236" armature="0.0326325" damping="0.5" axis="1 0 0"/>
          <geom class="look" size="0.05 0.0425735" pos="0.0225 0 -0.0475" quat="0.999569 0 -0.0293737 0" type="capsule" contype="1" conaffinity="1"/>
          <body name="right_hip_yaw_link" pos="0.025001 0 -0.12412">
            <inertial pos="-0.057709 0.010981 -0.15078" quat="0.751181 0.223482 0.15832 0.600598" mass="1.702" diaginertia="0.00776166 0.00717575 0.00160139"/>
            <joint name="right_hip_yaw_joint" class="m7520_14" range="-2.7576 2.7576" armature="0.0132308" damping="0.5"/>
            <geom class="look" size="0.052 0.0794512" pos="-0.0375 0 -0.0925" quat="0.977883 0 0.209154 0" type="capsule" contype="1" conaffinity="1"/>
            <body name="right_knee_link" pos="-0.078273 -0.0021489 -0.17734" quat="0.996179 0 0.0873386 0">
              <inertial pos="0.005457 -0.003964 -0.12074" quat="0.923439 0.0345276 0.0116333 -0.382012" mass="1.932" diaginertia="0.011374 0.0112843 0.00146452"/>
              <joint name="right_knee_joint" class="m7520_22" range="-0.087267 2.8798" armature="0.0326325" damping="0.5" axis="0 1 0"/>
              <geom class="look_dark" size="0.048" pos="0.01 0 0" contype="1" conaffinity="1"/>
              <geom class="look" size="0.04 0.110073" pos="0.004 0 -0.15" quat="0.999835 0 0.0181728 0" type="capsule" contype="1" conaffinity="1"/>
              <geom name="right_knee_collision" class="touch" size="0.05" pos="0.02 0 -0.005"/>
              <body name="right_ankle_pitch_link" pos="0 9.4445e-05 -0.30001">
                <inertial pos="-0.007269 0 0.011137" quat="0.603053 0.369225 0.369225 0.603053" mass="0.074" diaginertia="1.89e-05 1.40805e-05 6.9195e-06"/>
                <joint name="right_ankle_pitch_joint" class="m5020_pair" range="-0.87267 0.5236" armature="0.00938529" damping="0.5" axis="0 1 0"/>
                <geom class="look_dark" size="0.022 0.02" quat="0.707107 0.707107 0 0" type="capsule" contype="1" conaffinity="1"/>
                <body name="right_ankle_roll_link" pos="0 0 -0.017558">
                  <inertial pos="0.026505 0 -0.016425" quat="0.000481092 0.728482 0.000618967 0.685065" mass="0.608" diaginertia="0.00167218 0.0016161 0.000217621"/>
                  <joint name="right_ankle_roll_joint" class="m5020_pair" range="-0.2618 0.2618" armature="0.00938529" damping="0.5" axis="1 0 0"/>
                  <geom class="look_dark" size="0.095 0.036 0.013" pos="0.04 0 -0.024" type="box" contype="1" conaffinity="1"/>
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
      <body name="waist_yaw_link">
        <inertial pos="0.003494 0.000233 0.018034" quat="0.289697 0.591001 -0.337795 0.672821" mass="0.214" diaginertia="0.000163531 0.000107714 0.000102205"/>
        <joint name="waist_yaw_joint" class="m7520_14" range="-2.618 2.618" armature="0.0132308" damping="0.5"/>
        <geom class="look_dark" size="0.045 0.0175" pos="0 0 0.0125" quat="0 1 0 0" type="capsule" contype="1" conaffinity="1"/>
        <body name="waist_roll_link" pos="-0.0039635 0 0.044">
          <inertial pos="0 2.3e-05 0" quat="0.5 0.5 -0.5 0.5" mass="0.086" diaginertia="8.245e-06 7.079e-06 6.339e-06"/>
          <joint name="waist_roll_joint" class="m5020_pair" range="-0.52 0.52" armature="0.00938529" damping="0.5" axis="1 0 0"/>
          <geom class="look_dark" size="0.025 0.025" quat="0.707107 0 -0.707107 0" type="capsule" contype="1" conaffinity="1"/>
          <body name="torso_link">
            <inertial pos="0.00203158 0.000339683 0.184568" quat="0.999803 -6.03319e-05 0.0198256 0.00131986" mass="7.818" diaginertia="0.121847 0.109825 0.0273735"/>
            <joint name="waist_pitch_joint" class="m5020_pair" range="-0.52 0.52" armature="0.00938529" damping="0.5" axis="0 1 0"/>
            <geom class="look" size="0.05 0.045" pos="0 0 0.07" quat="0.707107 0.707107 0 0" type="capsule" contype="1" conaffinity="1"/>
            <geom class="look" size="0.065 0.088 0.11" pos="0 0 0.19" type="box" contype="1" conaffinity="1"/>
            <geom class="look_dark" size="0.004 0.05 0.06" pos="0.066 0 0.2" type="box" contype="1" conaffinity="1" material="g1_accent"/>
            <geom class="look_dark" size="0.035 0.035" pos="0 0 0.335" quat="0 1 0 0" type="capsule" contype="1" conaffinity="1"/>
            <geom class="look" size="0.07" pos="0.005 0 0.43" contype="1" conaffinity="1"/>
            <geom class="look_dark" size="0.015 0.045 0.025" pos="0.06 0 0.435" type="box" contype="1" conaffinity="1"/>
            <geom name="torso_collision" class="touch" size="0.09 0.08" pos="0 0 0.17" quat="0 1 0 0" type="capsule"/>
            <geom name="head_collision" class="touch" size="0.07" pos="0.005 0 0.43"/>
            <body name="left_shoulder_pitch_link" pos="0.0039563 0.10022 0.24778" quat="0.990264 0.139201 1.38722e-05 -9.86868e-05">
              <inertial pos="0 0.035892 -0.011628" quat="0.654152 0.0130458 -0.326267 0.68225" mass="0.718" diaginertia="0.000465864 0.000432842 0.000406394"/>
              <joint name="left_shoulder_pitch_joint" class="m5020" range="-3.0892 2.6704" armature="0.00469264" damping="0.5" axis="0 1 0"/>
              <geom class="look_dark" size="0.035 0.0158114" pos="0 0.015 -0.005" quat="0.811242 0.58471 0 0" type="capsule" contype="1" conaffinity="1"/>
              <body name="left_shoulder_roll_link" pos="0 0.038 -0.013831" quat="0.990268 -0.139172 0 0">
                <inertial pos="-0.000227 0.00727 -0.063243" quat="0.701256 -0.0196223 -0.00710317 0.712604" mass="0.643" diaginertia="0.000691311 0.000618011 0.000388977"/>
                <joint name="left_shoulder_roll_joint" class="m5020" range="-1.5882 2.2515" armature="0.00469264" damping="0.5" axis="1 0 0"/>
                <geom class="look" size="0.034 0.0350143" pos="0 0.005 -0.05" quat="0.999898 0.0142813 0 0" type="capsule" contype="1" conaffinity="1"/>
                <site name="left_shoulder_payload" pos="-0.000227 0.00727 -0.063243"/>
                <body name="left_shoulder_yaw_link" pos="0 0.00624 -0.1032">
                  <inertial pos="0.010773 -0.002949 -0.072009" quat="0.716879 -0.0964829 -0.0679942 0.687134" mass="0.734" diaginertia="0.00106187 0.00103217 0.000400661"/>
                  <joint name="left_shoulder_yaw_joint" class="m5020" range="-2.618 2.618" armature="0.00469264" damping="0.5"/>
                  <geom class="look" size="0.032 0.037977" pos="0.006 0 -0.0375" quat="0.996855 0 -0.0792445 0" type="capsule" contype="1" conaffinity="1"/>
                  <body name="left_elbow_link" pos="0.015783 0 -0.080518">
                    <inertial pos="0.064956 0.004454 -0.010062" quat="0.541765 0.636132 0.388821 0.388129" mass="0.6" diaginertia="0.000443035 0.000421612 0.000259353"/>
                    <joint name="left_elbow_joint" class="m5020" range="-1.0472 2.0944" armature="0.00469264" damping="0.5" axis="0 1 0"/>
                    <geom class="look_dark" size="0.03 0.02" quat="0.707107 0.707107 0 0" type="capsule" contype="1" conaffinity="1"/>
                    <geom class="look" size="0.03 0.0425735" pos="0.0525 0 -0.0075" quat="0.727572 0 -0.686031 0" type="capsule" contype="1" conaffinity="1"/>
                    <site name="left_elbow_payload" pos="0.064956 0.004454 -0.010062"/>
                    <body name="left_wrist_roll_link" pos="0.1 0.00188791 -0.01">
                      <inertial pos="0.0171394 0.000537591 4.8864e-07" quat="0.575338 0.411667 -0.574906 0.411094" mass="0.085445" diaginertia="5.48211e-05 4.96646e-05 3.57798e-05"/>
                      <joint name="left_wrist_roll_joint" class="m5020" range="-1.97222 1.97222" armature="0.00469264" damping="0.5" axis="1 0 0"/>
                      <geom class="look" size="0.027 0.0175" pos="0.0175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="1" conaffinity="1"/>
                      <site name="left_wrist_payload" pos="0.0171394 0.000537591 4.8864e-07"/>
                      <body name="left_wrist_pitch_link" pos="0.038 0 0">
                        <inertial pos="0.0229999 -0.00111685 -0.00111658" quat="0.249998 0.661363 0.293036 0.643608" mass="0.48405" diaginertia="0.000430353 0.000429873 0.000164648"/>
                        <joint name="left_wrist_pitch_joint" class="m4010" range="-1.61443 1.61443" armature="0.005525" damping="0.5" axis="0 1 0"/>
                        <geom class="look_dark" size="0.028 0.0185" pos="0.0235 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="1" conaffinity="1"/>
                        <body name="left_wrist_yaw_link" pos="0.046 0 0">
                          <inertial pos="0.0708244 0.000191745 0.00161742" quat="0.510571 0.526295 0.468078 0.493188" mass="0.254576" diaginertia="0.000646113 0.000559993 0.000147566"/>
                          <joint name="left_wrist_yaw_joint" class="m4010" range="-1.61443 1.61443" armature="0.005525" damping="0.5"/>
                          <geom class="look" size="0.025 0.015" pos="0.02 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="1" conaffinity="1"/>
                          <geom class="look_dark" size="0.05 0.018 0.035" pos="0.09 0 0" type="box" contype="1" conaffinity="1"/>
                          <geom name="left_hand_collision" class="touch" size="0.035 0.035" pos="0.095 0 0" quat="0.707107 0 -0.707107 0" type="capsule"/>
                          <site name="left_hand" pos="0.08 0 0"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
            <body name="right_shoulder_pitch_link" pos="0.0039563 -0.10021 0.24778" quat="0.990264 -0.139201 1.38722e-05 9.86868e-05">
              <inertial pos="0 -0.035892 -0.011628" quat="0.68225 -0.326267 0.0130458 0.654152" mass="0.718" diaginertia="0.000465864 0.000432842 0.000406394"/>
              <joint name="right_shoulder_pitch_joint" class="m5020" range="-3.0892 2.6704" armature="0.00469264" damping="0.5" axis="0 1 0"/>
              <geom class="look_dark" size="0.035 0.0158114" pos="0 -0.015 -0.005" quat="0.811242 -0.58471 0 0" type="capsule" contype="1" conaffinity="1"/>
              <body name="right_shoulder_roll_link" pos="0 -0.038 -0.013831" quat="0.990268 0.139172 0 0">
                <inertial pos="-0.000227 -0.00727 -0.063243" quat="0.712604 -0.00710317 -0.0196223 0.701256" mass="0.643" diaginertia="0.000691311 0.000618011 0.000388977"/>
                <joint name="right_shoulder_roll_joint" class="m5020" range="-2.2515 1.5882" armature="0.00469264" damping="0.5" axis="1 0 0"/>
                <geom class="look" size="0.034 0.0350143" pos="0 -0.005 -0.05" quat="0.999898 -0.0142813 0 0" type="capsule" contype="1" conaffinity="1"/>
                <site name="right_shoulder_payload" pos="-0.000227 -0.00727 -0.063243"/>
                <body name="right_shoulder_yaw_link" pos="0 -0.00624 -0.1032">
                  <inertial pos="0.010773 0.002949 -0.072009" quat="0.687134 -0.0679942 -0.0964829 0.716879" mass="0.734" diaginertia="0.00106187 0.00103217 0.000400661"/>
                  <joint name="right_shoulder_yaw_joint" class="m5020" range="-2.618 2.618" armature="0.00469264" damping="0.5"/>
                  <geom class="look" size="0.032 0.037977" pos="0.006 0 -0.0375" quat="0.996855 0 -0.0792445 0" type="capsule" contype="1" conaffinity="1"/>
                  <body name="right_elbow_link" pos="0.015783 0 -0.080518">
                    <inertial pos="0.064956 -0.004454 -0.010062" quat="0.388129 0.388821 0.636132 0.541765" mass="0.6" diaginertia="0.000443035 0.000421612 0.000259353"/>
                    <joint name="right_elbow_joint" class="m5020" range="-1.0472 2.0944" armature="0.00469264" damping="0.5" axis="0 1 0"/>
                    <geom class="look_dark" size="0.03 0.02" quat="0.707107 0.707107 0 0" type="capsule" contype="1" conaffinity="1"/>
                    <geom class="look" size="0.03 0.0425735" pos="0.0525 0 -0.0075" quat="0.727572 0 -0.686031 0" type="capsule" contype="1" conaffinity="1"/>
                    <site name="right_elbow_payload" pos="0.064956 -0.004454 -0.010062"/>
                    <body name="right_wrist_roll_link" pos="0.1 -0.00188791 -0.01">
                      <inertial pos="0.0171394 -0.000537591 4.8864e-07" quat="0.411667 0.575338 -0.411094 0.574906" mass="0.085445" diaginertia="5.48211e-05 4.96646e-05 3.57798e-05"/>
                      <joint name="right_wrist_roll_joint" class="m5020" range="-1.97222 1.97222" armature="0.00469264" damping="0.5" axis="1 0 0"/>
                      <geom class="look" size="0.027 0.0175" pos="0.0175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="1" conaffinity="1"/>
                      <site name="right_wrist_payload" pos="0.0171394 -0.000537591 4.8864e-07"/>
                      <body name="right_wrist_pitch_link" pos="0.038 0 0">
                        <inertial pos="0.0229999 0.00111685 -0.00111658" quat="0.643608 0.293036 0.661363 0.249998" mass="0.48405" diaginertia="0.000430353 0.000429873 0.000164648"/>
                        <joint name="right_wrist_pitch_joint" class="m4010" range="-1.61443 1.61443" armature="0.005525" damping="0.5" axis="0 1 0"/>
                        <geom class="look_dark" size="0.028 0.0185" pos="0.0235 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="1" conaffinity="1"/>
                        <body name="right_wrist_yaw_link" pos="0.046 0 0">
                          <inertial pos="0.0708244 -0.000191745 0.00161742" quat="0.493188 0.468078 0.526295 0.510571" mass="0.254576" diaginertia="0.000646113 0.000559993 0.000147566"/>
                          <joint name="right_wrist_yaw_joint" class="m4010" range="-1.61443 1.61443" armature="0.005525" damping="0.5"/>
                          <geom class="look" size="0.025 0.015" pos="0.02 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="1" conaffinity="1"/>
                          <geom class="look_dark" size="0.05 0.018 0.035" pos="0.09 0 0" type="box" contype="1" conaffinity="1"/>
                          <geom name="right_hand_collision" class="touch" size="0.035 0.035" pos="0.095 0 0" quat="0.707107 0 -0.707107 0" type="capsule"/>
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

  <contact>
    <pair geom1="floor" geom2="left_foot_1" name="left_foot_1_floor"/>
    <pair geom1="floor" geom2="left_foot_2" name="left_foot_2_floor"/>
    <pair geom1="floor" geom2="left_foot_3" name="left_foot_3_floor"/>
    <pair geom1="floor" geom2="left_foot_4" name="left_foot_4_floor"/>
    <pair geom1="floor" geom2="right_foot_1" name="right_foot_1_floor"/>
    <pair geom1="floor" geom2="right_foot_2" name="right_foot_2_floor"/>
    <pair geom1="floor" geom2="right_foot_3" name="right_foot_3_floor"/>
    <pair geom1="floor" geom2="right_foot_4" name="right_foot_4_floor"/>
    <pair geom1="floor" geom2="pelvis_collision" name="pelvis_floor" friction="0.8 0.8"/>
    <pair geom1="floor" geom2="torso_collision" name="torso_floor" friction="0.8 0.8"/>
    <pair geom1="floor" geom2="head_collision" name="head_floor" friction="0.8 0.8"/>
    <pair geom1="floor" geom2="left_hand_collision" name="left_hand_floor" friction="0.8 0.8"/>
    <pair geom1="floor" geom2="right_hand_collision" name="right_hand_floor" friction="0.8 0.8"/>
    <pair geom1="floor" geom2="left_knee_collision" name="left_knee_floor" friction="0.8 0.8"/>
    <pair geom1="floor" geom2="right_knee_collision" name="right_knee_floor" friction="0.8 0.8"/>
    <exclude body1="left_elbow_link" body2="left_wrist_pitch_link"/>
    <exclude body1="torso_link" body2="left_elbow_link"/>
    <exclude body1="left_hip_pitch_link" body2="left_wrist_pitch_link"/>
    <exclude body1="left_hip_pitch_link" body2="left_wrist_yaw_link"/>
    <exclude body1="left_hip_roll_link" body2="left_wrist_pitch_link"/>
    <exclude body1="left_hip_roll_link" body2="left_wrist_yaw_link"/>
    <exclude body1="pelvis" body2="left_hip_roll_link"/>
    <exclude body1="torso_link" body2="left_shoulder_roll_link"/>
    <exclude body1="torso_link" body2="left_shoulder_yaw_link"/>
    <exclude body1="pelvis" body2="right_hip_roll_link"/>
    <exclude body1="right_hip_roll_link" body2="right_elbow_link"/>
    <exclude body1="right_elbow_link" body2="right_wrist_pitch_link"/>
    <exclude body1="torso_link" body2="right_elbow_link"/>
    <exclude body1="right_hip_pitch_link" body2="right_wrist_pitch_link"/>
    <exclude body1="right_hip_pitch_link" body2="right_wrist_yaw_link"/>
    <exclude body1="right_hip_roll_link" body2="right_wrist_pitch_link"/>
    <exclude body1="right_hip_roll_link" body2="right_wrist_roll_link"/>
    <exclude body1="right_hip_roll_link" body2="right_wrist_yaw_link"/>
    <exclude body1="torso_link" body2="right_shoulder_yaw_link"/>
    <exclude body1="waist_yaw_link" body2="torso_link"/>
  </contact>

  <actuator>
    <general name="left_hip_pitch" class="m7520_14" joint="left_hip_pitch_joint" ctrlrange="-2.5307 2.8798"/>
    <general name="left_hip_roll" class="m7520_22" joint="left_hip_roll_joint" ctrlrange="-0.5236 2.9671"/>
    <general name="left_hip_yaw" class="m7520_14" joint="left_hip_yaw_joint" ctrlrange="-2.7576 2.7576"/>
    <general name="left_knee" class="m7520_22" joint="left_knee_joint" ctrlrange="-0.087267 2.8798"/>
    <general name="left_ankle_pitch" class="m5020_pair" joint="left_ankle_pitch_joint" ctrlrange="-0.87267 0.5236"/>
    <general name="left_ankle_roll" class="m5020_pair" joint="left_ankle_roll_joint" ctrlrange="-0.2618 0.2618"/>
    <general name="right_hip_pitch" class="m7520_14" joint="right_hip_pitch_joint" ctrlrange="-2.5307 2.8798"/>
    <general name="right_hip_roll" class="m7520_22" joint="right_hip_roll_joint" ctrlrange="-2.9671 0.5236"/>
    <general name="right_hip_yaw" class="m7520_14" joint="right_hip_yaw_joint" ctrlrange="-2.7576 2.7576"/>
    <general name="right_knee" class="m7520_22" joint="right_knee_joint" ctrlrange="-0.087267 2.8798"/>
    <general name="right_ankle_pitch" class="m5020_pair" joint="right_ankle_pitch_joint" ctrlrange="-0.87267 0.5236"/>
    <general name="right_ankle_roll" class="m5020_pair" joint="right_ankle_roll_joint" ctrlrange="-0.2618 0.2618"/>
    <general name="waist_yaw" class="m7520_14" joint="waist_yaw_joint" ctrlrange="-2.618 2.618"/>
    <general name="waist_roll" class="m5020_pair" joint="waist_roll_joint" ctrlrange="-0.52 0.52"/>
    <general name="waist_pitch" class="m5020_pair" joint="waist_pitch_joint" ctrlrange="-0.52 0.52"/>
    <general name="left_shoulder_pitch" class="m5020" joint="left_shoulder_pitch_joint" ctrlrange="-3.0892 2.6704"/>
    <general name="left_shoulder_roll" class="m5020" joint="left_shoulder_roll_joint" ctrlrange="-1.5882 2.2515"/>
    <general name="left_shoulder_yaw" class="m5020" joint="left_shoulder_yaw_joint" ctrlrange="-2.618 2.618"/>
    <general name="left_elbow" class="m5020" joint="left_elbow_joint" ctrlrange="-1.0472 2.0944"/>
    <general name="left_wrist_roll" class="m5020" joint="left_wrist_roll_joint" ctrlrange="-1.97222 1.97222"/>
    <general name="left_wrist_pitch" class="m4010" joint="left_wrist_pitch_joint" ctrlrange="-1.61443 1.61443"/>
    <general name="left_wrist_yaw" class="m4010" joint="left_wrist_yaw_joint" ctrlrange="-1.61443 1.61443"/>
    <general name="right_shoulder_pitch" class="m5020" joint="right_shoulder_pitch_joint" ctrlrange="-3.0892 2.6704"/>
    <general name="right_shoulder_roll" class="m5020" joint="right_shoulder_roll_joint" ctrlrange="-2.2515 1.5882"/>
    <general name="right_shoulder_yaw" class="m5020" joint="right_shoulder_yaw_joint" ctrlrange="-2.618 2.618"/>
    <general name="right_elbow" class="m5020" joint="right_elbow_joint" ctrlrange="-1.0472 2.0944"/>
    <general name="right_wrist_roll" class="m5020" joint="right_wrist_roll_joint" ctrlrange="-1.97222 1.97222"/>
    <general name="right_wrist_pitch" class="m4010" joint="right_wrist_pitch_joint" ctrlrange="-1.61443 1.61443"/>
    <general name="right_wrist_yaw" class="m4010" joint="right_wrist_yaw_joint" ctrlrange="-1.61443 1.61443"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.785621 1 -9.74e-07 -0.000143717 -7.176e-06 -0.1 0 0 0.3 -0.2 0 -0.1 0 0 0.3 -0.2 0 0 0 0 0.2 0.2 0 1.28 0 0 0 0.2 -0.2 0 1.28 0 0 0" ctrl="-0.117104 -0.003944 0.002641 0.263019 -0.013187 -2.5e-05 -0.117164 0.003928 -0.002631 0.263068 -0.01347 -2.5e-05 0 0.000928 0.027953 0.241058 0.298363 0.010078 1.27742 -1.1e-05 -0.002144 0.002139 0.241058 -0.298364 -0.010078 1.27742 1.1e-05 -0.002144 -0.002139"/>
  </keyframe>
</mujoco>
