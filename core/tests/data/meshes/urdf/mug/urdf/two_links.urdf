<?xml version="1.0"?>
<!-- Written by hand: two links with geometry, which is not a single object. -->
<robot name="arm">
  <link name="base"><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>
  <link name="lid"><visual><geometry><sphere radius="0.05"/></geometry></visual></link>
  <joint name="hinge" type="fixed"><parent link="base"/><child link="lid"/></joint>
</robot>
