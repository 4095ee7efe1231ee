<?xml version="1.0"?>
<!-- PR2 right arm with parallel gripper, primitive geometry. Kinematics (joint origins, axes,
     limits) follow the published pr2_description; see README.md in this folder for the source of
     every number. The torso is held at zero lift. -->
<robot name="pr2">
  <material name="pr2_grey"><color rgba="0.55 0.56 0.58 1"/></material>
  <material name="pr2_white"><color rgba="0.86 0.86 0.84 1"/></material>
  <material name="pr2_dark"><color rgba="0.18 0.18 0.2 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><box size="0.668 0.668 0.30"/></geometry>
      <material name="pr2_dark"/>
    </visual>
  </link>

  <joint name="torso_lift_joint" type="fixed">
    <origin xyz="-0.05 0 0.739675" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="torso_lift_link"/>
  </joint>
  <link name="torso_lift_link">
    <visual>
      <origin xyz="-0.1 0 -0.2" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.6"/></geometry>
      <material name="pr2_white"/>
    </visual>
  </link>

  <joint name="r_shoulder_pan_joint" type="revolute">
    <origin xyz="0 -0.188 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="torso_lift_link"/>
    <child link="r_shoulder_pan_link"/>
    <limit lower="-2.2853981634" upper="0.7146018366" effort="30" velocity="3.48"/>
  </joint>
  <link name="r_shoulder_pan_link">
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.10"/></geometry>
      <material name="pr2_white"/>
    </visual>
  </link>

  <joint name="r_shoulder_lift_joint" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="r_shoulder_pan_link"/>
    <child link="r_shoulder_lift_link"/>
    <limit lower="-0.5236" upper="1.3963" effort="30" velocity="3.47"/>
  </joint>
  <link name="r_shoulder_lift_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963268 0 0"/>
      <geometry><cylinder radius="0.07" length="0.16"/></geometry>
      <material name="pr2_grey"/>
    </visual>
  </link>

  <joint name="r_upper_arm_roll_joint" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <parent link="r_shoulder_lift_link"/>
    <child link="r_upper_arm_roll_link"/>
    <limit lower="-3.9" upper="0.8" effort="30" velocity="5.45"/>
  </joint>
  <link name="r_upper_arm_roll_link"/>

  <joint name="r_upper_arm_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="r_upper_arm_roll_link"/>
    <child link="r_upper_arm_link"/>
  </joint>
  <link name="r_upper_arm_link">
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.06" length="0.4"/></geometry>
      <material name="pr2_white"/>
    </visual>
  </link>

  <joint name="r_elbow_flex_joint" type="revolute">
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="r_upper_arm_link"/>
    <child link="r_elbow_flex_link"/>
    <limit lower="-2.3213" upper="0.0" effort="30" velocity="5.5"/>
  </joint>
  <link name="r_elbow_flex_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963268 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="pr2_grey"/>
    </visual>
  </link>

  <joint name="r_forearm_roll_joint" type="continuous">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <parent link="r_elbow_flex_link"/>
    <child link="r_forearm_roll_link"/>
    <limit effort="30" velocity="6.0"/>
  </joint>
  <link name="r_forearm_roll_link"/>

  <joint name="r_forearm_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="r_forearm_roll_link"/>
    <child link="r_forearm_link"/>
  </joint>
  <link name="r_forearm_link">
    <visual>
      <origin xyz="0.16 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.05" length="0.321"/></geometry>
      <material name="pr2_white"/>
    </visual>
  </link>

  <joint name="r_wrist_flex_joint" type="revolute">
    <origin xyz="0.321 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="r_forearm_link"/>
    <child link="r_wrist_flex_link"/>
    <limit lower="-2.18" upper="0.0" effort="10" velocity="5.13"/>
  </joint>
  <link name="r_wrist_flex_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963268 0 0"/>
      <geometry><cylinder radius="0.04" length="0.09"/></geometry>
      <material name="pr2_grey"/>
    </visual>
  </link>

  <joint name="r_wrist_roll_joint" type="continuous">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <parent link="r_wrist_flex_link"/>
    <child link="r_wrist_roll_link"/>
    <limit effort="10" velocity="6.0"/>
  </joint>
  <link name="r_wrist_roll_link"/>

  <joint name="r_gripper_palm_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="r_wrist_roll_link"/>
    <child link="r_gripper_palm_link"/>
  </joint>
  <link name="r_gripper_palm_link">
    <visual>
      <origin xyz="0.045 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.07 0.05"/></geometry>
      <material name="pr2_grey"/>
    </visual>
  </link>

  <joint name="r_gripper_l_finger_joint" type="revolute">
    <origin xyz="0.07691 0.01 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="r_gripper_palm_link"/>
    <child link="r_gripper_l_finger_link"/>
    <limit lower="0.0" upper="0.548" effort="1000" velocity="0.5"/>
  </joint>
  <link name="r_gripper_l_finger_link">
    <visual>
      <origin xyz="0.0457 0.0025 0" rpy="0 0 0"/>
      <geometry><box size="0.0914 0.012 0.02"/></geometry>
      <material name="pr2_dark"/>
    </visual>
  </link>
  <joint name="r_gripper_l_finger_tip_joint" type="revolute">
    <origin xyz="0.09137 0.00495 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <parent link="r_gripper_l_finger_link"/>
    <child link="r_gripper_l_finger_tip_link"/>
    <limit lower="0.0" upper="0.548" effort="1000" velocity="0.5"/>
  </joint>
  <link name="r_gripper_l_finger_tip_link">
    <visual>
      <origin xyz="0.02 -0.004 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.008 0.02"/></geometry>
      <material name="pr2_dark"/>
    </visual>
  </link>

  <joint name="r_gripper_r_finger_joint" type="revolute">
    <origin xyz="0.07691 -0.01 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <parent link="r_gripper_palm_link"/>
    <child link="r_gripper_r_finger_link"/>
    <limit lower="0.0" upper="0.548" effort="1000" velocity="0.5"/>
  </joint>
  <link name="r_gripper_r_finger_link">
    <visual>
      <origin xyz="0.0457 -0.0025 0" rpy="0 0 0"/>
      <geometry><box size="0.0914 0.012 0.02"/></geometry>
      <material name="pr2_dark"/>
    </visual>
  </link>
  <joint name="r_gripper_r_finger_tip_joint" type="revolute">
    <origin xyz="0.09137 -0.00495 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="r_gripper_r_finger_link"/>
    <child link="r_gripper_r_finger_tip_link"/>
    <limit lower="0.0" upper="0.548" effort="1000" velocity="0.5"/>
  </joint>
  <link name="r_gripper_r_finger_tip_link">
    <visual>
      <origin xyz="0.02 0.004 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.008 0.02"/></geometry>
      <material name="pr2_dark"/>
    </visual>
  </link>

  <joint name="r_gripper_tool_joint" type="fixed">
    <origin xyz="0.18 0 0" rpy="0 0 0"/>
    <parent link="r_gripper_palm_link"/>
    <child link="r_gripper_tool_frame"/>
  </joint>
  <link name="r_gripper_tool_frame"/>
</robot>
