# The 7-joint Franka Emika Panda that ships with pybullet_data, under gravity, regulated
# to a 3-D point.  One file drives both nodes; run it with
#   demo --config config/franka_panda.yaml --duration 20
# Written by `new_config pybullet_data/franka_panda/panda.urdf --tip panda_hand
# --tool 0 0 0.1`, then tuned by `tune config/franka_panda.yaml` (docs/urdf_arms.md,
# "The Franka Panda").  The fingers (0.2 kg below panda_hand) count as part of the hand,
# their joints held at 0.  Units are SI (docs/parameters.md).
regulator:
  ros__parameters:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    model: urdf
    urdf_path: pybullet_data/franka_panda/panda.urdf
    base_link: panda_link0
    tip_link: panda_hand
    tool_offset: [0.0, 0.0, 0.1]    # [m] the end-effector point in the panda_hand frame
    gravity: 9.81    # [m/s^2] 12 base gravity parameters
    # phi_J, in this order: panda_joint3.y, panda_joint4.x, panda_joint5.x, panda_joint5.y, panda_joint7.x, panda_joint8.z, tool.z.
    # The URDF's values [-0.316, 0.0825, -0.0825, 0.384, 0.088, 0.107, 0.1] m; the estimates start 20 % long.
    kinematic_parameters: [default]
    phi_j_initial: [-0.3792, 0.099, -0.099, 0.4608, 0.1056, 0.1284, 0.12]    # [m]
    phi_j_lower: [-0.395, 0.061875, -0.103125, 0.288, 0.066, 0.08025, 0.075]    # [m] 0.75x the URDF's
    phi_j_upper: [-0.237, 0.103125, -0.061875, 0.48, 0.11, 0.13375, 0.125]    # [m] 1.25x
    # Link masses, times the URDF's: the widest box of 1 +- (0.3, 0.2, 0.1, 0.05) whose gravity
    # bound takes at most 0.7 of every effort limit.
    mass_scale_initial: 0.95
    mass_scale_lower: 0.95
    mass_scale_upper: 1.05
    # Static friction Fs [N m], one value for all joints: [0.0] is off.  Give new_config
    # --friction FS for a box [0, FS] (docs/urdf_arms.md).
    friction_initial: [0.0]    # [N m]
    friction_lower: [0.0]    # [N m]
    friction_upper: [0.0]    # [N m]
    # The point [m] the URDF's arm reaches at q = [-0.813336, 1.00605, 0.0177567, -1.5, -0.108388, 1.32071, 0.764688] rad.
    setpoint: [0.296866, -0.335774, 0.0134944]
    # Gains from `tune config/franka_panda.yaml` at its defaults (100 trials on 64
    # plants; docs/urdf_arms.md, "The Franka Panda"), starting from new_config's
    # kp 1.98 N and critical kv.  kp [N] sets the kinematic part of the torque bound,
    # which joint 2's gravity part (77 N m of 87) leaves little room.
    kp: [4.53483, 2.44965, 1.43375]
    kv: [1.52382, 0.0888638, 0.0236666, 0.0397746, 0.14857, 1.45596, 1.49572]   # [N m]
    epsilon: 11.548                 # [1/(m s)]
    gamma_dynamic: [0.651344, 1011.05, 0.525544, 0.0038014, 449.498, 7.43241, 162.521,
                    3.17986, 7.79542, 0.73653, 0.282066, 23.163]    # [kg s^2]
    gamma_kinematic: [5.93956, 0.000869114, 0.0187522, 8.58327e-05, 7.74491e-08, 0.0147588,
                      6.0615e-06]   # [m/N]
    # [N m] the URDF's <limit effort>.  The a-priori bound is [17.6727, 84.5072, 52.2068, 46.8771, 8.65138, 8.03532, 6.0] N m.
    effort_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
sim:
  ros__parameters:
    urdf_path: pybullet_data/franka_panda/panda.urdf
    tip_link: panda_hand
    tool_offset: [0.0, 0.0, 0.1]    # [m]
    gravity: 9.81    # [m/s^2]
    initial_positions: [-0.539154, 1.21123, 0.295915, -1.38357, 0.154323, 1.04351, 0.933716]    # [rad] away from singular poses
    initial_velocities: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]    # [rad/s]
    # [N m] the URDF's <dynamics friction>: set your drives' static friction here.
    coulomb_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    viscous_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]    # [N m s/rad]
    time_step: 0.001    # [s]
