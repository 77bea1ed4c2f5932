<?xml version="1.0"?>
<!-- Test fixture: a 2R arm with a tilted second axis, a fixed tool and a fixed link between the joints; link l2 has no inertial (the tool carries the mass of its body), which imports. -->
<robot name="missing_inertial">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <link name="mid"><inertial><origin xyz="0.05 0 0" rpy="0.3 0 0"/><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.003"/></inertial></link>
  <link name="l2">
  </link>
  <link name="tool"><inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/><dynamics damping="-1"/></joint>
  <joint name="fix" type="fixed"><parent link="l1"/><child link="mid"/><origin xyz="0 0 0.4" rpy="1.5707963267948966 0 0"/></joint>
  <joint name="j2" type="continuous"><parent link="mid"/><child link="l2"/><origin xyz="0.1 0 0" rpy="0 0.2 0"/><axis xyz="0 0.6 0.8"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.2" rpy="0 0 0"/></joint>
</robot>
