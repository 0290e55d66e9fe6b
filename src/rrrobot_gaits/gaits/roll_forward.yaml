format: 1
name: roll_forward
description: translates forward (+x in base_link) on the rolling model. rrrobot optimize --objective translate
  1 0, 2 harmonics, seed 1, population 12 x 30 generations
period: 0.725
ramp_time: 0.725
fourier:
  mean: [-0.046904725034141004, 3.1254361513003985]
  turns: [-1, -1]
  leg1:
    cos: [-0.1106135674294697, -0.039397985482134384]
    sin: [-0.02163971354655958, 0.028769301735214803]
  leg2:
    cos: [0.028240165928112737, 0.009332122000474008]
    sin: [-0.035419043452899035, -0.006578179957188429]
performance:
  velocity: [0.0002828988263427387, 6.388303807967657e-06]
  yaw_rate: -4.408521274991341e-05
  objective: translate 1 0
  peak_friction_ratio: 0.022662669514524874
  peak_torque: 1.0
  peak_leg_speed: 9.982103284406266
  min_leg_clearance: 0.10177782045610938
  parameters:
    model: rolling
    body_mass: 3.0
    leg_mass: 0.2
    leg_length: 0.1
    hip_offset: 0.2
    hull_radius: 0.0
    hull_mass: 1.0
    hull_com_depth: 0.0
    hull_inertia: []
    gravity: 9.81
    roll_damping: 1.0
    pitch_damping: 1.0
    yaw_damping: 1.0
    torque_limit: 1.0
    max_leg_speed: 10.0
    friction_coefficient: 0.5
    physics_rate: 1000.0
    publish_rate: 200.0
    kp: 20.0
    kd: 0.4
    feedforward_inertia: 0.002
