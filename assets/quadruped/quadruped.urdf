<?xml version="1.0"?>
<!-- An ANYmal-like quadruped for mes-sim, written from published ANYmal figures:
     base 0.53 x 0.27 x 0.2 m, 30.4 kg in all (base 16 kg, each leg 3.6 kg),
     thigh and shank 0.25 m, sphere feet of radius 0.03 m, 40 N m joints (Table 1).
     HAA-HFE lateral offset 0.09 m. Lengths m, masses kg, inertias kg m^2 about the link centre of mass, angles rad.
     Nominal stance HAA 0, HFE 0.6, KFE -1.2: feet under the hips, base at about 0.44 m. -->
<robot name="mes_quadruped">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="16.0"/>
      <inertia ixx="0.1505" ixy="0" ixz="0" iyy="0.4279" iyz="0" izz="0.4717"/>
    </inertial>
    <visual><geometry><box size="0.53 0.27 0.2"/></geometry></visual>
    <collision name="base">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.53 0.27 0.2"/></geometry>
    </collision>
  </link>
  <link name="LF_HIP">
    <inertial>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
    <collision name="LF_HIP">
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <link name="LF_THIGH">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.0095" ixy="0" ixz="0" iyy="0.0095" iyz="0" izz="0.0015"/>
    </inertial>
    <collision name="LF_THIGH">
      <origin xyz="0 0 -0.135" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.17"/></geometry>
    </collision>
  </link>
  <link name="LF_SHANK">
    <inertial>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0028" ixy="0" ixz="0" iyy="0.0028" iyz="0" izz="0.0003"/>
    </inertial>
    <collision name="LF_SHANK">
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.18"/></geometry>
    </collision>
    <collision name="LF_FOOT">
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="LF_HAA" type="revolute">
    <parent link="base"/>
    <child link="LF_HIP"/>
    <origin xyz="0.25 0.1 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="40" velocity="12"/>
  </joint>
  <joint name="LF_HFE" type="revolute">
    <parent link="LF_HIP"/>
    <child link="LF_THIGH"/>
    <origin xyz="0 0.09 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="40" velocity="12"/>
  </joint>
  <joint name="LF_KFE" type="revolute">
    <parent link="LF_THIGH"/>
    <child link="LF_SHANK"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.0" effort="40" velocity="12"/>
  </joint>
  <link name="RF_HIP">
    <inertial>
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
    <collision name="RF_HIP">
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <link name="RF_THIGH">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.0095" ixy="0" ixz="0" iyy="0.0095" iyz="0" izz="0.0015"/>
    </inertial>
    <collision name="RF_THIGH">
      <origin xyz="0 0 -0.135" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.17"/></geometry>
    </collision>
  </link>
  <link name="RF_SHANK">
    <inertial>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0028" ixy="0" ixz="0" iyy="0.0028" iyz="0" izz="0.0003"/>
    </inertial>
    <collision name="RF_SHANK">
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.18"/></geometry>
    </collision>
    <collision name="RF_FOOT">
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="RF_HAA" type="revolute">
    <parent link="base"/>
    <child link="RF_HIP"/>
    <origin xyz="0.25 -0.1 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="40" velocity="12"/>
  </joint>
  <joint name="RF_HFE" type="revolute">
    <parent link="RF_HIP"/>
    <child link="RF_THIGH"/>
    <origin xyz="0 -0.09 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="40" velocity="12"/>
  </joint>
  <joint name="RF_KFE" type="revolute">
    <parent link="RF_THIGH"/>
    <child link="RF_SHANK"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.0" effort="40" velocity="12"/>
  </joint>
  <link name="LH_HIP">
    <inertial>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
    <collision name="LH_HIP">
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <link name="LH_THIGH">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.0095" ixy="0" ixz="0" iyy="0.0095" iyz="0" izz="0.0015"/>
    </inertial>
    <collision name="LH_THIGH">
      <origin xyz="0 0 -0.135" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.17"/></geometry>
    </collision>
  </link>
  <link name="LH_SHANK">
    <inertial>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0028" ixy="0" ixz="0" iyy="0.0028" iyz="0" izz="0.0003"/>
    </inertial>
    <collision name="LH_SHANK">
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.18"/></geometry>
    </collision>
    <collision name="LH_FOOT">
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="LH_HAA" type="revolute">
    <parent link="base"/>
    <child link="LH_HIP"/>
    <origin xyz="-0.25 0.1 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="40" velocity="12"/>
  </joint>
  <joint name="LH_HFE" type="revolute">
    <parent link="LH_HIP"/>
    <child link="LH_THIGH"/>
    <origin xyz="0 0.09 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="40" velocity="12"/>
  </joint>
  <joint name="LH_KFE" type="revolute">
    <parent link="LH_THIGH"/>
    <child link="LH_SHANK"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.0" effort="40" velocity="12"/>
  </joint>
  <link name="RH_HIP">
    <inertial>
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
    <collision name="RH_HIP">
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <link name="RH_THIGH">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.0095" ixy="0" ixz="0" iyy="0.0095" iyz="0" izz="0.0015"/>
    </inertial>
    <collision name="RH_THIGH">
      <origin xyz="0 0 -0.135" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.17"/></geometry>
    </collision>
  </link>
  <link name="RH_SHANK">
    <inertial>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0028" ixy="0" ixz="0" iyy="0.0028" iyz="0" izz="0.0003"/>
    </inertial>
    <collision name="RH_SHANK">
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.18"/></geometry>
    </collision>
    <collision name="RH_FOOT">
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="RH_HAA" type="revolute">
    <parent link="base"/>
    <child link="RH_HIP"/>
    <origin xyz="-0.25 -0.1 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="40" velocity="12"/>
  </joint>
  <joint name="RH_HFE" type="revolute">
    <parent link="RH_HIP"/>
    <child link="RH_THIGH"/>
    <origin xyz="0 -0.09 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="40" velocity="12"/>
  </joint>
  <joint name="RH_KFE" type="revolute">
    <parent link="RH_THIGH"/>
    <child link="RH_SHANK"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.0" effort="40" velocity="12"/>
  </joint>
</robot>
