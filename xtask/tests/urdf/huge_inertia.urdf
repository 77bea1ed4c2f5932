<robot name="fz">
<link name="base"/>
<link name="l1"><inertial><mass value="1"/><inertia ixx="1e160" ixy="0" ixz="0" iyy="1e160" iyz="0" izz="1e160"/></inertial></link>
<joint name="j1" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>
</robot>
