<?xml version="1.0"?>
<!-- Sawyer 7-DoF arm with a parallel electric gripper, primitive geometry. Kinematics (joint
     origins, axes, limits) follow the published sawyer_description; see README.md in this folder
     for the source of every number. -->
<robot name="sawyer">
  <material name="sawyer_red"><color rgba="0.72 0.1 0.1 1"/></material>
  <material name="sawyer_grey"><color rgba="0.3 0.3 0.32 1"/></material>
  <material name="sawyer_black"><color rgba="0.1 0.1 0.1 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="-0.02 0 -0.29" rpy="0 0 0"/>
      <geometry><cylinder radius="0.18" length="0.62"/></geometry>
      <material name="sawyer_grey"/>
    </visual>
  </link>

  <joint name="right_arm_mount" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="right_arm_base_link"/>
  </joint>
  <link name="right_arm_base_link">
    <visual>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.24"/></geometry>
      <material name="sawyer_grey"/>
    </visual>
  </link>

  <joint name="right_j0" type="revolute">
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="right_arm_base_link"/>
    <child link="right_l0"/>
    <limit lower="-3.0503" upper="3.0503" effort="80" velocity="1.74"/>
  </joint>
  <link name="right_l0">
    <visual>
      <origin xyz="0.08 0 0.23" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="sawyer_red"/>
    </visual>
  </link>

  <joint name="right_j1" type="revolute">
    <origin xyz="0.081 0.05 0.237" rpy="-1.57079632679 1.57079632679 0"/>
    <axis xyz="0 0 1"/>
    <parent link="right_l0"/>
    <child link="right_l1"/>
    <limit lower="-3.8095" upper="2.2736" effort="80" velocity="1.328"/>
  </joint>
  <link name="right_l1">
    <visual>
      <origin xyz="0 0 0.1225" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.14"/></geometry>
      <material name="sawyer_red"/>
    </visual>
  </link>

  <joint name="right_j2" type="revolute">
    <origin xyz="0 -0.14 0.1425" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="right_l1"/>
    <child link="right_l2"/>
    <limit lower="-3.0426" upper="3.0426" effort="40" velocity="1.957"/>
  </joint>
  <link name="right_l2">
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.34"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.26" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="sawyer_red"/>
    </visual>
  </link>

  <joint name="right_j3" type="revolute">
    <origin xyz="0 -0.042 0.26" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="right_l2"/>
    <child link="right_l3"/>
    <limit lower="-3.0439" upper="3.0439" effort="40" velocity="1.957"/>
  </joint>
  <link name="right_l3">
    <visual>
      <origin xyz="0 -0.01 -0.12" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="sawyer_red"/>
    </visual>
  </link>

  <joint name="right_j4" type="revolute">
    <origin xyz="0 -0.125 -0.1265" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="right_l3"/>
    <child link="right_l4"/>
    <limit lower="-2.9761" upper="2.9761" effort="9" velocity="3.485"/>
  </joint>
  <link name="right_l4">
    <visual>
      <origin xyz="0 0 0.11" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.30"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <visual>
      <origin xyz="0 0.01 0.26" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="sawyer_red"/>
    </visual>
  </link>

  <joint name="right_j5" type="revolute">
    <origin xyz="0 0.031 0.275" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="right_l4"/>
    <child link="right_l5"/>
    <limit lower="-2.9761" upper="2.9761" effort="9" velocity="3.485"/>
  </joint>
  <link name="right_l5">
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="sawyer_red"/>
    </visual>
  </link>

  <joint name="right_j6" type="revolute">
    <origin xyz="0 -0.11 0.1053" rpy="-1.57079632679 -0.17453 3.1416"/>
    <axis xyz="0 0 1"/>
    <parent link="right_l5"/>
    <child link="right_l6"/>
    <limit lower="-4.7124" upper="4.7124" effort="9" velocity="4.545"/>
  </joint>
  <link name="right_l6">
    <visual>
      <origin xyz="0 0.015 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.05"/></geometry>
      <material name="sawyer_grey"/>
    </visual>
  </link>

  <joint name="right_hand" type="fixed">
    <origin xyz="0 0 0.0245" rpy="0 0 1.570796"/>
    <parent link="right_l6"/>
    <child link="right_hand"/>
  </joint>
  <link name="right_hand">
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.03"/></geometry>
      <material name="sawyer_grey"/>
    </visual>
  </link>

  <!-- Electric gripper: body, two fingers and the tool point, sizes chosen here (see README). -->
  <joint name="right_gripper_base_joint" type="fixed">
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <parent link="right_hand"/>
    <child link="right_gripper_base"/>
  </joint>
  <link name="right_gripper_base">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.05 0.1 0.05"/></geometry>
      <material name="sawyer_black"/>
    </visual>
  </link>
  <joint name="right_gripper_l_finger_joint" type="prismatic">
    <origin xyz="0 0.01 0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="right_gripper_base"/>
    <child link="right_gripper_l_finger"/>
    <limit lower="0.0" upper="0.041667" effort="20" velocity="3.0"/>
  </joint>
  <link name="right_gripper_l_finger">
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.02 0.01 0.1"/></geometry>
      <material name="sawyer_black"/>
    </visual>
  </link>
  <joint name="right_gripper_r_finger_joint" type="prismatic">
    <origin xyz="0 -0.01 0.05" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <parent link="right_gripper_base"/>
    <child link="right_gripper_r_finger"/>
    <limit lower="0.0" upper="0.041667" effort="20" velocity="3.0"/>
  </joint>
  <link name="right_gripper_r_finger">
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.02 0.01 0.1"/></geometry>
      <material name="sawyer_black"/>
    </visual>
  </link>
  <joint name="right_gripper_tip_joint" type="fixed">
    <origin xyz="0 0 0.13" rpy="0 0 0"/>
    <parent link="right_gripper_base"/>
    <child link="right_gripper_tip"/>
  </joint>
  <link name="right_gripper_tip"/>
</robot>
