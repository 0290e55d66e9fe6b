format: 1
name: turn_right
description: turns in place clockwise; turn_left with the legs swapped; measured, not copied
period: 2.23
ramp_time: 1.0
fourier:
  mean: [1.3760041577934716, -1.2988326235112018]
  turns: [-1, 1]
  leg1:
    cos: [-0.12969116757786286, -0.21190471627878224]
    sin: [0.027872234743056667, 0.15973170281178134]
  leg2:
    cos: [0.467978841122912, 0.01784124243948526]
    sin: [-0.217717344381955, -0.07938491164593475]
performance:
  velocity: [7.452206718915498e-07, -1.211128395357464e-07]
  yaw_rate: -0.002202661035403838
  objective: turn -1
  peak_friction_ratio: 0.021316605711608084
  peak_torque: 0.20925903968545176
  peak_leg_speed: 4.655436318978316
  min_leg_clearance: 0.10108770488448889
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
