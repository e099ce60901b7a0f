<?xml version="1.0"?>
<!-- A damped pendulum for robustness_ros' bullet_pendulum: a point-like bob of mass m
     (kg) at distance l (m) below a revolute joint about y, on a massless rod. theta = 0 is
     hanging straight down. The system rewrites the bob's <inertial> (mass and origin) from
     system.settings.mass/length; joint damping is set at run time through changeDynamics. -->
<robot name="pendulum">
  <link name="pivot">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="bob">
    <inertial>
      <origin xyz="0 0 -1.0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -1.0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 -0.5"/>
      <geometry><cylinder radius="0.005" length="1.0"/></geometry>
    </visual>
  </link>
  <joint name="theta" type="continuous">
    <parent link="pivot"/>
    <child link="bob"/>
    <origin xyz="0 0 2.0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
</robot>
