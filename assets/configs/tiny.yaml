# A small configuration for fast tests: 4 goal bins, 4 contact points, short GA searches.
# Every key is required; `pushlab check-config FILE` validates a file.

state:                      # paper section 4.1, Fig. 3
  n_theta: 4
  n_sectors: 16             # sectors of the detection circle, 22.5 deg each
  detection_range: 72       # units
  measured_from: outline    # outline (our reading) | center (the literal reading)
  walls_are_obstacles: true
  outline_spacing: 4        # units between points sampled along obstacle and wall outlines

actions:                    # paper Fig. 4: 12 contact points x 1 beta x 2 forces = 24 pushes
  contact_fractions: [0.0]
  betas_deg: [0]            # force direction off the inward normal
  forces: [30, 60]          # F_low, F_high
  exclusion: location       # location | exact

learning:                   # paper sections 4.1 (eq. 1) and 6.1
  algorithm: sequential     # sequential | single | team
  epsilon: 0.9              # learning rate of eq. 1
  mu: 0.8                   # discount rate of eq. 1
  tau0: 0.99                # initial Boltzmann temperature
  tau_decay: 0.999          # per step
  tau_min: 0.02             # floor (our reading)
  tau_on_load: restart      # a round that starts from a knowledge base starts at tau0 (the paper); restore: at the saved tau
  sequential_tables: conditioned  # Q_i(s, a_1 .. a_i) as eq. 1 writes it; own: Q_i(s, a_i) as the listing declares it (docs/paper.md)
  sequential_next_max: joint      # eq. 1's max over s' runs over all entries; along_sequence: along the predecessors' greedy choices

ga:                         # paper sections 4.2 (eqs. 3-5) and 6.1
  population: 10            # p, the sweep individual included
  crossover_fraction: 0.2   # eta
  mutation_rate: 0.5        # m (the paper's "M = 0.5")
  sweep_fitness: 10         # C
  weights: [0.4, 0.3, 0.05, 0.1, 0.15]   # k1 .. k5 of eq. 5
  fitness_threshold: 0.9
  max_generations: 5
  beta_max_deg: 30
  force_min: 30
  force_max: 60
  torque_floor: 0.05        # torque fraction of n F_max R below which 1/|G| scores 1

arbitration:                # paper section 4.3, Fig. 5
  rl_probability: 0.7

# The floor is quasi-static (docs/simulation.md): a body keeps floor_retention of its velocity from one frame
# to the next, and its mass is drag * dt / (1 - floor_retention), so under a net force F it moves
# at F / drag from the first frame on, whatever dt is. `pushlab bench` runs the checks of the
# floor and the controller (physics_checks, docs/simulation.md) on nine standard pushes (straight
# and +-20 degrees, F_low + F_high both ways round and F_high + F_high); every worst case is
# within its aim: a push from rest moves the box >= 0.9 x as far as one that goes on (1.001: a
# push from rest loses no frame), within 5 % of as far as at dt = 1/240 (0.08 %), the robots
# push with the desired force within 5 % along (0.03 %) and across the push (1.6 %), with the
# nominal torque within 5 % (3.5 %). `python bench/calibrate_floor.py` measures every period:
# 15 frames of 1/60 s are the fewest that pass (the torque binding); 18 frames (0.3 s) are kept.
# box_drag = T / 0.15 for the push period T: two robots at F_high move the box 6 units a step, and
# untrained rounds on paper-8b take about as many steps as the paper's (about 1,500; measured
# 1,470 mean over 16 rounds, on the physics before issue 26). The box moves as far per step whatever T is.
physics:                    # the simulated floor (docs/simulation.md); units, seconds
  dt: 0.0166667             # 60 frames per second
  frames_per_step: 18       # push period of one decision step: 0.3 s (see above)
  iterations: 12            # the force servo of a robot placed at rest saturates within the first frame
  floor_retention: 0.0      # quasi-static: no velocity carried from one frame to the next
  box_drag: 2.0             # T / 0.15: two robots at F_high move the box 20 units/s
  box_friction_force: 80    # one robot's F_high (60) cannot slide the box; two can
  box_friction_torque: 2800
  block_drag: 0.25          # about the box's per unit of floor area
  block_friction_force: 15
  block_friction_torque: 300
  rail_gap: 12              # a rail keeps the box a robot's width off the walls
  robot_drag: 0.05          # the robots' own drag costs about 1 % of a push from rest (the force loop takes it up)
  robot_max_force: 400
  robot_max_speed: 120       # 2 units a frame: a robot that loses the box for a frame lands at most that far in it
  robot_turn_rate: 15.0     # rad/s
  max_obstacles: 40
  max_obstacle_size: 150

control:                    # hybrid force/position control (paper section 5), executed by pymunk constraints
  position_bandwidth: 15.0  # rad/s
  force_gain: 0.8           # the force loop takes 0.8 of the last period's error into the command
  lateral_ratio: 0.0        # no hold across the push against the floor: it would carry the box's load (docs/simulation.md)
  rls_forgetting: 0.995
  clearance: 15             # robots travel this far around the box to a new contact point
  contact_tolerance: 3
  lost_contact: 20
  turn_gain: 10.0
  sweep_margin: 80          # beyond the detection range (72): a swept block leaves the state

rounds:
  step_cap: 5000
  approach: placed          # placed: robots are put at their contact points (fast); driven: they drive there around the box
  approach_max_frames: 300  # robots get 5 s to reach their contact points
  sweep_max_frames: 1200
  message_log: 500
