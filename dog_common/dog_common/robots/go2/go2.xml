<!-- Unitree Go2: 12 joints (hip abduction, thigh and calf pitch per leg), torque motors, primitive shapes only.
     Sources: [M] MuJoCo Menagerie unitree_go2/go2.xml (link offsets, masses, inertias, joint ranges, armature,
     frictionloss, torque limits, collision primitives, IMU site, foot contact); [P] MuJoCo Playground's Go1
     (_src/locomotion/go1: joystick.py, base.py, xmls/go1_mjx_feetonly.xml), a robot of the same build, for the
     timestep, integrator, sensors, camera and zero passive damping. Legs in the project's order FL, FR, RL, RR
     (Unitree's SDK counts FR, FL, RR, RL). -->
<mujoco model="go2">
  <compiler angle="radian" autolimits="true"/>
  <!-- [P] sim_dt 0.004 s and implicitfast; [M] elliptic friction cones with impratio 100 (feet that do not creep). -->
  <option timestep="0.004" integrator="implicitfast" cone="elliptic" impratio="100"/>

  <default>
    <!-- [M] armature 0.01 kg·m², frictionloss 0.2 N·m. Passive damping 0: as [P] removes it from its Go1 (the drive's
         Kd is the joint's damping), here from [M]'s 2 N·m·s/rad, which at 10 rad/s would take 20 of the 23.7 N·m. -->
    <joint type="hinge" axis="0 1 0" damping="0" armature="0.01" frictionloss="0.2"/>
    <geom contype="0" conaffinity="0" rgba="0.15 0.15 0.17 1"/>
    <!-- [M] hip and thigh motors: 23.7 N·m. -->
    <motor ctrlrange="-23.7 23.7"/>
    <default class="abduction">
      <!-- [M] ±1.0472 rad. -->
      <joint axis="1 0 0" range="-1.0472 1.0472"/>
    </default>
    <default class="hip">
      <!-- [M] thigh pitch: front -1.5708 to 3.4907 rad, hind -0.5236 to 4.5379 rad. -->
      <default class="front_hip">
        <joint range="-1.5708 3.4907"/>
      </default>
      <default class="back_hip">
        <joint range="-0.5236 4.5379"/>
      </default>
    </default>
    <default class="knee">
      <!-- [M] calf -2.7227 to -0.83776 rad; its motor 45.43 N·m. -->
      <joint range="-2.7227 -0.83776"/>
      <motor ctrlrange="-45.43 45.43"/>
    </default>
    <!-- [M] collision primitives (friction 0.6, condim 1, margin 1 mm); here they touch the ground only, not each other. -->
    <default class="collision">
      <geom contype="2" conaffinity="1" friction="0.6" condim="1" margin="0.001" rgba="0.55 0.56 0.6 1"/>
      <!-- [M] foot: sphere of 22 mm radius, 0.213 m below the knee, friction 0.8, condim 6. Centred on the calf's axis
           (in [M] 2 mm behind it) as the leg kinematics take the calf straight; MuJoCo's default contact softness
           instead of [M]'s solimp 0.015 1 0.031, under which the standing feet sink into the floor by most of
           their radius while the stance height and foot sites take the sphere resting on it. -->
      <default class="foot">
        <geom type="sphere" size="0.022" pos="0 0 -0.213" priority="1" condim="6" friction="0.8 0.02 0.01"
              rgba="0.05 0.05 0.05 1"/>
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

    <!-- The home keyframe sets the height; the hips are level with the base's origin. -->
    <body name="base" pos="0 0 0.287">
      <!-- [P] the Go1's tracking camera, named track as the project's renderers look it up. -->
      <camera name="track" mode="trackcom" pos="0.846 -1.3 0.316" xyaxes="0.866 0.500 0.000 -0.171 0.296 0.940"/>
      <freejoint name="root"/>
      <!-- [M] base: 6.921 kg. -->
      <inertial pos="0.021112 0 -0.005366" quat="-0.000543471 0.713435 -0.00173769 0.700719" mass="6.921"
                diaginertia="0.107027 0.0980771 0.0244531"/>
      <geom name="base" class="collision" size="0.1881 0.04675 0.057" type="box" rgba="0.2 0.2 0.22 1"/>
      <geom class="collision" size="0.05 0.045" pos="0.285 0 0.01" type="cylinder" rgba="0.2 0.2 0.22 1"/>
      <geom class="collision" size="0.047" pos="0.293 0 -0.06" type="sphere" rgba="0.2 0.2 0.22 1"/>
      <!-- [M] IMU, axes aligned with the base. -->
      <site name="imu" pos="-0.02557 0 0.04232" size="0.01"/>

      <!-- [M] hips 0.1934 m ahead or behind the base's origin and 0.0465 m to the side; hip 0.678 kg. -->
      <body name="FL_hip" pos="0.1934 0.0465 0">
        <inertial pos="-0.0054 0.00194 -0.000105" quat="0.497014 0.499245 0.505462 0.498237" mass="0.678"
                  diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint class="abduction" name="FL_hip_joint"/>
        <geom class="collision" size="0.046 0.02" pos="0 0.08 0" quat="1 1 0 0" type="cylinder"/>
        <!-- [M] thigh joint 0.0955 m beside the abduction axis; thigh 1.152 kg, 0.213 m. -->
        <body name="FL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" quat="0.829533 0.0847635 -0.0200632 0.551623" mass="1.152"
                    diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint class="front_hip" name="FL_thigh_joint"/>
          <geom class="collision" size="0.1065 0.01225 0.017" pos="0 0 -0.1065" quat="0.707107 0 0.707107 0" type="box"/>
          <!-- [M] calf 0.241352 kg, knee to foot centre 0.213 m. -->
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" quat="0.710672 0.00154099 -0.00450087 0.703508"
                      mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint class="knee" name="FL_calf_joint"/>
            <geom class="collision" size="0.012 0.06" pos="0.008 0 -0.06" quat="0.994493 0 -0.104807 0" type="cylinder"/>
            <geom class="collision" size="0.011 0.0325" pos="0.02 0 -0.148" quat="0.999688 0 0.0249974 0" type="cylinder"/>
            <geom name="FL_foot" class="foot"/>
            <site name="FL_foot" pos="0 0 -0.213" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="FR_hip" pos="0.1934 -0.0465 0">
        <inertial pos="-0.0054 -0.00194 -0.000105" quat="0.498237 0.505462 0.499245 0.497014" mass="0.678"
                  diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint class="abduction" name="FR_hip_joint"/>
        <geom class="collision" size="0.046 0.02" pos="0 -0.08 0" quat="1 1 0 0" type="cylinder"/>
        <body name="FR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" quat="0.551623 -0.0200632 0.0847635 0.829533" mass="1.152"
                    diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint class="front_hip" name="FR_thigh_joint"/>
          <geom class="collision" size="0.1065 0.01225 0.017" pos="0 0 -0.1065" quat="0.707107 0 0.707107 0" type="box"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" quat="0.703508 -0.00450087 0.00154099 0.710672"
                      mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint class="knee" name="FR_calf_joint"/>
            <geom class="collision" size="0.013 0.06" pos="0.01 0 -0.06" quat="0.995004 0 -0.0998334 0" type="cylinder"/>
            <geom class="collision" size="0.011 0.0325" pos="0.02 0 -0.148" quat="0.999688 0 0.0249974 0" type="cylinder"/>
            <geom name="FR_foot" class="foot"/>
            <site name="FR_foot" pos="0 0 -0.213" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="RL_hip" pos="-0.1934 0.0465 0">
        <inertial pos="0.0054 0.00194 -0.000105" quat="0.505462 0.498237 0.497014 0.499245" mass="0.678"
                  diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint class="abduction" name="RL_hip_joint"/>
        <geom class="collision" size="0.046 0.02" pos="0 0.08 0" quat="1 1 0 0" type="cylinder"/>
        <body name="RL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" quat="0.829533 0.0847635 -0.0200632 0.551623" mass="1.152"
                    diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint class="back_hip" name="RL_thigh_joint"/>
          <geom class="collision" size="0.1065 0.01225 0.017" pos="0 0 -0.1065" quat="0.707107 0 0.707107 0" type="box"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" quat="0.710672 0.00154099 -0.00450087 0.703508"
                      mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint class="knee" name="RL_calf_joint"/>
            <geom class="collision" size="0.013 0.06" pos="0.01 0 -0.06" quat="0.995004 0 -0.0998334 0" type="cylinder"/>
            <geom class="collision" size="0.011 0.0325" pos="0.02 0 -0.148" quat="0.999688 0 0.0249974 0" type="cylinder"/>
            <geom name="RL_foot" class="foot"/>
            <site name="RL_foot" pos="0 0 -0.213" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="RR_hip" pos="-0.1934 -0.0465 0">
        <inertial pos="0.0054 -0.00194 -0.000105" quat="0.499245 0.497014 0.498237 0.505462" mass="0.678"
                  diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint class="abduction" name="RR_hip_joint"/>
        <geom class="collision" size="0.046 0.02" pos="0 -0.08 0" quat="1 1 0 0" type="cylinder"/>
        <body name="RR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" quat="0.551623 -0.0200632 0.0847635 0.829533" mass="1.152"
                    diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint class="back_hip" name="RR_thigh_joint"/>
          <geom class="collision" size="0.1065 0.01225 0.017" pos="0 0 -0.1065" quat="0.707107 0 0.707107 0" type="box"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" quat="0.703508 -0.00450087 0.00154099 0.710672"
                      mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint class="knee" name="RR_calf_joint"/>
            <geom class="collision" size="0.013 0.06" pos="0.01 0 -0.06" quat="0.995004 0 -0.0998334 0" type="cylinder"/>
            <geom class="collision" size="0.011 0.0325" pos="0.02 0 -0.148" quat="0.999688 0 0.0249974 0" type="cylinder"/>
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

  <!-- Standing pose: feet under the thigh joints, base at 0.287 m (stance 0.265 m + foot radius 0.022 m);
       angles from SPEC.kinematics.ik(leg, 0, 0, -0.265), close to [M]'s home (thigh 0.9, calf -1.8 rad). -->
  <keyframe>
    <key name="home"
         qpos="0 0 0.287 1 0 0 0
               0 0.899418 -1.798836  0 0.899418 -1.798836
               0 0.899418 -1.798836  0 0.899418 -1.798836"/>
  </keyframe>
</mujoco>
