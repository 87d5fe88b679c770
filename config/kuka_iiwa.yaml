# The 7-joint KUKA LBR iiwa that ships with pybullet_data, under gravity, regulated to a
# 3-D point.  One file drives both nodes; run it with
#   demo --config config/kuka_iiwa.yaml --duration 10
# 'pybullet_data/...' paths are read inside the installed pybullet_data package.
# Units are SI (docs/parameters.md).  To tune, change first kp and kv (the torque bound
# must stay under effort_limits: `bound config/kuka_iiwa.yaml`), then epsilon and the
# Gammas (docs/urdf_arms.md).  The phi box of a urdf model comes from the mass scales
# and the phi_J box: phi_initial, phi_lower and phi_upper are refused here.
regulator:
  ros__parameters:
    joints: [lbr_iiwa_joint_1, lbr_iiwa_joint_2, lbr_iiwa_joint_3, lbr_iiwa_joint_4,
             lbr_iiwa_joint_5, lbr_iiwa_joint_6, lbr_iiwa_joint_7]
    model: urdf
    urdf_path: pybullet_data/kuka_iiwa/model.urdf
    base_link: lbr_iiwa_link_0
    tip_link: lbr_iiwa_link_7
    tool_offset: [0.0, 0.0, 0.1]    # [m] a 10 cm tool along the flange axis
    gravity: 9.81                   # [m/s^2] 12 base gravity parameters (2 per link, links 2-7)
    # phi_J, in this order (the controller logs the names at start-up): the joint-origin
    # offsets joint_3.y, joint_4.z, joint_5.y, joint_6.z, joint_7.y and the tool's z.
    # True values [0.2045, 0.2155, 0.1845, 0.2155, 0.081, 0.1] m; estimates start 20% long.
    kinematic_parameters: [default]
    phi_j_initial: [0.2454, 0.2586, 0.2214, 0.2586, 0.0972, 0.12]   # [m]
    phi_j_lower: [0.15, 0.16, 0.13, 0.16, 0.06, 0.07]   # [m] about 0.75x the truth
    phi_j_upper: [0.26, 0.27, 0.24, 0.27, 0.11, 0.13]   # [m] about 1.25x
    mass_scale_initial: 0.8         # link masses start 20% light (times the URDF's)
    mass_scale_lower: 0.7
    mass_scale_upper: 1.3
    # The point [m] the true arm reaches at q = [0.3, 0.7, 0, -1.2, 0, 0.7, 0].
    setpoint: [0.709, 0.219, 0.397]
    # Gains [N], chosen by simulation (docs/urdf_arms.md): kp sets the
    # kinematic part of the torque bound, which must stay under the URDF's 300 N m.
    kp: [60.0, 60.0, 60.0]
    # kv [N m]: kv_i dt / M_ii must stay well below 2, or the sampled damping chatters on
    # the light wrist joints (M_77 = 0.001 kg m^2).
    kv: [10.0, 10.0, 5.0, 5.0, 2.0, 2.0, 0.4]
    # [1/(m s)] fast gravity learning; (33) is not met (docs/urdf_arms.md)
    epsilon: 10.0
    gamma_dynamic: [50.0]           # [kg s^2] one value for all 12 phi entries (mass moments)
    gamma_kinematic: [0.01]         # [m/N]
    effort_limits: [300.0, 300.0, 300.0, 300.0, 300.0, 300.0, 300.0]   # [N m] the URDF's
sim:
  ros__parameters:
    urdf_path: pybullet_data/kuka_iiwa/model.urdf
    tip_link: lbr_iiwa_link_7
    tool_offset: [0.0, 0.0, 0.1]    # [m]
    gravity: 9.81                   # [m/s^2]
    initial_positions: [0.0, 0.3, 0.0, -0.6, 0.0, 0.4, 0.0]    # [rad]
    initial_velocities: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]    # [rad/s]
    coulomb_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]      # [N m]
    viscous_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]      # [N m s/rad]
    time_step: 0.001                # [s]
