<?xml version="1.0"?>
<!-- Written by hand: a single-link object whose visual mesh is the grouped unit cube, scaled to
     4 cm x 4 cm x 8 cm and lifted by 1 cm, with a mass of 0.2 kg. -->
<robot name="tall_cube">
  <link name="body">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://mug/meshes/cube.obj" scale="0.04 0.04 0.08"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <box size="0.04 0.04 0.08"/>
      </geometry>
    </collision>
  </link>
</robot>
