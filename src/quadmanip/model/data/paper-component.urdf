<?xml version="1.0"?>
<!-- paper+component: written by quadmanip.model.urdf_writer; rotors are not URDF: d = 0.4 m, c = 0.05 -->
<robot name="paper+component">
  <link name="base">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1.0" ixy="0.0" ixz="0.0" iyy="1.0" iyz="0.0" izz="2.48"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 0.0 -0.15" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0023174999999999997" ixy="0.0" ixz="0.0" iyy="0.0023174999999999997" iyz="0.0" izz="0.000135"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="1000" lower="-1e9" upper="1e9" velocity="1000"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.0 0.0 -0.25" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.006317499999999999" ixy="0.0" ixz="0.0" iyy="0.006317499999999999" iyz="0.0" izz="0.000135"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <origin xyz="0.0 0.0 -0.3" rpy="0.0 0.0 0.0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit effort="1000" lower="-1e9" upper="1e9" velocity="1000"/>
  </joint>
  <link name="component">
    <inertial>
      <origin xyz="0.0 0.0 -0.5" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.04166666666666666" ixy="0.0" ixz="0.0" iyy="0.02083333333333333" iyz="0.0" izz="0.02083333333333333"/>
    </inertial>
  </link>
  <joint name="grasp" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link2"/>
    <child link="component"/>
  </joint>
</robot>
