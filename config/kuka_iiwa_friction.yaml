# Overrides for kuka_iiwa.yaml: the same scenario with static friction in the drives,
# adapted by the controller (docs/urdf_arms.md, "Static friction").  Use after the base
# file:  demo --config config/kuka_iiwa.yaml config/kuka_iiwa_friction.yaml
# (or a second --params-file for the nodes; `bound` and `tune` take both files too).
regulator:
  ros__parameters:
    # The Fs box [N m], one value for all 7 joints: phi gains the entries Fs1..Fs7 after
    # the 12 gravity parameters, and the bound a friction part of friction_upper per joint.
    friction_initial: [0.0]         # [N m] the estimates start at no friction
    friction_lower: [0.0]           # [N m]
    friction_upper: [3.0]           # [N m] above every joint's coulomb_friction below
    # Gamma0: [kg s^2] for the 12 mass moments (as the base file), then [N m] for Fs1..Fs7.
    gamma_dynamic: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0,
                    10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
sim:
  ros__parameters:
    # [N m] per joint, inside the controller's Fs box; a joint sticks while the torque
    # beyond gravity is within it (docs/design.md, "Static friction and the dead band").
    coulomb_friction: [2.0, 2.0, 1.5, 1.5, 0.5, 0.5, 0.2]
    friction_model: stiction
