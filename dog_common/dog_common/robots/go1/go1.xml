<!-- Unitree Go1: 12 joints (hip abduction, thigh and calf pitch per leg), torque motors, primitive shapes only.
     Sources: [M] MuJoCo Menagerie unitree_go1/go1.xml (link offsets, masses, inertias, joint ranges, armature,
     frictionloss, torque limits, collision primitives, foot contact); [P] MuJoCo Playground
     _src/locomotion/go1/xmls/go1_mjx_feetonly.xml, base.py and joystick.py (timestep, integrator, IMU site, sensors,
     camera, zero passive damping). Legs in the project's order FL, FR, RL, RR (Unitree's SDK counts FR, FL, RR, RL). -->
<mujoco model="go1">
  <compiler angle="radian" autolimits="true"/>
  <!-- [P] sim_dt 0.004 s and implicitfast; [M] elliptic friction cones with impratio 100 (feet that do not creep). -->
  <option timestep="0.004" integrator="implicitfast" cone="elliptic" impratio="100"/>

  <default>
    <!-- [M] armature 0.01 kg·m², frictionloss 0.2 N·m. Passive damping 0: [P] base.py removes [M]'s 2 (abduction 1)
         N·m·s/rad because the drive's Kd is the joint's damping; at 10 rad/s it would take 20 of the 23.7 N·m. -->
    <joint type="hinge" axis="0 1 0" damping="0" armature="0.01" frictionloss="0.2"/>
    <geom contype="0" conaffinity="0" rgba="0.15 0.15 0.17 1"/>
    <!-- [M] forcerange of the hip and thigh servos: 23.7 N·m. -->
    <motor ctrlrange="-23.7 23.7"/>
    <default class="abduction">
      <!-- [M] ±0.863 rad. -->
      <joint axis="1 0 0" range="-0.863 0.863"/>
    </default>
    <default class="hip">
      <!-- [M] thigh pitch -0.686 to 4.501 rad. -->
      <joint range="-0.686 4.501"/>
    </default>
    <default class="knee">
      <!-- [M] calf -2.818 to -0.888 rad; its servo's forcerange 35.55 N·m. -->
      <joint range="-2.818 -0.888"/>
      <motor ctrlrange="-35.55 35.55"/>
    </default>
    <!-- [M] collision primitives (friction 0.6, condim 1, margin 1 mm); here they touch the ground only, not each other. -->
    <default class="collision">
      <geom contype="2" conaffinity="1" friction="0.6" condim="1" margin="0.001" type="capsule"
            rgba="0.55 0.56 0.6 1"/>
      <default class="hip_left1">
        <geom size="0.046 0.02" pos="0 0.045 0" quat="1 1 0 0" type="cylinder"/>
      </default>
      <default class="hip_left2">
        <geom size="0.031 0.02" pos="0 0.065 0" quat="1 1 0 0" type="cylinder"/>
      </default>
      <default class="hip_left3">
        <geom size="0.046 0.02" quat="1 1 0 0" type="cylinder"/>
      </default>
      <default class="hip_right1">
        <geom size="0.046 0.02" pos="0 -0.045 0" quat="1 1 0 0" type="cylinder"/>
      </default>
      <default class="hip_right2">
        <geom size="0.031 0.02" pos="0 -0.065 0" quat="1 1 0 0" type="cylinder"/>
      </default>
      <default class="hip_right3">
        <geom size="0.046 0.02" quat="1 1 0 0" type="cylinder"/>
      </default>
      <default class="thigh1">
        <geom size="0.015" fromto="-0.02 0 0 -0.02 0 -0.16"/>
      </default>
      <default class="thigh2">
        <geom size="0.015" fromto="0 0 0 -0.02 0 -0.1"/>
      </default>
      <default class="thigh3">
        <geom size="0.015" fromto="-0.02 0 -0.16 0 0 -0.2"/>
      </default>
      <default class="calf1">
        <geom size="0.01" fromto="0 0 0 0.02 0 -0.13"/>
      </default>
      <default class="calf2">
        <geom size="0.01" fromto="0.02 0 -0.13 0 0 -0.2"/>
      </default>
      <!-- [M] foot: sphere of 23 mm radius at the calf's end, 0.213 m below the knee, friction 0.8, condim 6. MuJoCo's
           default contact softness instead of [M]'s solimp 0.015 1 0.031, under which the standing feet sink 17 mm
           into the floor while the stance height and foot sites take the sphere resting on it (here 0.3 mm). -->
      <default class="foot">
        <geom type="sphere" size="0.023" pos="0 0 -0.213" priority="1" condim="6"
              friction="0.8 0.02 0.01" rgba="0.05 0.05 0.05 1"/>
      </default>
    </default>
  </default>

  <visual>
    <global offwidth="960" offheight="540"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.65 0.65 0.65"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="1"
          friction="1.0 0.02 0.01"/>

    <!-- The home keyframe sets the height; the hips are level with the trunk's origin. -->
    <body name="trunk" pos="0 0 0.288">
      <!-- [P] the tracking camera, named track as the project's renderers look it up. -->
      <camera name="track" mode="trackcom" pos="0.846 -1.3 0.316" xyaxes="0.866 0.500 0.000 -0.171 0.296 0.940"/>
      <freejoint name="root"/>
      <!-- [M] trunk: 5.204 kg. -->
      <inertial pos="0.0223 0.002 -0.0005" quat="-0.00342088 0.705204 0.000106698 0.708996" mass="5.204"
                diaginertia="0.0716565 0.0630105 0.0168101"/>
      <geom name="trunk" class="collision" size="0.125 0.04 0.057" type="box" rgba="0.2 0.2 0.22 1"/>
      <geom class="collision" quat="1 0 1 0" pos="0 -0.04 0" size="0.058 0.125" type="cylinder" rgba="0.2 0.2 0.22 1"/>
      <geom class="collision" quat="1 0 1 0" pos="0 0.04 0" size="0.058 0.125" type="cylinder" rgba="0.2 0.2 0.22 1"/>
      <geom class="collision" pos="0.25 0 0" size="0.005 0.06 0.05" type="box"/>
      <geom class="collision" pos="0.25 0.06 -0.01" size="0.009 0.035"/>
      <geom class="collision" pos="0.25 -0.06 -0.01" size="0.009 0.035"/>
      <geom class="collision" pos="0.25 0 -0.05" size="0.01 0.06" quat="1 1 0 0"/>
      <geom class="collision" pos="0.255 0 0.0355" size="0.021 0.052" quat="1 1 0 0"/>
      <!-- [P] IMU at Unitree's imu_link, axes aligned with the trunk. -->
      <site name="imu" pos="-0.01592 -0.06659 -0.00617" size="0.01"/>

      <!-- [M] hips 0.1881 m ahead or behind the trunk's origin and 0.04675 m to the side. -->
      <body name="FL_hip" pos="0.1881 0.04675 0">
        <inertial pos="-0.0049166 -0.00762615 -8.865e-05" quat="0.482891 0.495027 0.514169 0.507341" mass="0.68"
                  diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint class="abduction" name="FL_hip_joint"/>
        <geom class="hip_left1"/>
        <geom class="hip_left2"/>
        <!-- [M] thigh joint 0.08 m beside the abduction axis; thigh 1.009 kg, 0.213 m. -->
        <body name="FL_thigh" pos="0 0.08 0">
          <inertial pos="-0.00304722 -0.019315 -0.0305004" quat="0.753383 0.0775126 -0.0272313 0.65243" mass="1.009"
                    diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint class="hip" name="FL_thigh_joint"/>
          <geom class="thigh1"/>
          <geom class="thigh2"/>
          <geom class="thigh3"/>
          <!-- [M] calf 0.195862 kg, knee to foot centre 0.213 m. -->
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.00429862 0.000976676 -0.146197" quat="0.691246 0.00357467 0.00511118 0.722592"
                      mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint class="knee" name="FL_calf_joint"/>
            <geom class="calf1"/>
            <geom class="calf2"/>
            <geom name="FL_foot" class="foot"/>
            <site name="FL_foot" pos="0 0 -0.213" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="FR_hip" pos="0.1881 -0.04675 0">
        <inertial pos="-0.0049166 0.00762615 -8.865e-05" quat="0.507341 0.514169 0.495027 0.482891" mass="0.68"
                  diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint class="abduction" name="FR_hip_joint"/>
        <geom class="hip_right1"/>
        <geom class="hip_right2"/>
        <body name="FR_thigh" pos="0 -0.08 0">
          <inertial pos="-0.00304722 0.019315 -0.0305004" quat="0.65243 -0.0272313 0.0775126 0.753383" mass="1.009"
                    diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint class="hip" name="FR_thigh_joint"/>
          <geom class="thigh1"/>
          <geom class="thigh2"/>
          <geom class="thigh3"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.00429862 0.000976676 -0.146197" quat="0.691246 0.00357467 0.00511118 0.722592"
                      mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint class="knee" name="FR_calf_joint"/>
            <geom class="calf1"/>
            <geom class="calf2"/>
            <geom name="FR_foot" class="foot"/>
            <site name="FR_foot" pos="0 0 -0.213" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="RL_hip" pos="-0.1881 0.04675 0">
        <inertial pos="0.0049166 -0.00762615 -8.865e-05" quat="0.514169 0.507341 0.482891 0.495027" mass="0.68"
                  diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint class="abduction" name="RL_hip_joint"/>
        <geom class="hip_left1"/>
        <geom class="hip_left2"/>
        <geom class="hip_left3"/>
        <body name="RL_thigh" pos="0 0.08 0">
          <inertial pos="-0.00304722 -0.019315 -0.0305004" quat="0.753383 0.0775126 -0.0272313 0.65243" mass="1.009"
                    diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint class="hip" name="RL_thigh_joint"/>
          <geom class="thigh1"/>
          <geom class="thigh2"/>
          <geom class="thigh3"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0.00429862 0.000976676 -0.146197" quat="0.691246 0.00357467 0.00511118 0.722592"
                      mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint class="knee" name="RL_calf_joint"/>
            <geom class="calf1"/>
            <geom class="calf2"/>
            <geom name="RL_foot" class="foot"/>
            <site name="RL_foot" pos="0 0 -0.213" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="RR_hip" pos="-0.1881 -0.04675 0">
        <inertial pos="0.0049166 0.00762615 -8.865e-05" quat="0.495027 0.482891 0.507341 0.514169" mass="0.68"
                  diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint class="abduction" name="RR_hip_joint"/>
        <geom class="hip_right1"/>
        <geom class="hip_right2"/>
        <geom class="hip_right3"/>
        <body name="RR_thigh" pos="0 -0.08 0">
          <inertial pos="-0.00304722 0.019315 -0.0305004" quat="0.65243 -0.0272313 0.0775126 0.753383" mass="1.009"
                    diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint class="hip" name="RR_thigh_joint"/>
          <geom class="thigh1"/>
          <geom class="thigh2"/>
          <geom class="thigh3"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0.00429862 0.000976676 -0.146197" quat="0.691246 0.00357467 0.00511118 0.722592"
                      mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint class="knee" name="RR_calf_joint"/>
            <geom class="calf1"/>
            <geom class="calf2"/>
            <geom name="RR_foot" class="foot"/>
            <site name="RR_foot" pos="0 0 -0.213" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Torque motors driven by the executor's PD efforts, in the spec's joint order. -->
  <actuator>
    <motor class="abduction" name="FL_hip_joint" joint="FL_hip_joint"/>
    <motor class="hip" name="FL_thigh_joint" joint="FL_thigh_joint"/>
    <motor class="knee" name="FL_calf_joint" joint="FL_calf_joint"/>
    <motor class="abduction" name="FR_hip_joint" joint="FR_hip_joint"/>
    <motor class="hip" name="FR_thigh_joint" joint="FR_thigh_joint"/>
    <motor class="knee" name="FR_calf_joint" joint="FR_calf_joint"/>
    <motor class="abduction" name="RL_hip_joint" joint="RL_hip_joint"/>
    <motor class="hip" name="RL_thigh_joint" joint="RL_thigh_joint"/>
    <motor class="knee" name="RL_calf_joint" joint="RL_calf_joint"/>
    <motor class="abduction" name="RR_hip_joint" joint="RR_hip_joint"/>
    <motor class="hip" name="RR_thigh_joint" joint="RR_thigh_joint"/>
    <motor class="knee" name="RR_calf_joint" joint="RR_calf_joint"/>
  </actuator>

  <!-- [P] gyro, accelerometer and local linear velocity (velocimeter) at the IMU; names as the project reads them. -->
  <sensor>
    <framequat name="imu_orientation" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <velocimeter name="imu_local_linvel" site="imu"/>
  </sensor>

  <!-- Standing pose: feet under the thigh joints, trunk at 0.288 m (stance 0.265 m + foot radius 0.023 m);
       angles from SPEC.kinematics.ik(leg, 0, 0, -0.265), close to [M]'s home (thigh 0.9, calf -1.8 rad). -->
  <keyframe>
    <key name="home"
         qpos="0 0 0.288 1 0 0 0
               0 0.899418 -1.798836  0 0.899418 -1.798836
               0 0.899418 -1.798836  0 0.899418 -1.798836"/>
  </keyframe>
</mujoco>
