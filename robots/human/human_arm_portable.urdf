<?xml version="1.0"?>
<!-- Portable human arm written by daml_robots::human_arm_urdf_portable (each capsule of human_arm.urdf as a cylinder and two spheres); see robots/human/README.md. -->
<robot name="human">
  <material name="skin"><color rgba="0.8700 0.6700 0.5500 1"/></material>
  <material name="sleeve"><color rgba="0.1500 0.2000 0.4500 1"/></material>
  <link name="shoulder">
    <visual>
      <origin xyz="0.00000 0.00000 0.00000" rpy="0 0 0"/>
      <geometry><sphere radius="0.0562"/></geometry>
      <material name="sleeve"/>
    </visual>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <origin xyz="0.00000 0.00000 0.00000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="shoulder"/>
    <child link="shoulder_yaw_link"/>
    <limit lower="-1.6" upper="1.6" effort="50" velocity="3.0"/>
  </joint>
  <link name="shoulder_yaw_link">
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <origin xyz="0.00000 0.00000 0.00000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="shoulder_yaw_link"/>
    <child link="shoulder_pitch_link"/>
    <limit lower="-1.2" upper="1.8" effort="50" velocity="3.0"/>
  </joint>
  <link name="shoulder_pitch_link">
  </link>
  <joint name="shoulder_roll" type="revolute">
    <origin xyz="0.00000 0.00000 0.00000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <parent link="shoulder_pitch_link"/>
    <child link="upper_arm"/>
    <limit lower="-1.6" upper="1.6" effort="50" velocity="3.0"/>
  </joint>
  <link name="upper_arm">
    <visual>
      <origin xyz="0.15000 0.00000 0.00000" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.0450" length="0.3000"/></geometry>
      <material name="sleeve"/>
    </visual>
    <visual>
      <origin xyz="0.00000 0.00000 0.00000" rpy="0 0 0"/>
      <geometry><sphere radius="0.0450"/></geometry>
      <material name="sleeve"/>
    </visual>
    <visual>
      <origin xyz="0.30000 0.00000 0.00000" rpy="0 0 0"/>
      <geometry><sphere radius="0.0450"/></geometry>
      <material name="sleeve"/>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <origin xyz="0.30000 0.00000 0.00000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="upper_arm"/>
    <child link="elbow_link"/>
    <limit lower="-2.5" upper="0" effort="50" velocity="3.0"/>
  </joint>
  <link name="elbow_link">
  </link>
  <joint name="forearm_roll" type="revolute">
    <origin xyz="0.00000 0.00000 0.00000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <parent link="elbow_link"/>
    <child link="forearm"/>
    <limit lower="-1.5" upper="1.5" effort="50" velocity="3.0"/>
  </joint>
  <link name="forearm">
    <visual>
      <origin xyz="0.13000 0.00000 0.00000" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.0350" length="0.2600"/></geometry>
      <material name="sleeve"/>
    </visual>
    <visual>
      <origin xyz="0.00000 0.00000 0.00000" rpy="0 0 0"/>
      <geometry><sphere radius="0.0350"/></geometry>
      <material name="sleeve"/>
    </visual>
    <visual>
      <origin xyz="0.26000 0.00000 0.00000" rpy="0 0 0"/>
      <geometry><sphere radius="0.0350"/></geometry>
      <material name="sleeve"/>
    </visual>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <origin xyz="0.26000 0.00000 0.00000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="forearm"/>
    <child link="wrist_link"/>
    <limit lower="-1.2" upper="1.2" effort="50" velocity="3.0"/>
  </joint>
  <link name="wrist_link">
  </link>
  <joint name="wrist_yaw" type="revolute">
    <origin xyz="0.00000 0.00000 0.00000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="wrist_link"/>
    <child link="hand"/>
    <limit lower="-0.6" upper="0.6" effort="50" velocity="3.0"/>
  </joint>
  <link name="hand">
    <visual>
      <origin xyz="0.04950 0.00000 0.00000" rpy="0 0 0"/>
      <geometry><box size="0.0990 0.0850 0.0300"/></geometry>
      <material name="skin"/>
    </visual>
  </link>
  <joint name="palm_center_joint" type="fixed">
    <origin xyz="0.04950 0 0" rpy="0 0 0"/>
    <parent link="hand"/>
    <child link="palm_center"/>
  </joint>
  <link name="palm_center">
  </link>
  <joint name="finger_curl" type="revolute">
    <origin xyz="0.09900 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <parent link="hand"/>
    <child link="fingers"/>
    <limit lower="-1.3" upper="0.0" effort="5" velocity="3.0"/>
  </joint>
  <link name="fingers">
    <visual>
      <origin xyz="0.04050 0.00000 0.00000" rpy="0 0 0"/>
      <geometry><box size="0.0810 0.0765 0.0210"/></geometry>
      <material name="skin"/>
    </visual>
  </link>
</robot>
