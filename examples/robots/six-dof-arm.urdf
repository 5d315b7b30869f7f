<?xml version="1.0"?>
<!--
  The 6-DOF arm of examples/spatial-sphere.toml (and spatial-ellipsoid, spatial-cylinder)
  written as URDF: base yaw, shoulder and elbow pitch, a spherical wrist, the fingertip
  0.05 m beyond it. Kinematics only, with primitive collision geometry.

  Where the numbers come from: the scene's standard DH rows [a, alpha, d, theta_offset]
  (m, rad), joint i giving Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
  (kernels/spatial/arm.py):

    row 1: [0,    pi/2, 0.10, 0   ]     row 4: [0, -pi/2, 0.16, 0]
    row 2: [0.20, 0,    0,    0   ]     row 5: [0,  pi/2, 0,    0]
    row 3: [0,    pi/2, 0,    pi/2]     row 6: [0,  0,    0.05, 0]

  and the scene's joint_limits (rad): [-3, 3], [-2.5, 2.5], [-2.5, 2.5], [-3, 3],
  [-2.5, 2.5], [-3, 3].

  Frames: link `base` is DH frame 0 (the scene's `base` pose) and link `link<i>` is DH
  frame i, for i = 1..6. A URDF joint turns about an axis through its own origin, so each
  DH row is two joints: the revolute `joint<i>` (origin Rz(theta_offset_i), axis z) turns
  the intermediate link `rotor<i>` (DH frame i-1 turned by q_i + theta_offset_i; no
  geometry), and the fixed `dh<i>` (origin xyz = (a_i, 0, d_i), rpy = (alpha_i, 0, 0),
  i.e. Tz(d_i) Tx(a_i) Rx(alpha_i)) carries `link<i>`. The fixed link `tip` sits at frame
  6's origin: the fingertip sphere's centre (the scene's tip_radius 0.012 m is the
  planner's, not a collision element here).

  Collision: a cylinder of radius 0.01 m (the scene's link_radius) along each DH link,
  between the origins of frames i-1 and i, on link<i>; in frame i the origin of frame i-1
  is (-a_i, -d_i sin alpha_i, -d_i cos alpha_i). Rows 3 and 5 have zero length: no
  cylinder; the last one stops 0.012 m (the scene's tip radius) short of the fingertip
  centre. (The planner checks a cylinder as the capsule that contains it, which is the
  spatial_arm's link capsule.)

  effort and velocity are placeholders that yourdfpy wants; the planner uses neither.
  tests/robots/test_shipped_urdfs.py checks every frame against kernels.spatial.arm.frames.
-->
<robot name="six_dof_arm">
  <link name="base"/>

  <link name="rotor1"/>
  <link name="link1">
    <!-- frame 0 origin in frame 1: (0, -0.10, 0); length 0.10 -->
    <collision><origin xyz="0 -0.05 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.01" length="0.1"/></geometry></collision>
  </link>
  <link name="rotor2"/>
  <link name="link2">
    <!-- frame 1 origin in frame 2: (-0.20, 0, 0); length 0.20 -->
    <collision><origin xyz="-0.1 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.01" length="0.2"/></geometry></collision>
  </link>
  <link name="rotor3"/>
  <link name="link3"/>  <!-- row 3: a = d = 0, no cylinder -->
  <link name="rotor4"/>
  <link name="link4">
    <!-- frame 3 origin in frame 4: (0, 0.16, 0); length 0.16 -->
    <collision><origin xyz="0 0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.01" length="0.16"/></geometry></collision>
  </link>
  <link name="rotor5"/>
  <link name="link5"/>  <!-- row 5: a = d = 0, no cylinder -->
  <link name="rotor6"/>
  <link name="link6">
    <!-- frame 5 origin in frame 6: (0, 0, -0.05); the cylinder stops the fingertip
         radius (0.012) short of the fingertip centre, as the spatial_arm's last link
         does against the object: only the fingertip sphere may touch it -->
    <collision><origin xyz="0 0 -0.031" rpy="0 0 0"/><geometry><cylinder radius="0.01" length="0.038"/></geometry></collision>
  </link>
  <link name="tip"/>

  <!-- row 1: [0, pi/2, 0.10, 0] -->
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="rotor1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="10" velocity="2"/>
  </joint>
  <joint name="dh1" type="fixed">
    <parent link="rotor1"/><child link="link1"/>
    <origin xyz="0 0 0.1" rpy="1.5707963267948966 0 0"/>
  </joint>
  <!-- row 2: [0.20, 0, 0, 0] -->
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="rotor2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="2"/>
  </joint>
  <joint name="dh2" type="fixed">
    <parent link="rotor2"/><child link="link2"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <!-- row 3: [0, pi/2, 0, pi/2] -->
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="rotor3"/>
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="2"/>
  </joint>
  <joint name="dh3" type="fixed">
    <parent link="rotor3"/><child link="link3"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>
  <!-- row 4: [0, -pi/2, 0.16, 0] -->
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="rotor4"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="10" velocity="2"/>
  </joint>
  <joint name="dh4" type="fixed">
    <parent link="rotor4"/><child link="link4"/>
    <origin xyz="0 0 0.16" rpy="-1.5707963267948966 0 0"/>
  </joint>
  <!-- row 5: [0, pi/2, 0, 0] -->
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="rotor5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="2"/>
  </joint>
  <joint name="dh5" type="fixed">
    <parent link="rotor5"/><child link="link5"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>
  <!-- row 6: [0, 0, 0.05, 0] -->
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="rotor6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="10" velocity="2"/>
  </joint>
  <joint name="dh6" type="fixed">
    <parent link="rotor6"/><child link="link6"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link6"/><child link="tip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
