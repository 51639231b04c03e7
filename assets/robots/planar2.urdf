<?xml version="1.0"?>
<!-- The two-link planar arm of docs/model.md §1 (shared/model/src/arm.rs, ArmModel::PAPER) as a
     URDF, so that the generic chain can be checked against the closed form
     (shared/urdf/tests/planar2.rs) and against Pinocchio (tests/pinocchio.rs).

     m1 = 2.3 kg at the end of link 1 (the elbow), m2 = 4.6 kg at the tip, l1 = l2 = 0.5 m: point
     masses, so each <inertial> has its mass at the link's end and a zero rotational inertia.
     The arm moves in the x-y plane of `base` and both joints turn about z. Gravity acts along -z
     (URDF's and Pinocchio's convention), normal to the plane: it does no work and g(q) = 0, the
     paper's horizontal arm with G = 0. The joints are `continuous`: the closed form has no
     position, speed or effort limits. Written for this repository; same licence as its code. -->
<robot name="planar2">
  <link name="base"/>
  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="4.6"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
