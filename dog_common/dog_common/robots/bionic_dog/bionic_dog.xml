<!-- Bionic Dog: 12-joint quadruped (hip, knee, ankle pitch per leg), torque actuators. -->
<mujoco model="bionic_dog">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <joint type="hinge" axis="0 1 0" damping="0.5" armature="0.01"/>
    <geom contype="0" conaffinity="0" rgba="0.25 0.35 0.55 1"/>
    <motor ctrlrange="-80 80"/>
    <default class="hip">
      <joint range="-1.5 1.5"/>
    </default>
    <default class="knee">
      <joint range="-0.2 2.5"/>
    </default>
    <default class="ankle">
      <joint range="-1.8 1.2"/>
    </default>
    <default class="toe">
      <geom type="sphere" size="0.025" contype="2" conaffinity="1" friction="1.0 0.02 0.01"
            condim="3" rgba="0.1 0.1 0.1 1" mass="0.05"/>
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

    <body name="torso" pos="0 0 0.70">
      <camera name="track" mode="trackcom" pos="0.5 -2.5 0.4" xyaxes="1 0.2 0 0 0 1"/>
      <freejoint name="root"/>
      <geom name="torso" type="box" size="0.4 0.15 0.05" mass="15" contype="2" conaffinity="1"
            rgba="0.8 0.5 0.2 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <body name="fl_thigh" pos="0.33 0.17 0">
        <joint name="fl_hip" class="hip"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.03" mass="1.2"/>
        <body name="fl_shank" pos="0 0 -0.30">
          <joint name="fl_knee" class="knee"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.025" mass="0.6"/>
          <body name="fl_foot" pos="0 0 -0.30">
            <joint name="fl_ankle" class="ankle"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.02" mass="0.2"/>
            <geom name="fl_toe" class="toe" pos="0 0 -0.12"/>
            <site name="fl_foot" pos="0 0 -0.12" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="fr_thigh" pos="0.33 -0.17 0">
        <joint name="fr_hip" class="hip"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.03" mass="1.2"/>
        <body name="fr_shank" pos="0 0 -0.30">
          <joint name="fr_knee" class="knee"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.025" mass="0.6"/>
          <body name="fr_foot" pos="0 0 -0.30">
            <joint name="fr_ankle" class="ankle"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.02" mass="0.2"/>
            <geom name="fr_toe" class="toe" pos="0 0 -0.12"/>
            <site name="fr_foot" pos="0 0 -0.12" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="hl_thigh" pos="-0.33 0.17 0">
        <joint name="hl_hip" class="hip"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.03" mass="1.2"/>
        <body name="hl_shank" pos="0 0 -0.30">
          <joint name="hl_knee" class="knee"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.025" mass="0.6"/>
          <body name="hl_foot" pos="0 0 -0.30">
            <joint name="hl_ankle" class="ankle"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.02" mass="0.2"/>
            <geom name="hl_toe" class="toe" pos="0 0 -0.12"/>
            <site name="hl_foot" pos="0 0 -0.12" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="hr_thigh" pos="-0.33 -0.17 0">
        <joint name="hr_hip" class="hip"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.03" mass="1.2"/>
        <body name="hr_shank" pos="0 0 -0.30">
          <joint name="hr_knee" class="knee"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.025" mass="0.6"/>
          <body name="hr_foot" pos="0 0 -0.30">
            <joint name="hr_ankle" class="ankle"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.02" mass="0.2"/>
            <geom name="hr_toe" class="toe" pos="0 0 -0.12"/>
            <site name="hr_foot" pos="0 0 -0.12" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="fl_hip" joint="fl_hip"/>
    <motor name="fl_knee" joint="fl_knee"/>
    <motor name="fl_ankle" joint="fl_ankle"/>
    <motor name="fr_hip" joint="fr_hip"/>
    <motor name="fr_knee" joint="fr_knee"/>
    <motor name="fr_ankle" joint="fr_ankle"/>
    <motor name="hl_hip" joint="hl_hip"/>
    <motor name="hl_knee" joint="hl_knee"/>
    <motor name="hl_ankle" joint="hl_ankle"/>
    <motor name="hr_hip" joint="hr_hip"/>
    <motor name="hr_knee" joint="hr_knee"/>
    <motor name="hr_ankle" joint="hr_ankle"/>
  </actuator>

  <sensor>
    <framequat name="imu_orientation" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
  </sensor>

  <!-- Standing pose: toes under the hips, torso at 0.70 m; angles from robot.leg_ik(0, -0.675). -->
  <keyframe>
    <key name="home"
         qpos="0 0 0.70 1 0 0 0
               -0.3898 0.7795 -0.3897  -0.3898 0.7795 -0.3897
               -0.3898 0.7795 -0.3897  -0.3898 0.7795 -0.3897"/>
  </keyframe>
</mujoco>
