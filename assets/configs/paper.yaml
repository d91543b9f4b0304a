# PushLab's default configuration: the parameters of Wang & de Silva (2008), SPEC sections 2-6.
# Every key is required; `pushlab check-config FILE` validates a file.

state:                      # SPEC 2, paper Fig. 3
  n_theta: 8                # bins of the goal direction in the box frame (bin 0 centred on 0 deg)
  n_sectors: 16             # sectors of the detection circle, 22.5 deg each
  detection_range: 72       # units
  measured_from: outline    # outline (our reading) | center (the literal reading)
  walls_are_obstacles: true
  outline_spacing: 4        # units between points sampled along obstacle and wall outlines

actions:                    # SPEC 3, paper Fig. 4: 12 contact points x 1 beta x 2 forces = 24 pushes
  contact_fractions: [-0.6667, 0.0, 0.6667]   # on each side, as fractions of its half-length
  betas_deg: [0]            # force direction off the inward normal
  forces: [30, 60]          # F_low, F_high
  exclusion: location       # location | exact

learning:                   # SPEC 4, paper section 6.1
  algorithm: sequential     # sequential | single | team
  epsilon: 0.9              # learning rate of eq. 1
  mu: 0.8                   # discount rate of eq. 1
  tau0: 0.99                # initial Boltzmann temperature
  tau_decay: 0.999          # per step
  tau_min: 0.02             # floor (our reading)

ga:                         # SPEC 5, paper section 4.2
  population: 10            # p, the sweep individual included
  crossover_fraction: 0.2   # eta
  mutation_rate: 0.5        # m (the paper's "M = 0.5")
  sweep_fitness: 10         # C
  weights: [0.4, 0.3, 0.05, 0.1, 0.15]   # k1 .. k5 of eq. 5
  fitness_threshold: 0.9
  max_generations: 30
  beta_max_deg: 30
  force_min: 30
  force_max: 60
  torque_floor: 0.05        # torque fraction of n F_max R below which 1/|G| scores 1

arbitration:                # SPEC 6, paper section 4.3
  rl_probability: 0.7
