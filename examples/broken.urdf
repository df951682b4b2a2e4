<?xml version="1.0"?>
<!--
  needle_guide.urdf: the 3-DoF MRI-guided prostate-biopsy needle guide of needle-twin.

  Units: metres, radians, kilograms (SI), as URDF requires. needle-twin shows
  millimetres and degrees to the user and converts at its boundary.

  Frames (docs/model.md, conventions):
    base_link    the robot frame: origin at the needle pivot on the end-effector
                 axis at translation 0; z along the end-effector axis; x towards
                 the needle at rotation 0.
    carriage     translates along base_link z            (joint "translation")
    end_effector rotates about carriage z                 (joint "rotation")
    needle       slides along the 45-degree needle line   (joint "insertion");
                 its frame sits on the needle tip, z along the needle, so the
                 tip is at the pivot when the needle is fully retracted
    needle_tip   the tip, a fixed frame on needle
    marker_1..4  MR-visible fiducials (1 g capsules). marker_1..3 sit on the
                 end-effector surface and are never collinear; marker_4 rides on
                 the needle axis and sits on the pivot when the needle is fully
                 retracted, as step 2 of the course notes' calibration requires.

  Geometry (docs/model.md S2): end effector a cylinder of diameter 30 mm along z,
  rectal wall gap 5 mm, gland a sphere of radius 30 mm whose centre therefore
  lies 15 + 5 + 30 = 50 mm from the end-effector axis; the default scenario
  puts it at the course notes' worst case C = (50, 0, 64.142) mm (docs/model.md S7).

  Joint limits, derived from that geometry with `needle-twin rom`, plus margin:
    translation  the tip height is z = t + d cos(a) and the depth is
                 d = rho / sin(a), so over the gland t = z - rho cot(a) spans
                 C_z - 50 -/+ 30 / sin(45 deg) = [-28.28, 56.57] mm (84.85 mm,
                 not the course notes' 60 mm). Limits [-35, 65] mm keep about 7 mm each side.
    rotation     the tangents from the axis to the gland are at
                 +/- asin(30 / 50) = +/- 36.87 deg (73.74 deg, not the course notes'
                 61.93 deg, which used atan). Limits +/- 40 deg.
    insertion    the depth spans (50 -/+ 30) / sin(45 deg) = [28.28, 113.14] mm,
                 and the needle must retract to 0 (tip at the pivot, inside the
                 end effector) between targets. Limits [0, 120] mm.
  Effort and velocity: a piezo-driven MR-safe stage; 20 mm/s and 30 deg/s,
  with forces well above the needle-tissue insertion force of a few newtons.
-->
<robot name="needle_guide">

  <material name="frame_grey"><color rgba="0.6 0.6 0.65 1"/></material>
  <material name="probe_white"><color rgba="0.9 0.9 0.85 1"/></material>
  <material name="needle_steel"><color rgba="0.75 0.75 0.8 1"/></material>
  <material name="marker_yellow"><color rgba="1.0 0.85 0.1 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <mass value="1.0"/>
      <!-- box 60 x 60 x 20 mm -->
      <inertia ixx="3.3333e-4" ixy="0" ixz="0" iyy="3.3333e-4" iyz="0" izz="6.0e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.02"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.02"/></geometry>
    </collision>
  </link>

  <link name="carriage">
    <inertial>
      <origin xyz="0 0 -0.085" rpy="0 0 0"/>
      <mass value="0.3"/>
      <!-- box 40 x 40 x 20 mm: m (b^2 + c^2) / 12 -->
      <inertia ixx="5.0e-5" ixy="0" ixz="0" iyy="5.0e-5" iyz="0" izz="8.0e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.085" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.02"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.085" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.02"/></geometry>
    </collision>
  </link>

  <link name="end_effector">
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.2"/>
      <!-- solid cylinder r = 15 mm, h = 100 mm: m (3 r^2 + h^2) / 12, m r^2 / 2 -->
      <inertia ixx="1.7792e-4" ixy="0" ixz="0" iyy="1.7792e-4" iyz="0" izz="2.25e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.1"/></geometry>
      <material name="probe_white"/>
    </visual>
    <collision>
      <!-- the 30 mm end effector: z from -75 mm to +25 mm about the pivot, so the
           needle leaves it through the side wall at 15 / sin(45 deg) = 21.21 mm -->
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.1"/></geometry>
    </collision>
  </link>

  <link name="needle">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="0.01"/>
      <!-- 18 G needle (1.27 mm) 200 mm long with its slider: m (3 r^2 + L^2) / 12, m r^2 / 2 -->
      <inertia ixx="3.3334e-5" ixy="0" ixz="0" iyy="3.3334e-5" iyz="0" izz="2.016e-9"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.000635" length="0.2"/></geometry>
      <material name="needle_steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.000635" length="0.2"/></geometry>
    </collision>
  </link>

  <link name="needle_tip"/>

  <link name="marker_1">
    <inertial>
      <mass value="0.001"/>
      <!-- sphere r = 2 mm: 2 m r^2 / 5 -->
      <inertia ixx="1.6e-9" ixy="0" ixz="0" iyy="1.6e-9" iyz="0" izz="1.6e-9"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.002"/></geometry>
      <material name="marker_yellow"/>
    </visual>
  </link>
  <link name="marker_2">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1.6e-9" ixy="0" ixz="0" iyy="1.6e-9" iyz="0" izz="1.6e-9"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.002"/></geometry>
      <material name="marker_yellow"/>
    </visual>
  </link>
  <link name="marker_3">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1.6e-9" ixy="0" ixz="0" iyy="1.6e-9" iyz="0" izz="1.6e-9"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.002"/></geometry>
      <material name="marker_yellow"/>
    </visual>
  </link>
  <link name="marker_4">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1.6e-9" ixy="0" ixz="0" iyy="1.6e-9" iyz="0" izz="1.6e-9"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.002"/></geometry>
      <material name="marker_yellow"/>
    </visual>
  </link>

  <joint name="translation" type="prismatic">
    <parent link="base_link"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.035" upper="0.065" effort="50" velocity="0.02"/>
  </joint>

  <joint name="rotation" type="revolute">
    <parent link="carriage"/>
    <child link="end_effector"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- +/- 40 deg -->
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="2" velocity="0.5235987755982988"/>
  </joint>

  <joint name="insertion" type="prismatic">
    <parent link="end_effector"/>
    <child link="needle"/>
    <!-- pitch 45 deg about y turns z into (sin 45, 0, cos 45): the needle line in the x-z plane -->
    <origin xyz="0 0 0" rpy="0 0.7853981633974483 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.2" upper="0.12" effort="20" velocity="0.02"/>
  </joint>

  <joint name="needle_tip_joint" type="fixed">
    <parent link="needle"/>
    <child link="needle_tip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <joint name="marker_1_joint" type="fixed">
    <parent link="end_effector"/>
    <child link="marker_1"/>
    <origin xyz="-0.015 0 -0.01" rpy="0 0 0"/>
  </joint>
  <joint name="marker_2_joint" type="fixed">
    <parent link="end_effector"/>
    <child link="marker_2"/>
    <origin xyz="0 0.015 -0.03" rpy="0 0 0"/>
  </joint>
  <joint name="marker_3_joint" type="fixed">
    <parent link="end_effector"/>
    <child link="marker_3"/>
    <origin xyz="0 -0.015 -0.05" rpy="0 0 0"/>
  </joint>
  <joint name="marker_4_joint" type="fixed">
    <parent link="needle"/>
    <child link="marker_4"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

</robot>
