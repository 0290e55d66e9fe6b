format: 1
name: roll_forward
description: translates forward (+x in base_link) on the rolling model. rrrobot optimize --objective translate
  1 0, 3 harmonics, seed 2, population 16 x 60 generations
period: 0.8
ramp_time: 0.8
fourier:
  mean: [0.0, 3.141592653589793]
  turns: [-1, -1]
  leg1:
    cos: []
    sin: []
  leg2:
    cos: []
    sin: []
performance:
  velocity: [0.0002512577643224791, 6.092459682966848e-06]
  yaw_rate: -3.8057753599015274e-08
  objective: translate 1 0
  peak_friction_ratio: 0.015038548255855301
  peak_torque: 0.24230544066756182
  peak_leg_speed: 7.931797627522403
  min_leg_clearance: 0.10177798614408852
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
