<?xml version="1.0"?>
<!--
  OSIRIS-REx spacecraft bus, TAGSAM arm and head, and the arm's constant-force
  spring, as modelled by Ballouz et al. (2021, MNRAS 507, 5087) section 2:
  - bus: rigid body, 1292 kg, inertia of a 1 m cube of that mass (m/6 about each axis);
  - arm: 1 m from the bus bottom face to the head, always aligned with the bus;
    prismatic joint `tagsam_compression`, 0 to 0.30 m of stroke (positive =
    the head moves up toward the bus);
  - head: 8 kg, solid-cylinder inertia (radius 0.15 m, height 0.34 m); collision
    geometry from primitives: a closed outer shell (0.30 m diameter); the inner
    cylinder and the cone (three stacked cylinders) inside it are unreachable
    for grains. This is the head the twin had before the study's open head
    (urdf/osiris_rex.urdf); kept to compare the two on the same bed.
  The spring law and the contact parameters the force laws need are in the
  model-level <gazebo><plugin> block at the end (read by the twin with an XML reader).
  Frames: z up; the bus link frame is at the bus centre of mass.
-->
<robot name="osiris_rex">
  <link name="spacecraft_bus">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1292.0"/>
      <inertia ixx="215.333333" ixy="0" ixz="0" iyy="215.333333" iyz="0" izz="215.333333"/>
    </inertial>
    <visual>
      <geometry><box size="1.0 1.0 1.0"/></geometry>
    </visual>
    <collision name="bus_box">
      <geometry><box size="1.0 1.0 1.0"/></geometry>
    </collision>
  </link>

  <!-- The arm is part of the bus's rigid assembly (its mass is in the bus). -->
  <link name="tagsam_arm">
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
    </visual>
  </link>

  <joint name="tagsam_arm_mount" type="fixed">
    <parent link="spacecraft_bus"/>
    <child link="tagsam_arm"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
  </joint>

  <joint name="tagsam_compression" type="prismatic">
    <parent link="tagsam_arm"/>
    <child link="tagsam_head"/>
    <origin xyz="0 0 -1.0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.30" effort="200.0" velocity="1.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <!-- Head frame at the top of the head (where the arm attaches). -->
  <link name="tagsam_head">
    <inertial>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <mass value="8.0"/>
      <!-- solid cylinder r = 0.15 m, h = 0.34 m: Ixx = m (3 r^2 + h^2) / 12, Izz = m r^2 / 2 -->
      <inertia ixx="0.122067" ixy="0" ixz="0" iyy="0.122067" iyz="0" izz="0.09"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.15" length="0.34"/></geometry>
    </visual>
    <collision name="outer_shell">
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.15" length="0.34"/></geometry>
    </collision>
    <collision name="inner_cylinder">
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.34"/></geometry>
    </collision>
    <collision name="deflector_cone_top">
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.08"/></geometry>
    </collision>
    <collision name="deflector_cone_mid">
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.08"/></geometry>
    </collision>
    <collision name="deflector_cone_tip">
      <origin xyz="0 0 -0.20" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.08"/></geometry>
    </collision>
  </link>

  <gazebo reference="tagsam_compression">
    <provideFeedback>true</provideFeedback>
  </gazebo>

  <!--
    Constant-force spring of the TAGSAM arm (as-built flight unit) and the
    head's contact parameters for the reduced-order force laws.
    Compression law: F(c) = base_n + gain_n * (1 - growth^c), c in metres (c_unit).
    The arm is rigid until the force through it reaches threshold_n; it pushes
    with expansion_n while re-expanding.
    contact_area_m2: effective area A of the force laws (67 N at ~500 Pa).
    head_volume_m3: effective head volume; spacecraft mass / volume = 54 g/cm^3.
  -->
  <gazebo>
    <plugin name="tag_constant_force_spring" filename="libtag_spring.so">
      <joint>tagsam_compression</joint>
      <threshold_n>67.0</threshold_n>
      <base_n>67.0</base_n>
      <gain_n>15.0</gain_n>
      <growth>1.2</growth>
      <c_unit>m</c_unit>
      <expansion_n>48.0</expansion_n>
      <contact_area_m2>0.13</contact_area_m2>
      <head_volume_m3>0.0241</head_volume_m3>
    </plugin>
  </gazebo>
</robot>
