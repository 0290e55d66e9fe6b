format: 1
name: turn_left
description: turns in place counter-clockwise (seen from above). rrrobot optimize --objective turn +1,
  2 harmonics, seed 1, population 12 x 30 generations
period: 1.575
ramp_time: 1.0
fourier:
  mean: [-0.6627198133467438, 1.0408198920468394]
  turns: [1, -1]
  leg1:
    cos: [0.27111956709162643, -0.03383104728212741]
    sin: [-0.0882017569098314, -0.12072303951854002]
  leg2:
    cos: [-0.14253573043301593, -0.21764389410344923]
    sin: [-0.09966622239420764, 0.09410201758631864]
performance:
  velocity: [3.689309233300252e-06, -2.932651318863386e-06]
  yaw_rate: 0.002083716933570308
  objective: turn +1
  peak_friction_ratio: 0.023771239286279847
  peak_torque: 0.22140053420116926
  peak_leg_speed: 6.5402640273047545
  min_leg_clearance: 0.1017362569135356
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
