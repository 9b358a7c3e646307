<?xml version="1.0"?>
<!-- Written by scripts/dual_arm/make_urdf.py: Panda proportions (modified DH, limits, masses
     from ../shared/notes/robots.md), simple collision shapes. Do not edit by hand. -->
<robot name="panda_grasp">
  <link name="grasp_link0">
    <inertial><origin xyz="0 0 0.1665" rpy="0 0 0"/><mass value="0.63"/><inertia ixx="0.00638867" ixy="0" ixz="0" iyy="0.00638867" iyz="0" izz="0.00638867"/></inertial>
    <visual><origin xyz="0 0 0.1665" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.333"/></geometry></visual>
    <collision name="grasp_link0"><origin xyz="0 0 0.1665" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.333"/></geometry></collision>
  </link>
  <link name="grasp_link1">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="4.97"/><inertia ixx="0.008946" ixy="0" ixz="0" iyy="0.008946" iyz="0" izz="0.008946"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.06"/></geometry></visual>
    <collision name="grasp_link1"><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="grasp_link2">
    <inertial><origin xyz="0 -0.158 0" rpy="0 0 0"/><mass value="0.65"/><inertia ixx="0.00599387" ixy="0" ixz="0" iyy="0.00599387" iyz="0" izz="0.00599387"/></inertial>
    <visual><origin xyz="0 -0.158 0" rpy="0 1.5708 -1.5708"/><geometry><cylinder radius="0.06" length="0.316"/></geometry></visual>
    <collision name="grasp_link2"><origin xyz="0 -0.158 0" rpy="0 1.5708 -1.5708"/><geometry><cylinder radius="0.06" length="0.316"/></geometry></collision>
  </link>
  <link name="grasp_link3">
    <inertial><origin xyz="0.04125 0 0" rpy="0 0 0"/><mass value="3.23"/><inertia ixx="0.00488537" ixy="0" ixz="0" iyy="0.00488537" iyz="0" izz="0.00488537"/></inertial>
    <visual><origin xyz="0.04125 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.055" length="0.0825"/></geometry></visual>
    <collision name="grasp_link3"><origin xyz="0.04125 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.055" length="0.0825"/></geometry></collision>
  </link>
  <link name="grasp_link4">
    <inertial><origin xyz="-0.04125 0.192 0" rpy="0 0 0"/><mass value="3.59"/><inertia ixx="0.0488651" ixy="0" ixz="0" iyy="0.0488651" iyz="0" izz="0.0488651"/></inertial>
    <visual><origin xyz="-0.04125 0.192 0" rpy="0 1.5708 1.78242"/><geometry><cylinder radius="0.055" length="0.392762"/></geometry></visual>
    <collision name="grasp_link4"><origin xyz="-0.04125 0.192 0" rpy="0 1.5708 1.78242"/><geometry><cylinder radius="0.055" length="0.392762"/></geometry></collision>
  </link>
  <link name="grasp_link5">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.23"/><inertia ixx="0.0015375" ixy="0" ixz="0" iyy="0.0015375" iyz="0" izz="0.0015375"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.05"/></geometry></visual>
    <collision name="grasp_link5"><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="grasp_link6">
    <inertial><origin xyz="0.044 0 0" rpy="0 0 0"/><mass value="1.67"/><inertia ixx="0.00212146" ixy="0" ixz="0" iyy="0.00212146" iyz="0" izz="0.00212146"/></inertial>
    <visual><origin xyz="0.044 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.088"/></geometry></visual>
    <collision name="grasp_link6"><origin xyz="0.044 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.088"/></geometry></collision>
  </link>
  <link name="grasp_link7">
    <inertial><origin xyz="0 0 0.0535" rpy="0 0 0"/><mass value="0.74"/><inertia ixx="0.00108065" ixy="0" ixz="0" iyy="0.00108065" iyz="0" izz="0.00108065"/></inertial>
    <visual><origin xyz="0 0 0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.107"/></geometry></visual>
    <collision name="grasp_link7"><origin xyz="0 0 0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.107"/></geometry></collision>
  </link>
  <joint name="grasp_joint1" type="revolute">
    <parent link="grasp_link0"/><child link="grasp_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="grasp_joint2" type="revolute">
    <parent link="grasp_link1"/><child link="grasp_link2"/>
    <origin xyz="0 0 0" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <joint name="grasp_joint3" type="revolute">
    <parent link="grasp_link2"/><child link="grasp_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="grasp_joint4" type="revolute">
    <parent link="grasp_link3"/><child link="grasp_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <joint name="grasp_joint5" type="revolute">
    <parent link="grasp_link4"/><child link="grasp_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="grasp_joint6" type="revolute">
    <parent link="grasp_link5"/><child link="grasp_link6"/>
    <origin xyz="0 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <joint name="grasp_joint7" type="revolute">
    <parent link="grasp_link6"/><child link="grasp_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="grasp_hand">
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.73"/><inertia ixx="0.00259758" ixy="0" ixz="0" iyy="0.00259758" iyz="0" izz="0.00259758"/></inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.06"/></geometry></visual>
    <collision name="grasp_hand"><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.06"/></geometry></collision>
  </link>
  <joint name="grasp_hand_joint" type="fixed">
    <parent link="grasp_link7"/><child link="grasp_hand"/>
    <origin xyz="0 0 0.107" rpy="0 0 -0.785398"/>
  </joint>
  <link name="grasp_finger_left">
    <inertial><origin xyz="0 0.0075 0.025" rpy="0 0 0"/><mass value="0.015"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/></inertial>
    <visual><origin xyz="0 0.0075 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.05"/></geometry></visual>
    <collision name="grasp_finger_left"><origin xyz="0 0.0075 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.05"/></geometry></collision>
  </link>
  <joint name="grasp_finger_joint_left" type="prismatic">
    <parent link="grasp_hand"/><child link="grasp_finger_left"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="100.0" velocity="0.2"/>
  </joint>
  <link name="grasp_finger_right">
    <inertial><origin xyz="0 -0.0075 0.025" rpy="0 0 0"/><mass value="0.015"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/></inertial>
    <visual><origin xyz="0 -0.0075 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.05"/></geometry></visual>
    <collision name="grasp_finger_right"><origin xyz="0 -0.0075 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.05"/></geometry></collision>
  </link>
  <joint name="grasp_finger_joint_right" type="prismatic">
    <parent link="grasp_hand"/><child link="grasp_finger_right"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="100.0" velocity="0.2"/>
  </joint>
</robot>
