<?xml version="1.0"?>
<!-- two_finger.xml as a URDF: the same boxes and flange cylinder, the same
     joints (limits in radians, efforts in N m), the masses of the MJCF's
     geoms at 1000 kg/m^3 and the tool centre point as a link fixed to the
     palm. -->
<robot name="two-finger">
  <link name="palm">
    <inertial><origin xyz="0.01 0 -0.0208929"/><mass value="0.1765487"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.01 0 -0.015"/><geometry><box size="0.1 0.04 0.03"/></geometry></collision>
    <collision><origin xyz="0.01 0 -0.04"/><geometry><cylinder radius="0.03" length="0.02"/></geometry></collision>
  </link>
  <link name="tcp"/>
  <joint name="tcp_joint" type="fixed"><parent link="palm"/><child link="tcp"/><origin xyz="0.01 0 0.1"/></joint>

  <link name="f1_prox">
    <inertial><origin xyz="0 0 0.025"/><mass value="0.024"/>
      <inertia ixx="6e-6" iyy="6e-6" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.025"/><geometry><box size="0.024 0.02 0.05"/></geometry></collision>
  </link>
  <joint name="f1_j1" type="revolute"><parent link="palm"/><child link="f1_prox"/><origin xyz="0.05 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-0.5235987755982988" upper="1.5707963267948966" effort="2" velocity="1"/></joint>
  <link name="f1_dist">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.0192"/>
      <inertia ixx="3e-6" iyy="3e-6" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.024 0.02 0.04"/></geometry></collision>
  </link>
  <joint name="f1_j2" type="revolute"><parent link="f1_prox"/><child link="f1_dist"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 1 0"/><limit lower="-1.5707963267948966" upper="0" effort="1" velocity="1"/></joint>

  <link name="f2_prox">
    <inertial><origin xyz="0 0 0.025"/><mass value="0.024"/>
      <inertia ixx="6e-6" iyy="6e-6" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.025"/><geometry><box size="0.024 0.02 0.05"/></geometry></collision>
  </link>
  <joint name="f2_j1" type="revolute"><parent link="palm"/><child link="f2_prox"/><origin xyz="-0.03 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.5707963267948966" upper="0.5235987755982988" effort="2" velocity="1"/></joint>
  <link name="f2_dist">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.0192"/>
      <inertia ixx="3e-6" iyy="3e-6" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.024 0.02 0.04"/></geometry></collision>
  </link>
  <joint name="f2_j2" type="revolute"><parent link="f2_prox"/><child link="f2_dist"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="1.5707963267948966" effort="1" velocity="1"/></joint>
</robot>
