# Overrides for paper_two_link.yaml: the same scenario with static friction.
# Use after the base file: reference paper_two_link.yaml paper_two_link_friction.yaml
# (or a second --params-file for the nodes).  With friction, gamma_dynamic (Gamma0
# [N m], in the base file) is the adaptation gain that matters most (docs/verdict.md).
regulator:
  ros__parameters:
    phi_initial: [0.1, 0.04]        # [N m] 0.2 x the true friction [0.5, 0.2] N m
sim:
  ros__parameters:
    # [N m]; docs/design.md, "Static friction and the dead band": a few mm
    coulomb_friction: [0.5, 0.2]
    friction_model: stiction        # a joint sticks when |tau_i| <= Fs_i
