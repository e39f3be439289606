<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dog_learning</name>
  <version>0.1.0</version>
  <description>Learning for Bionic Dog: the Gymnasium env, vector envs, the DQN agent and trainer, evaluation, the matrix, reports, video, ship and export.</description>
  <maintainer email="maintainers@bionic-dog.invalid">Bionic Dog maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>dog_common</exec_depend>
  <exec_depend>sim_bridge</exec_depend>
  <exec_depend>joint_executor</exec_depend>
  <exec_depend>dqn_decision</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
