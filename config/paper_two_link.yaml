# Sec. V of Dixon (2007): horizontal two-link arm, friction-free plant.
# One file drives the reference simulation and both nodes (regulator, sim).
# Choices the paper leaves open are explained next to each value; see
# docs/design.md, "The Sec. V numbers", for why the lengths differ from the paper.
# Units are SI (docs/parameters.md has every parameter's unit and range).  To tune,
# change first kp (stiffness: faster settling, a larger torque bound), then kv
# (damping), then gamma_dynamic / gamma_kinematic (how fast the estimates move);
# `bound` shows what the torque bound allows and `tune` searches the gains
# (docs/tuning.md).  The boxes are what you know about the arm, not tuning knobs.
regulator:
  ros__parameters:
    joints: [joint1, joint2]
    model: two_link                 # eq. (50); phi_J = [L1, L2], phi = [Fs1, Fs2]
    gravity: 0.0                    # [m/s^2] horizontal arm: no gravity columns in Y
    # The paper's x_d [m].  With its own lengths (1.752, 0.842) x_d lies 7 mm outside
    # the workspace; with the plant lengths below it is reachable (reach 2.61 m).
    setpoint: [2.6, -0.08]
    kp: [120.0, 80.0]               # Sec. V gains; Kp [N], tune first
    kv: [1.0, 1.0]                  # Kv [N m], tune second
    epsilon: 0.005                  # [1/(m s)]
    # Adaptation gains, each > 0 (to hold an estimate, give it a box of one value).
    gamma_dynamic: [0.35, 0.025]    # Gamma0 [N m] per Fs entry
    gamma_kinematic: [0.015, 0.0015]  # Gamma1 (the paper's Gamma_1J) [m/N]
    # "Initial estimates 20% of the actual values" read as 0.2x the truth.
    # The true friction is 0 here, so 0.2x of it is 0.
    phi_initial: [0.0, 0.0]         # Fs1, Fs2 [N m]
    phi_lower: [0.0, 0.0]           # [N m]
    phi_upper: [1.0, 1.0]           # friction known to be below 1 N m
    phi_j_initial: [0.36, 0.162]    # 0.2 x [1.80, 0.81] m
    phi_j_lower: [0.1, 0.05]        # [m] boxes must contain the initial guess ...
    phi_j_upper: [2.0, 1.0]         # ... and the truth; reach 3.0 m > |x_d| = 2.601 m
    # The a-priori bound for these boxes and gains is [434.7, 146.2] N m (the
    # actual peak is [32.457, 9.546] N m): Property 11 is guaranteed but loose.
    effort_limits: [500.0, 200.0]
    allow_exceeding_limits: false
    sign_smoothing: 0.0             # [rad/s] exact sgn(qdot) in Y, as in eq. (6)

sim:
  ros__parameters:
    joints: [joint1, joint2]
    # Lengths [m] chosen so that x_d is inside the workspace and x(0) = [2.39, 0.86]
    # is close to the paper's [2.38, 0.84] (docs/design.md, "The Sec. V numbers").
    link_lengths: [1.80, 0.81]
    link_masses: [3.0, 1.5]         # [kg] not given in the paper (docs/design.md)
    effort_limits: [500.0, 200.0]   # [N m] the drives saturate here, as the controller assumes
    coulomb_friction: [0.0, 0.0]    # [N m] friction-free; see paper_two_link_friction.yaml
    viscous_friction: [0.0, 0.0]    # [N m s/rad]
    friction_model: sign
    friction_smoothing: 0.01        # [rad/s]
    gravity: 0.0                    # [m/s^2]
    initial_positions: [0.5, -0.5]  # q(0) = [28.65, -28.65] deg
    initial_velocities: [0.0, 0.0]  # [rad/s]
    time_step: 0.001                # [s] 1 kHz plant and controller
