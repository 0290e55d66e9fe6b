format: 1
name: roll_backward
description: translates backward (-x); roll_forward turned half round (legs swapped, phi -> pi - phi);
  measured, not copied
period: 0.725
ramp_time: 0.725
fourier:
  mean: [0.01615650228939458, 3.188497378623934]
  turns: [1, 1]
  leg1:
    cos: [-0.028240165928112737, -0.009332122000474008]
    sin: [0.035419043452899035, 0.006578179957188429]
  leg2:
    cos: [0.1106135674294697, 0.039397985482134384]
    sin: [0.02163971354655958, -0.028769301735214803]
performance:
  velocity: [-0.0002828988263427371, -6.388303807969253e-06]
  yaw_rate: -4.4085212749389546e-05
  objective: translate -1 0
  peak_friction_ratio: 0.022662669514524877
  peak_torque: 1.0
  peak_leg_speed: 9.982103284406321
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
