# Franka Emika Panda, 7-DOF: a robot given by its URDF (config/panda.urdf, copied here as a YAML
# block string; test/core/test_urdf.py checks that the two agree). ROS 2 params-file form: the
# node loads it with `--ros-args --params-file`, pso_ik_ros.core.load_robot() reads the same file.
# The IK chain runs from base_link to tip_link (the flange); the hand is a branch and is ignored.
/**:
  ros__parameters:
    base_link: panda_link0
    tip_link: panda_link8
    robot_description: |
      <?xml version="1.0"?>
      <!-- Franka Emika Panda arm, kinematics only, written for pso_ik_ros from the published values:
           the Franka Control Interface documentation, page "Robot and interface specifications /
           control parameters" (frankaemika.github.io/docs/control_parameters.html): the modified-DH
           table (d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825, d5 = 0.384, a7 = 0.088 m, flange
           d = 0.107 m) written as URDF joint origins with z axes, joint limits q_min/q_max [rad],
           velocity limits dq_max [rad/s] and torque limits tau_max [N m] (efforts). Visuals are plain
           spheres and cylinders so that RViz shows the arm without franka_description's meshes;
           the hand and fingers are a branch off the panda_link0 -> panda_link8 chain. -->
      <robot name="panda">
        <material name="panda_white"><color rgba="0.92 0.92 0.92 1"/></material>
        <material name="panda_grey"><color rgba="0.35 0.35 0.38 1"/></material>
        <link name="panda_link0">
          <visual><origin xyz="0 0 0.1665" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.333"/></geometry><material name="panda_white"/></visual>
        </link>
        <link name="panda_link1">
          <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.07"/></geometry><material name="panda_white"/></visual>
        </link>
        <joint name="panda_joint1" type="revolute">
          <origin xyz="0 0 0.333" rpy="0 0 0"/>
          <parent link="panda_link0"/>
          <child link="panda_link1"/>
          <axis xyz="0 0 1"/>
          <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.1750"/>
        </joint>
        <link name="panda_link2">
          <visual><origin xyz="0 -0.158 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.316"/></geometry><material name="panda_white"/></visual>
        </link>
        <joint name="panda_joint2" type="revolute">
          <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
          <parent link="panda_link1"/>
          <child link="panda_link2"/>
          <axis xyz="0 0 1"/>
          <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.1750"/>
        </joint>
        <link name="panda_link3">
          <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.065"/></geometry><material name="panda_white"/></visual>
        </link>
        <joint name="panda_joint3" type="revolute">
          <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
          <parent link="panda_link2"/>
          <child link="panda_link3"/>
          <axis xyz="0 0 1"/>
          <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.1750"/>
        </joint>
        <link name="panda_link4">
          <visual><origin xyz="-0.0825 0.192 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.055" length="0.384"/></geometry><material name="panda_white"/></visual>
        </link>
        <joint name="panda_joint4" type="revolute">
          <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
          <parent link="panda_link3"/>
          <child link="panda_link4"/>
          <axis xyz="0 0 1"/>
          <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.1750"/>
        </joint>
        <link name="panda_link5">
          <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.06"/></geometry><material name="panda_white"/></visual>
        </link>
        <joint name="panda_joint5" type="revolute">
          <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
          <parent link="panda_link4"/>
          <child link="panda_link5"/>
          <axis xyz="0 0 1"/>
          <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.6100"/>
        </joint>
        <link name="panda_link6">
          <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry><material name="panda_white"/></visual>
        </link>
        <joint name="panda_joint6" type="revolute">
          <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
          <parent link="panda_link5"/>
          <child link="panda_link6"/>
          <axis xyz="0 0 1"/>
          <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.6100"/>
        </joint>
        <link name="panda_link7">
          <visual><origin xyz="0 0 0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.107"/></geometry><material name="panda_white"/></visual>
        </link>
        <joint name="panda_joint7" type="revolute">
          <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
          <parent link="panda_link6"/>
          <child link="panda_link7"/>
          <axis xyz="0 0 1"/>
          <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.6100"/>
        </joint>
        <link name="panda_link8"/>
        <joint name="panda_joint8" type="fixed">
          <origin xyz="0 0 0.107" rpy="0 0 0"/>
          <parent link="panda_link7"/>
          <child link="panda_link8"/>
        </joint>
        <link name="panda_hand">
          <visual><origin xyz="0 0 0.03" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.03" length="0.2"/></geometry><material name="panda_grey"/></visual>
        </link>
        <joint name="panda_hand_joint" type="fixed">
          <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
          <parent link="panda_link8"/>
          <child link="panda_hand"/>
        </joint>
        <link name="panda_leftfinger">
          <visual><origin xyz="0 0 0.025" rpy="0 0 0"/><geometry><cylinder radius="0.01" length="0.05"/></geometry><material name="panda_grey"/></visual>
        </link>
        <joint name="panda_finger_joint1" type="prismatic">
          <origin xyz="0 0 0.0584" rpy="0 0 0"/>
          <parent link="panda_hand"/>
          <child link="panda_leftfinger"/>
          <axis xyz="0 1 0"/>
          <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
        </joint>
        <link name="panda_rightfinger">
          <visual><origin xyz="0 0 0.025" rpy="0 0 0"/><geometry><cylinder radius="0.01" length="0.05"/></geometry><material name="panda_grey"/></visual>
        </link>
        <joint name="panda_finger_joint2" type="prismatic">
          <origin xyz="0 0 0.0584" rpy="0 0 0"/>
          <parent link="panda_hand"/>
          <child link="panda_rightfinger"/>
          <axis xyz="0 -1 0"/>
          <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
          <mimic joint="panda_finger_joint1"/>
        </joint>
      </robot>
