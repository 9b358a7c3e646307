<?xml version="1.0"?>
<!-- Written by scripts/dual_arm/make_urdf.py: Panda proportions (modified DH, limits, masses
     from ../shared/notes/robots.md), simple collision shapes. Do not edit by hand. -->
<robot name="panda_pregrasp">
  <link name="pregrasp_link0">
    <inertial><origin xyz="0 0 0.1665" rpy="0 0 0"/><mass value="0.63"/><inertia ixx="0.00638867" ixy="0" ixz="0" iyy="0.00638867" iyz="0" izz="0.00638867"/></inertial>
    <visual><origin xyz="0 0 0.1665" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.333"/></geometry></visual>
    <collision name="pregrasp_link0"><origin xyz="0 0 0.1665" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.333"/></geometry></collision>
  </link>
  <link name="pregrasp_link1">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="4.97"/><inertia ixx="0.008946" ixy="0" ixz="0" iyy="0.008946" iyz="0" izz="0.008946"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.06"/></geometry></visual>
    <collision name="pregrasp_link1"><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="pregrasp_link2">
    <inertial><origin xyz="0 -0.158 0" rpy="0 0 0"/><mass value="0.65"/><inertia ixx="0.00599387" ixy="0" ixz="0" iyy="0.00599387" iyz="0" izz="0.00599387"/></inertial>
    <visual><origin xyz="0 -0.158 0" rpy="0 1.5708 -1.5708"/><geometry><cylinder radius="0.06" length="0.316"/></geometry></visual>
    <collision name="pregrasp_link2"><origin xyz="0 -0.158 0" rpy="0 1.5708 -1.5708"/><geometry><cylinder radius="0.06" length="0.316"/></geometry></collision>
  </link>
  <link name="pregrasp_link3">
    <inertial><origin xyz="0.04125 0 0" rpy="0 0 0"/><mass value="3.23"/><inertia ixx="0.00488537" ixy="0" ixz="0" iyy="0.00488537" iyz="0" izz="0.00488537"/></inertial>
    <visual><origin xyz="0.04125 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.055" length="0.0825"/></geometry></visual>
    <collision name="pregrasp_link3"><origin xyz="0.04125 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.055" length="0.0825"/></geometry></collision>
  </link>
  <link name="pregrasp_link4">
    <inertial><origin xyz="-0.04125 0.192 0" rpy="0 0 0"/><mass value="3.59"/><inertia ixx="0.0488651" ixy="0" ixz="0" iyy="0.0488651" iyz="0" izz="0.0488651"/></inertial>
    <visual><origin xyz="-0.04125 0.192 0" rpy="0 1.5708 1.78242"/><geometry><cylinder radius="0.055" length="0.392762"/></geometry></visual>
    <collision name="pregrasp_link4"><origin xyz="-0.04125 0.192 0" rpy="0 1.5708 1.78242"/><geometry><cylinder radius="0.055" length="0.392762"/></geometry></collision>
  </link>
  <link name="pregrasp_link5">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.23"/><inertia ixx="0.0015375" ixy="0" ixz="0" iyy="0.0015375" iyz="0" izz="0.0015375"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.05"/></geometry></visual>
    <collision name="pregrasp_link5"><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="pregrasp_link6">
    <inertial><origin xyz="0.044 0 0" rpy="0 0 0"/><mass value="1.67"/><inertia ixx="0.00212146" ixy="0" ixz="0" iyy="0.00212146" iyz="0" izz="0.00212146"/></inertial>
    <visual><origin xyz="0.044 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.088"/></geometry></visual>
    <collision name="pregrasp_link6"><origin xyz="0.044 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.088"/></geometry></collision>
  </link>
  <link name="pregrasp_link7">
    <inertial><origin xyz="0 0 0.0535" rpy="0 0 0"/><mass value="0.74"/><inertia ixx="0.00108065" ixy="0" ixz="0" iyy="0.00108065" iyz="0" izz="0.00108065"/></inertial>
    <visual><origin xyz="0 0 0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.107"/></geometry></visual>
    <collision name="pregrasp_link7"><origin xyz="0 0 0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.107"/></geometry></collision>
  </link>
  <joint name="pregrasp_joint1" type="revolute">
    <parent link="pregrasp_link0"/><child link="pregrasp_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="pregrasp_joint2" type="revolute">
    <parent link="pregrasp_link1"/><child link="pregrasp_link2"/>
    <origin xyz="0 0 0" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <joint name="pregrasp_joint3" type="revolute">
    <parent link="pregrasp_link2"/><child link="pregrasp_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="pregrasp_joint4" type="revolute">
    <parent link="pregrasp_link3"/><child link="pregrasp_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <joint name="pregrasp_joint5" type="revolute">
    <parent link="pregrasp_link4"/><child link="pregrasp_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="pregrasp_joint6" type="revolute">
    <parent link="pregrasp_link5"/><child link="pregrasp_link6"/>
    <origin xyz="0 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <joint name="pregrasp_joint7" type="revolute">
    <parent link="pregrasp_link6"/><child link="pregrasp_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="pregrasp_ee">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00028" ixy="0" ixz="0" iyy="0.00028" iyz="0" izz="0.00028"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.015" length="0.1"/></geometry></visual>
    <collision name="pregrasp_ee_rod"><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.015" length="0.1"/></geometry></collision>
    <collision name="pregrasp_ee_tip"><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><sphere radius="0.025"/></geometry></collision>
  </link>
  <joint name="pregrasp_flange" type="fixed">
    <parent link="pregrasp_link7"/><child link="pregrasp_ee"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
</robot>
