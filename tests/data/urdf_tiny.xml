<!-- A small model with each case the URDF generator handles (tests/test_urdf.py): a static body on the world, a free
     body, limited and unlimited hinges, a fixed child body, every shape, a plane, shared colours, two motors on one
     joint, an IMU site and a toe site. -->
<mujoco model="tiny">
  <worldbody>
    <body name="plate" pos="1 2 0">
      <geom type="box" size="0.1 0.2 0.01" rgba="0.123456 0.5 0.5 1"/>
      <geom type="plane" size="1 1 0.1" rgba="0 0 1 1"/>
    </body>
    <body name="torso" pos="0 0 0.5">
      <freejoint/>
      <inertial pos="0.01 0 0" mass="2" diaginertia="0.1 0.2 0.3"/>
      <geom type="box" size="0.2 0.1 0.05" rgba="1 0 0 1"/>

      <site name="imu" pos="0 0 0.02"/>
      <site name="marker" pos="0.1 0 0"/>
      <body name="thigh" pos="0.1 0.05 0" euler="0 0 90">
        <joint name="hip" type="hinge" axis="0 1 0" range="-1 1" damping="0.5" frictionloss="0.25"/>
        <inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.01 0.02 0.03"/>
        <geom type="capsule" size="0.02 0.1" pos="0 0 -0.1" rgba="1 0 0 1"/>
        <body name="shin" pos="0 0 -0.2">
          <joint name="knee" type="hinge" axis="1 0 0" limited="false"/>
          <inertial pos="0 0 -0.1" mass="0.25" diaginertia="0.001 0.002 0.003"/>
          <geom type="sphere" size="0.02" pos="0 0 -0.2" rgba="0 1 0 1"/>
          <site name="toe" pos="0 0 -0.2"/>
          <body name="sensor" pos="0 0 -0.1">
            <inertial pos="0 0 0" mass="0.125" diaginertia="0.0001 0.0002 0.0003"/>
            <geom type="cylinder" size="0.01 0.02"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="hip" ctrlrange="-3 3" gear="2"/>
    <motor joint="hip" ctrlrange="-1 2" gear="-1.5"/>
  </actuator>
</mujoco>
