<?xml version="1.0"?>
<!-- humanoid20: a 20-servo Dynamixel XL430-W250 humanoid for mathdance.
     Written for mathdance (not derived from any vendor model).
     Frames: Y up, facing +Z, left = +X, metres; every joint frame is aligned with the
     trunk at zero, and the zero pose is the SMPL rest (T-) pose: arms out along +-X, legs
     straight down. Link lengths are the smpl_neutral skeleton scaled by 0.4 (about 0.7 m tall).
     Positive angles: shoulder roll raises the arm sideways, shoulder pitch swings it
     forward, elbow/knee flex, hip roll abducts, hip pitch flexes forward, ankle pitch lifts
     the toes, ankle roll inverts the sole, head pan looks left, head tilt looks up.
     Limits are radians (6 decimals) of whole degrees; velocity 300 deg/s (200 for the head).
     Bodies: each link's <inertial> sits at the centre of its collision geometry, with the
     inertia of a uniform solid of that shape; the link masses total 3.53 kg.
     Collision convention (mathdance): a <cylinder> is read as a CAPSULE whose segment is
     the cylinder's axis (local Z of its <origin>, `length` long, centred on the origin),
     with hemispherical caps of the same radius at both ends; a <sphere> is a capsule of
     zero length. Other shapes are ignored. The soles are in humanoid20.toml ([[sole]]). -->
<robot name="humanoid20">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0.085 0" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.00429467" ixy="0" ixz="0" iyy="0.000754461" iyz="0" izz="0.00429467"/>
    </inertial>
    <collision>
      <origin xyz="0 0.085 0" rpy="-1.570796 0 0"/>
      <geometry><cylinder radius="0.042" length="0.17"/></geometry>
    </collision>
  </link>
  <link name="neck_link">
    <inertial>
      <origin xyz="0 0.015 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="2.33681e-05" ixy="0" ixz="0" iyy="9.38888e-06" iyz="0" izz="2.33681e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0.015 0" rpy="-1.570796 0 0"/>
      <geometry><cylinder radius="0.016" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="head_link">
    <inertial>
      <origin xyz="0 0.045 0.005" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.000237632" ixy="0" ixz="0" iyy="0.000188005" iyz="0" izz="0.000237632"/>
    </inertial>
    <collision>
      <origin xyz="0 0.045 0.005" rpy="-1.570796 0 0"/>
      <geometry><cylinder radius="0.042" length="0.02"/></geometry>
    </collision>
  </link>
  <link name="left_shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="3.49714e-05" ixy="0" ixz="0" iyy="3.49714e-05" iyz="0" izz="2.12571e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.02"/></geometry>
    </collision>
  </link>
  <link name="left_upper_arm_link">
    <inertial>
      <origin xyz="0.0535 0 -0.002" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="2.30327e-05" ixy="0" ixz="5.12492e-06" iyy="0.000121687" iyz="0" izz="0.000121421"/>
    </inertial>
    <collision>
      <origin xyz="0.0535 0 -0.002" rpy="0 1.622698 0"/>
      <geometry><cylinder radius="0.02" length="0.0771038"/></geometry>
    </collision>
  </link>
  <link name="left_forearm_link">
    <inertial>
      <origin xyz="0.0475 0 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="1.84975e-05" ixy="0" ixz="0" iyy="0.000109384" iyz="0" izz="0.000109384"/>
    </inertial>
    <collision>
      <origin xyz="0.0475 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.018" length="0.075"/></geometry>
    </collision>
  </link>
  <link name="right_shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="3.49714e-05" ixy="0" ixz="0" iyy="3.49714e-05" iyz="0" izz="2.12571e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.02"/></geometry>
    </collision>
  </link>
  <link name="right_upper_arm_link">
    <inertial>
      <origin xyz="-0.0535 0 -0.002" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="2.30327e-05" ixy="0" ixz="-5.12492e-06" iyy="0.000121687" iyz="0" izz="0.000121421"/>
    </inertial>
    <collision>
      <origin xyz="-0.0535 0 -0.002" rpy="0 -1.622698 0"/>
      <geometry><cylinder radius="0.02" length="0.0771038"/></geometry>
    </collision>
  </link>
  <link name="right_forearm_link">
    <inertial>
      <origin xyz="-0.0475 0 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="1.84975e-05" ixy="0" ixz="0" iyy="0.000109384" iyz="0" izz="0.000109384"/>
    </inertial>
    <collision>
      <origin xyz="-0.0475 0 0" rpy="0 -1.570796 0"/>
      <geometry><cylinder radius="0.018" length="0.075"/></geometry>
    </collision>
  </link>
  <link name="left_hip_link">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="3.01011e-05" ixy="0" ixz="0" iyy="1.73193e-05" iyz="0" izz="3.01011e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0.01 0" rpy="-1.570796 0 0"/>
      <geometry><cylinder radius="0.018" length="0.02"/></geometry>
    </collision>
  </link>
  <link name="left_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="4.0112e-05" ixy="0" ixz="0" iyy="4.0112e-05" iyz="0" izz="1.7712e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="left_thigh_link">
    <inertial>
      <origin xyz="0.001 -0.08 0.002" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="0.000257347" ixy="3.68717e-06" ixz="-1.22906e-07" iyy="3.61777e-05" iyz="7.37435e-06" izz="0.000257162"/>
    </inertial>
    <collision>
      <origin xyz="0.001 -0.08 0.002" rpy="1.533546 0.4636476 0"/>
      <geometry><cylinder radius="0.025" length="0.120083"/></geometry>
    </collision>
  </link>
  <link name="left_shin_link">
    <inertial>
      <origin xyz="0 -0.08 -0.005" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="0.000241384" ixy="0" ixz="0" iyy="2.93746e-05" iyz="-1.76675e-05" izz="0.000239912"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.08 -0.005" rpy="1.487655 3.141593 0"/>
      <geometry><cylinder radius="0.022" length="0.120416"/></geometry>
    </collision>
  </link>
  <link name="left_ankle_link">
    <inertial>
      <origin xyz="0 0.005 0.005" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="4.0112e-05" ixy="0" ixz="0" iyy="4.0112e-05" iyz="0" izz="1.7712e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0.005 0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="left_foot_link">
    <inertial>
      <origin xyz="0 -0.012 0.02" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="6.336e-05" ixy="0" ixz="0" iyy="6.336e-05" iyz="0" izz="5.7931e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.012 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.064"/></geometry>
    </collision>
  </link>
  <link name="right_hip_link">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="3.01011e-05" ixy="0" ixz="0" iyy="1.73193e-05" iyz="0" izz="3.01011e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0.01 0" rpy="-1.570796 0 0"/>
      <geometry><cylinder radius="0.018" length="0.02"/></geometry>
    </collision>
  </link>
  <link name="right_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="4.0112e-05" ixy="0" ixz="0" iyy="4.0112e-05" iyz="0" izz="1.7712e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="right_thigh_link">
    <inertial>
      <origin xyz="-0.001 -0.08 0.002" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="0.000257347" ixy="-3.68717e-06" ixz="1.22906e-07" iyy="3.61777e-05" iyz="7.37435e-06" izz="0.000257162"/>
    </inertial>
    <collision>
      <origin xyz="-0.001 -0.08 0.002" rpy="1.533546 -0.4636476 0"/>
      <geometry><cylinder radius="0.025" length="0.120083"/></geometry>
    </collision>
  </link>
  <link name="right_shin_link">
    <inertial>
      <origin xyz="0 -0.08 -0.005" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="0.000241384" ixy="0" ixz="0" iyy="2.93746e-05" iyz="-1.76675e-05" izz="0.000239912"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.08 -0.005" rpy="1.487655 3.141593 0"/>
      <geometry><cylinder radius="0.022" length="0.120416"/></geometry>
    </collision>
  </link>
  <link name="right_ankle_link">
    <inertial>
      <origin xyz="0 0.005 0.005" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="4.0112e-05" ixy="0" ixz="0" iyy="4.0112e-05" iyz="0" izz="1.7712e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0.005 0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="right_foot_link">
    <inertial>
      <origin xyz="0 -0.012 0.02" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="6.336e-05" ixy="0" ixz="0" iyy="6.336e-05" iyz="0" izz="5.7931e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.012 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.064"/></geometry>
    </collision>
  </link>
  <link name="camera_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="8e-07" ixy="0" ixz="0" iyy="8e-07" iyz="0" izz="8e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
    </collision>
  </link>
  <link name="left_hand_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="4.8e-06" ixy="0" ixz="0" iyy="4.8e-06" iyz="0" izz="4.8e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <link name="left_toe_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="1.08e-07" ixy="0" ixz="0" iyy="1.08e-07" iyz="0" izz="1.08e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.003"/></geometry>
    </collision>
  </link>
  <link name="right_hand_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="4.8e-06" ixy="0" ixz="0" iyy="4.8e-06" iyz="0" izz="4.8e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <link name="right_toe_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="1.08e-07" ixy="0" ixz="0" iyy="1.08e-07" iyz="0" izz="1.08e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.003"/></geometry>
    </collision>
  </link>
  <joint name="head_pan" type="revolute">
    <parent link="base_link"/>
    <child link="neck_link"/>
    <origin xyz="0.0 0.22 -0.008" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="1.4" velocity="3.490659"/>
  </joint>
  <joint name="head_tilt" type="revolute">
    <parent link="neck_link"/>
    <child link="head_link"/>
    <origin xyz="0 0.03 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.785398" upper="0.785398" effort="1.4" velocity="3.490659"/>
  </joint>
  <joint name="left_shoulder_roll" type="revolute">
    <parent link="base_link"/>
    <child link="left_shoulder_link"/>
    <origin xyz="0.072 0.2 -0.012" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.268928" upper="2.967060" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="left_shoulder_link"/>
    <child link="left_upper_arm_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.570796" upper="2.356194" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="left_elbow" type="revolute">
    <parent link="left_upper_arm_link"/>
    <child link="left_forearm_link"/>
    <origin xyz="0.104 0.0 -0.004" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.174533" upper="2.443461" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_shoulder_roll" type="revolute">
    <parent link="base_link"/>
    <child link="right_shoulder_link"/>
    <origin xyz="-0.072 0.2 -0.012" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.268928" upper="2.967060" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_shoulder_pitch" type="revolute">
    <parent link="right_shoulder_link"/>
    <child link="right_upper_arm_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="2.356194" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_elbow" type="revolute">
    <parent link="right_upper_arm_link"/>
    <child link="right_forearm_link"/>
    <origin xyz="-0.104 0.0 -0.004" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174533" upper="2.443461" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="left_hip_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="left_hip_link"/>
    <origin xyz="0.036 -0.032 0.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.785398" upper="0.785398" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="left_hip_roll" type="revolute">
    <parent link="left_hip_link"/>
    <child link="left_hip_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="1.047198" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="left_hip_pitch" type="revolute">
    <parent link="left_hip_roll_link"/>
    <child link="left_thigh_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.523599" upper="1.919862" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh_link"/>
    <child link="left_shin_link"/>
    <origin xyz="0.002 -0.16 0.004" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.087266" upper="2.443461" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="left_ankle_pitch" type="revolute">
    <parent link="left_shin_link"/>
    <child link="left_ankle_link"/>
    <origin xyz="0.0 -0.16 -0.012" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.047198" upper="0.785398" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="left_ankle_roll" type="revolute">
    <parent link="left_ankle_link"/>
    <child link="left_foot_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_hip_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="right_hip_link"/>
    <origin xyz="-0.036 -0.032 0.0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.785398" upper="0.785398" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_hip_roll" type="revolute">
    <parent link="right_hip_link"/>
    <child link="right_hip_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.523599" upper="1.047198" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_hip_pitch" type="revolute">
    <parent link="right_hip_roll_link"/>
    <child link="right_thigh_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.523599" upper="1.919862" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh_link"/>
    <child link="right_shin_link"/>
    <origin xyz="-0.002 -0.16 0.004" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.087266" upper="2.443461" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_ankle_pitch" type="revolute">
    <parent link="right_shin_link"/>
    <child link="right_ankle_link"/>
    <origin xyz="0.0 -0.16 -0.012" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.047198" upper="0.785398" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="right_ankle_roll" type="revolute">
    <parent link="right_ankle_link"/>
    <child link="right_foot_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.523599" upper="0.523599" effort="1.4" velocity="5.235988"/>
  </joint>
  <joint name="head_camera" type="fixed">
    <parent link="head_link"/>
    <child link="camera_link"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
  <joint name="left_hand_mount" type="fixed">
    <parent link="left_forearm_link"/>
    <child link="left_hand_link"/>
    <origin xyz="0.1 0.0 0.0" rpy="0 0 0"/>
  </joint>
  <joint name="left_toe_mount" type="fixed">
    <parent link="left_foot_link"/>
    <child link="left_toe_link"/>
    <origin xyz="0.004 -0.02 0.048" rpy="0 0 0"/>
  </joint>
  <joint name="right_hand_mount" type="fixed">
    <parent link="right_forearm_link"/>
    <child link="right_hand_link"/>
    <origin xyz="-0.1 0.0 0.0" rpy="0 0 0"/>
  </joint>
  <joint name="right_toe_mount" type="fixed">
    <parent link="right_foot_link"/>
    <child link="right_toe_link"/>
    <origin xyz="-0.004 -0.02 0.048" rpy="0 0 0"/>
  </joint>
</robot>
