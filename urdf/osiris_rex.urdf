<?xml version="1.0"?>
<!--
  OSIRIS-REx spacecraft bus, TAGSAM arm and head, and the arm's constant-force
  spring, as modelled by Ballouz et al. (2021, MNRAS 507, 5087) section 2:
  - bus: rigid body, 1292 kg, inertia of a 1 m cube of that mass (m/6 about each axis);
  - arm: 1 m from the bus bottom face to the head, always aligned with the bus;
    prismatic joint `tagsam_compression`, 0 to 0.30 m of stroke (positive =
    the head moves up toward the bus);
  - head: 8 kg, solid-cylinder inertia (radius 0.15 m, height 0.34 m); collision
    geometry the study's six primitives, open below: an outer hollow cylinder
    (0.30 m diameter), an inner hollow cylinder (0.20 m), a deflector cone
    tapering downward (0.16 m to 0.04 m over 0.24 m), the roof of the annular
    chamber, the roof of the inner chamber, and the cone's tip disk.
    (urdf/osiris_rex_closed.urdf: the same lander with one closed cylinder.)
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
    <!-- The study's six primitives (three cylinders, three disks) as zero-
         thickness surfaces, open at the bottom: meshes written by
         urdf/meshes/make_meshes.py (URDF has no open tube, cone or annulus).
         Reading of the study: urdf/README.md. -->
    <visual>
      <geometry><mesh filename="meshes/outer_wall.obj"/></geometry>
    </visual>
    <visual>
      <geometry><mesh filename="meshes/inner_wall.obj"/></geometry>
    </visual>
    <visual>
      <geometry><mesh filename="meshes/deflector_cone.obj"/></geometry>
    </visual>
    <visual>
      <geometry><mesh filename="meshes/roof.obj"/></geometry>
    </visual>
    <collision name="outer_wall">
      <geometry><mesh filename="meshes/outer_wall.obj"/></geometry>
    </collision>
    <collision name="inner_wall">
      <geometry><mesh filename="meshes/inner_wall.obj"/></geometry>
    </collision>
    <collision name="deflector_cone">
      <geometry><mesh filename="meshes/deflector_cone.obj"/></geometry>
    </collision>
    <collision name="roof">
      <geometry><mesh filename="meshes/roof.obj"/></geometry>
    </collision>
    <collision name="inner_roof">
      <geometry><mesh filename="meshes/inner_roof.obj"/></geometry>
    </collision>
    <collision name="cone_tip">
      <geometry><mesh filename="meshes/cone_tip.obj"/></geometry>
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
