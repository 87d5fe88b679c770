# Overrides for paper_two_link.yaml: an unknown tool. The controller believes the
# lengths are [1.80, 0.81] m, but the tool makes the second link 20% longer
# (0.972 m); the phi_J box [0.05, 1.0] m still contains it.  gamma_kinematic
# (Gamma1 [m/N], in the base file) sets how fast the length estimate moves.
regulator:
  ros__parameters:
    phi_j_initial: [1.8, 0.81]      # [m]
sim:
  ros__parameters:
    link_lengths: [1.8, 0.972]      # [m]
