<?xml version="1.0"?>
<!--
  Franka Emika Panda, 7-DOF arm, with a three-fingered hand on its flange (panda_link8).
  Kinematics only, with primitive collision geometry (no meshes). 19 joints: the arm's
  panda_joint1..7, then f1_joint0..3, f2_joint0..3, f3_joint0..3 (file order).

  ARM: copied unchanged from examples/robots/panda.urdf (Franka's published modified DH
  parameters and joint limits; rough collision cylinders of our own, radius 0.06 m).

  FINGERS: each finger is the kinematic chain of one non-thumb finger of the Allegro Hand
  (Wonik Robotics), with the numbers of SimLab's public description,
  github.com/simlabrobotics/allegro_hand_ros, allegro_hand_description/
  allegro_hand_description_right.xacro and the generated ..._right.urdf
  (finger "0", joints joint_0.0 .. joint_3.0):
    - joint0 (abduction): axis z, along the finger when it is straight; limits
      [-0.47, 0.47] rad (the xacro's limit_0 +-0.57 less its joint_safety_margin 0.1);
    - 0.0164 m (link0_z) to joint1, the first flexion joint: axis y; [-0.196, 1.61] rad;
    - 0.054 m (link1_z, proximal) to joint2: axis y; [-0.174, 1.709] rad;
    - 0.0384 m (link2_z, middle) to joint3: axis y; [-0.227, 1.618] rad;
    - 0.0267 m (link3_z 0.0387 less fingerTip_r 0.012, distal) to the fingertip sphere's
      centre, radius 0.012 m (fingerTip_r): our fixed link <finger>_tip.
  The three flexion axes are parallel; a positive flexion turns the finger towards +x of
  its base frame. Allegro's limits are copied as they are in its URDF.

  OUR OWN DESIGN (not Allegro's, not Franka's):
    - the palm: link `palm`, fixed to the flange with no offset or turn; a plate 0.02 m
      thick (collision box 0.14 x 0.14 x 0.02 m, the flange face to z = 0.02);
    - three fingers instead of Allegro's four plus thumb, at 120 degrees about the palm
      normal (the flange z axis): finger k's base (joint0's origin) at radius 0.07 m on
      the plate's far face, z = 0.02, at angle alpha_k = 0, 120, 240 degrees from the
      flange x axis, its frame turned by rpy (0, 0, alpha_k + pi) (folded into (-pi, pi])
      so that z is the palm normal (the finger points along it) and x points to the palm
      axis: every finger flexes inward;
    - the base radius 0.07 m (more than the ~0.04 m first asked for): with fingers
      pointing along the palm normal and flexing inward only (Allegro's flexion joints go
      at most 0.2 rad the other way), a fingertip cannot reach farther out than its base;
      a tripod on a 35-50 mm radius sphere, fingertip centres 47-62 mm from its axis just
      below its equator, with the finger links clear of it, needs the bases at about
      0.065-0.07 m (tests/robots and experiments/hand_grasp_study.py);
    - collision cylinders of radius 0.009 m along each finger link, from its joint to the
      next (Allegro's collision boxes are 0.0196 x 0.0275 m across); the distal one ends
      0.012 m short of the fingertip centre (0.0147 m long). No collision on the tip
      links: the fingertip sphere is the planner's (tip_radius in the scene).
  effort and velocity of the finger joints are placeholders that yourdfpy wants (Allegro's
  URDF has 0); the planner uses neither.
-->
<robot name="panda_hand">

  <link name="panda_link0">
    <collision><origin xyz="0 0 0.08" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.16"/></geometry></collision>
  </link>
  <link name="panda_link1">
    <collision><origin xyz="0 0 -0.12" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.16"/></geometry></collision>
  </link>
  <link name="panda_link2">
    <collision><origin xyz="0 -0.16 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.16"/></geometry></collision>
  </link>
  <link name="panda_link3">
    <collision><origin xyz="0.04 0 -0.06" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <link name="panda_link4">
    <collision><origin xyz="-0.04 0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <link name="panda_link5">
    <collision><origin xyz="0 0.04 -0.16" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></collision>
  </link>
  <link name="panda_link6">
    <collision><origin xyz="0.04 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.08"/></geometry></collision>
  </link>
  <link name="panda_link7">
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.06"/></geometry></collision>
  </link>
  <link name="panda_link8"/>

  <!-- the palm (our design): a plate 0.02 m thick on the flange -->
  <link name="palm">
    <collision><origin xyz="0 0 0.01" rpy="0 0 0"/><geometry><box size="0.14 0.14 0.02"/></geometry></collision>
  </link>
  <!-- finger f1 at 0 degrees: Allegro finger links (0.0164, 0.054, 0.0384, 0.0267 m) -->
  <link name="f1_link0"><collision><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0164"/></geometry></collision></link>
  <link name="f1_link1"><collision><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.054"/></geometry></collision></link>
  <link name="f1_link2"><collision><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0384"/></geometry></collision></link>
  <link name="f1_link3"><collision><origin xyz="0 0 0.00735" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0147"/></geometry></collision></link>
  <link name="f1_tip"/>
  <!-- finger f2 at 120 degrees: Allegro finger links (0.0164, 0.054, 0.0384, 0.0267 m) -->
  <link name="f2_link0"><collision><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0164"/></geometry></collision></link>
  <link name="f2_link1"><collision><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.054"/></geometry></collision></link>
  <link name="f2_link2"><collision><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0384"/></geometry></collision></link>
  <link name="f2_link3"><collision><origin xyz="0 0 0.00735" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0147"/></geometry></collision></link>
  <link name="f2_tip"/>
  <!-- finger f3 at 240 degrees: Allegro finger links (0.0164, 0.054, 0.0384, 0.0267 m) -->
  <link name="f3_link0"><collision><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0164"/></geometry></collision></link>
  <link name="f3_link1"><collision><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.054"/></geometry></collision></link>
  <link name="f3_link2"><collision><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0384"/></geometry></collision></link>
  <link name="f3_link3"><collision><origin xyz="0 0 0.00735" rpy="0 0 0"/><geometry><cylinder radius="0.009" length="0.0147"/></geometry></collision></link>
  <link name="f3_tip"/>

  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/><child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/><child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/><child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/><child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/><child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/><child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/><child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/><child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <joint name="palm_joint" type="fixed">
    <parent link="panda_link8"/><child link="palm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="f1_joint0" type="revolute">
    <parent link="palm"/><child link="f1_link0"/>
    <origin xyz="0.07 0 0.02" rpy="0 0 3.141592653589793"/><axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="1" velocity="1"/>
  </joint>
  <joint name="f1_joint1" type="revolute">
    <parent link="f1_link0"/><child link="f1_link1"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="1" velocity="1"/>
  </joint>
  <joint name="f1_joint2" type="revolute">
    <parent link="f1_link1"/><child link="f1_link2"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="1" velocity="1"/>
  </joint>
  <joint name="f1_joint3" type="revolute">
    <parent link="f1_link2"/><child link="f1_link3"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="1" velocity="1"/>
  </joint>
  <joint name="f1_tip_joint" type="fixed">
    <parent link="f1_link3"/><child link="f1_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <joint name="f2_joint0" type="revolute">
    <parent link="palm"/><child link="f2_link0"/>
    <origin xyz="-0.035 0.0606217782649107 0.02" rpy="0 0 -1.0471975511965985"/><axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="1" velocity="1"/>
  </joint>
  <joint name="f2_joint1" type="revolute">
    <parent link="f2_link0"/><child link="f2_link1"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="1" velocity="1"/>
  </joint>
  <joint name="f2_joint2" type="revolute">
    <parent link="f2_link1"/><child link="f2_link2"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="1" velocity="1"/>
  </joint>
  <joint name="f2_joint3" type="revolute">
    <parent link="f2_link2"/><child link="f2_link3"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="1" velocity="1"/>
  </joint>
  <joint name="f2_tip_joint" type="fixed">
    <parent link="f2_link3"/><child link="f2_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <joint name="f3_joint0" type="revolute">
    <parent link="palm"/><child link="f3_link0"/>
    <origin xyz="-0.035 -0.0606217782649107 0.02" rpy="0 0 1.0471975511965972"/><axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="1" velocity="1"/>
  </joint>
  <joint name="f3_joint1" type="revolute">
    <parent link="f3_link0"/><child link="f3_link1"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="1" velocity="1"/>
  </joint>
  <joint name="f3_joint2" type="revolute">
    <parent link="f3_link1"/><child link="f3_link2"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="1" velocity="1"/>
  </joint>
  <joint name="f3_joint3" type="revolute">
    <parent link="f3_link2"/><child link="f3_link3"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="1" velocity="1"/>
  </joint>
  <joint name="f3_tip_joint" type="fixed">
    <parent link="f3_link3"/><child link="f3_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
</robot>
