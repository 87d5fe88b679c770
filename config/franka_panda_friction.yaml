# Overrides for franka_panda.yaml: the same scenario with static friction in the drives,
# adapted by the controller (docs/urdf_arms.md, "The Franka Panda").  Use after the base
# file:  demo --config config/franka_panda.yaml config/franka_panda_friction.yaml --duration 12
regulator:
  ros__parameters:
    # The Fs box [N m] per joint: phi gains Fs1..Fs7 after the 12 gravity parameters.
    friction_initial: [0.0]         # [N m] the estimates start at no friction
    friction_lower: [0.0]           # [N m]
    friction_upper: [1.0, 1.0, 1.0, 1.0, 0.4, 0.4, 0.4]   # [N m] above coulomb_friction
    # Gains from `tune config/franka_panda.yaml panda_sign.yaml` at its defaults: friction
    # drawn in the Fs box with the 'sign' plant model, which the serial engine runs
    # (docs/tuning.md#what-a-urdf-search-costs); this file's plant sticks ('stiction').
    kp: [1.07678, 1.57426, 2.86813]                                   # [N]
    kv: [0.247043, 0.603901, 3.16204, 0.0892525, 0.51619, 0.164273, 0.521247]   # [N m]
    epsilon: 22.012                 # [1/(m s)]
    # Gamma0: [kg s^2] for the 12 mass moments, then [N m] for Fs1..Fs7.
    gamma_dynamic: [0.0169293, 38.6155, 2.61257, 855.016, 221.185, 15553.5, 0.467412,
                    0.849174, 7.15936, 0.0165225, 12.2555, 0.00545755,
                    0.653477, 77.1881, 476.89, 0.256367, 422.97, 2.23689, 33.3608]
    gamma_kinematic: [1.24777e-07, 1.38448e-07, 6.69977e-07, 1.97708e-09, 0.000158667,
                      1.32787e-07, 1.43452e-06]                       # [m/N]
sim:
  ros__parameters:
    coulomb_friction: [0.6, 0.6, 0.6, 0.6, 0.2, 0.2, 0.2]   # [N m] per joint
    friction_model: stiction        # a joint sticks while |tau_i - G_i| <= Fs_i
