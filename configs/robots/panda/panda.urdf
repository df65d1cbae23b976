<?xml version="1.0"?>
<!--
  Franka Emika Panda (FER), 7 DoF, fixed base, with a rigid sanding tool at the flange.
  Written for ciid from published figures (not derived from any upstream URDF file):

  [1] Kinematics: Franka Control Interface documentation, "Robot and interface specifications",
      Denavit-Hartenberg parameters (Craig / modified convention),
      https://frankaemika.github.io/docs/control_parameters.html
        joint  a (m)     d (m)   alpha (rad)
        1      0         0.333   0
        2      0         0       -pi/2
        3      0         0.316   pi/2
        4      0.0825    0       pi/2
        5     -0.0825    0.384   -pi/2
        6      0         0       pi/2
        7      0.088     0       pi/2
        flange 0         0.107   0
      Each row T = RotX(alpha) TransX(a) RotZ(theta) TransZ(d) is written as a URDF origin
      xyz = (a, -sin(alpha) d, cos(alpha) d), rpy = (alpha, 0, 0), axis z. So panda_linkN is DH frame N.
  [2] Limits: same page, "Limits for Panda": q_min/q_max, dq_max (2.1750 rad/s joints 1-4, 2.6100 rad/s
      joints 5-7), tau_j_max (87 N m joints 1-4, 12 N m joints 5-7).
  [3] Link inertials (links 1-7): C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca,
      "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters
      Using Penalty-Based Optimization", IEEE RA-L 4(4):4147-4154, 2019, supplementary material
      Tables VIII-IX: mass, centre of mass in the DH link frame, inertia about the centre of mass
      (axes parallel to the link frame), taken as published.
  [4] Total arm weight "approx. 18 kg": Franka Emika Panda datasheet.

  Estimated by us (see README.md): the panda_link0 inertial (Gaz et al. identify links 1-7 only; its
  mass makes the arm total 18.0 kg, its inertia is a solid cylinder), the sanding tool, and every
  collision primitive. Collision uses spheres and cylinders only, no meshes.
-->
<robot name="panda_sander">
  <link name="panda_link0">
    <!-- Estimated: 18.0 kg [4] minus the 16.062132 kg of links 1-7 [3]; solid cylinder r 0.09 m, h 0.14 m. -->
    <inertial>
      <origin xyz="-0.04 0 0.07" rpy="0 0 0"/>
      <mass value="1.937868"/>
      <inertia ixx="0.007089" ixy="0" ixz="0" iyy="0.007089" iyz="0" izz="0.007849"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.14"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.09 0 0.07" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
  </link>

  <link name="panda_link1">
    <inertial>
      <origin xyz="3.875e-03 2.081e-03 -0.1750" rpy="0 0 0"/>
      <mass value="4.970684"/>
      <inertia ixx="7.0337e-01" ixy="-1.3900e-04" ixz="6.7720e-03" iyy="7.0661e-01" iyz="1.9169e-02" izz="9.1170e-03"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.1750" effort="87"/>
  </joint>

  <link name="panda_link2">
    <inertial>
      <origin xyz="-3.141e-03 -2.872e-02 3.495e-03" rpy="0 0 0"/>
      <mass value="0.646926"/>
      <inertia ixx="7.9620e-03" ixy="-3.9250e-03" ixz="1.0254e-02" iyy="2.8110e-02" iyz="7.0400e-04" izz="2.5995e-02"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.13 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.1750" effort="87"/>
  </joint>

  <link name="panda_link3">
    <inertial>
      <origin xyz="2.7518e-02 3.9252e-02 -6.6502e-02" rpy="0 0 0"/>
      <mass value="3.228604"/>
      <inertia ixx="3.7242e-02" ixy="-4.7610e-03" ixz="-1.1396e-02" iyy="3.6155e-02" iyz="-1.2805e-02" izz="1.0830e-02"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0825 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.1750" effort="87"/>
  </joint>

  <link name="panda_link4">
    <inertial>
      <origin xyz="-5.317e-02 1.04419e-01 2.7454e-02" rpy="0 0 0"/>
      <mass value="3.587895"/>
      <inertia ixx="2.5853e-02" ixy="7.7960e-03" ixz="-1.3320e-03" iyy="1.9552e-02" iyz="8.6410e-03" izz="2.8323e-02"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.075"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.0825 0.12 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.1750" effort="87"/>
  </joint>

  <link name="panda_link5">
    <inertial>
      <origin xyz="-1.1953e-02 4.1065e-02 -3.8437e-02" rpy="0 0 0"/>
      <mass value="1.225946"/>
      <inertia ixx="3.5549e-02" ixy="-2.1170e-03" ixz="-4.0370e-03" iyy="2.9474e-02" iyz="2.2900e-04" izz="8.6270e-03"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.26" rpy="0 0 0"/>
      <geometry><sphere radius="0.075"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.075 -0.17" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.075 -0.08" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.6100" effort="12"/>
  </joint>

  <link name="panda_link6">
    <inertial>
      <origin xyz="6.0149e-02 -1.4117e-02 -1.0517e-02" rpy="0 0 0"/>
      <mass value="1.666555"/>
      <inertia ixx="1.9640e-03" ixy="1.0900e-04" ixz="-1.1580e-03" iyy="4.3540e-03" iyz="3.4100e-04" izz="5.4330e-03"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.088 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.6100" effort="12"/>
  </joint>

  <link name="panda_link7">
    <inertial>
      <origin xyz="1.0517e-02 -4.252e-03 6.1597e-02" rpy="0 0 0"/>
      <mass value="0.735522"/>
      <inertia ixx="1.2516e-02" ixy="-4.2800e-04" ixz="-1.1960e-03" iyy="1.0027e-02" iyz="-7.4100e-04" izz="4.8150e-03"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.6100" effort="12"/>
  </joint>

  <!-- Flange frame (DH row "flange"); no mass of its own. -->
  <link name="panda_link8"/>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>

  <!--
    Sanding tool (estimated, see README.md): a rigid 1.0 kg body bolted to the flange, modelled as a
    solid cylinder r 0.045 m from the flange face to the pad face 0.110 m below it, centre of mass on the
    flange axis at 0.055 m. Ixx = Iyy = m (3 r^2 + L^2) / 12, Izz = m r^2 / 2.
  -->
  <link name="sanding_tool">
    <inertial>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1.514583e-03" ixy="0" ixz="0" iyy="1.514583e-03" iyz="0" izz="1.0125e-03"/>
    </inertial>
    <!-- Housing stops 0.016 m short of the pad face so that only the pad spheres touch a flat surface. -->
    <collision>
      <origin xyz="0 0 0.047" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.094"/></geometry>
    </collision>
  </link>
  <joint name="sanding_tool_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="sanding_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!--
    Contact face of the pad: origin at the centre of the face, z along the flange axis (pointing out of
    the tool, into the work surface). Five spheres of r 0.008 m: one at the centre, tangent to the face
    plane z = 0, and four on a 0.035 m circle standing 0.2 mm behind it (a slightly domed face). On a
    flat surface the centre sphere carries the load and a rim sphere touches only past a tilt of
    5.7 mrad. With all five tangent, the rigid flat face's load was statically indeterminate: the
    controller carried it on one sphere while the other four sat at zero gap, and a tilt of
    micro-radians in the simulator touched one of them for a tick (3-5 N force spikes while sliding;
    docs/robots.md).
  -->
  <link name="sanding_pad">
    <collision>
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.035 0 -0.0082" rpy="0 0 0"/>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.035 -0.0082" rpy="0 0 0"/>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.035 0 -0.0082" rpy="0 0 0"/>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.035 -0.0082" rpy="0 0 0"/>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
  </link>
  <joint name="sanding_pad_joint" type="fixed">
    <parent link="sanding_tool"/>
    <child link="sanding_pad"/>
    <origin xyz="0 0 0.110" rpy="0 0 0"/>
  </joint>
</robot>
