# Yaskawa Motoman SIA20D, 7-DOF: the paper's Table 1 in SI units (metres, radians).
# ROS 2 params-file form: the node loads this file with `--ros-args --params-file`, and
# pso_ik_ros.core.load_robot() reads the `robot` block of the same file.
/**:
  ros__parameters:
    robot:
      name: sia20d
      base_frame: base_link
      tool_frame: tool0                      # the tool plate (flange) of link 7
      joint_names: [joint_s, joint_l, joint_e, joint_u, joint_r, joint_b, joint_t]
      dh:                                    # standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha)
        d: [0.41, 0.0, 0.49, 0.0, 0.42, 0.0, 0.18]          # m
        a: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]               # m
        alpha: [-1.5707963267948966, 1.5707963267948966, -1.5707963267948966, 1.5707963267948966,
                -1.5707963267948966, 1.5707963267948966, 0.0]  # rad (-90, 90, -90, 90, -90, 90, 0 deg)
        theta_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]    # rad, added to each joint value
      # rad: +-180, +-110, +-170, +-130, +-180, +-110, +-180 deg
      lower: [-3.141592653589793, -1.9198621771937625, -2.9670597283903604, -2.2689280275926285,
              -3.141592653589793, -1.9198621771937625, -3.141592653589793]
      upper: [3.141592653589793, 1.9198621771937625, 2.9670597283903604, 2.2689280275926285,
              3.141592653589793, 1.9198621771937625, 3.141592653589793]
      # rad/s: nominal axis speeds of the SIA20D data sheet (130, 130, 170, 130, 200, 200, 400 deg/s);
      # check them against your controller before sending trajectories to hardware.
      max_velocity: [2.2689280275926285, 2.2689280275926285, 2.9670597283903604, 2.2689280275926285,
                     3.490658503988659, 3.490658503988659, 6.981317007977318]
      # rad/s^2: OUR CHOICE, not Yaskawa's: the data sheet gives no accelerations. About 2 x
      # max_velocity per second, rounded down (every joint needs at least 0.5 s to full speed),
      # a conservative guess for trajectory timing. Check them against your controller (its
      # acceleration settings and the payload) before sending trajectories to hardware.
      max_acceleration: [4.5, 4.5, 5.9, 4.5, 6.9, 6.9, 13.9]
      # rad: start configuration of the paper's square trajectory (bench and demo); the paper shows
      # it only in a figure, so this one is ours: (0, 0, 0, 90, 0, 45, 0) deg, elbow bent, tool
      # plate at (0.547, 0, 0.773) m, pointing forward and 45 deg down.
      home: [0.0, 0.0, 0.0, 1.5707963267948966, 0.0, 0.7853981633974483, 0.0]
      # Optional tool (TCP) in the flange frame: translation [m] and fixed-axis roll, pitch,
      # yaw [rad] as in URDF. Without them the tool frame is the flange, as in the paper.
      # tool_xyz: [0.0, 0.0, 0.15]
      # tool_rpy: [0.0, 0.0, 0.0]
    pso:
      preset: default                        # "default" (ours) or "paper" (the text read literally)
      # Any PsoParams field overrides the preset, e.g.:
      # swarm_size: 80
      # desired_error: 0.1
