format: 1
name: roll_left
description: translates left (+y in base_link) on the rolling model. rrrobot optimize --objective translate
  0 1, 2 harmonics, seed 1, population 12 x 30 generations
period: 0.98
ramp_time: 1.0
fourier:
  mean: [1.5202210593896535, 1.5544092778269931]
  leg1:
    cos: [0.10767585254941237, -0.03383052891445254]
    sin: [1.4594026686650383, 0.004102076917843922]
  leg2:
    cos: [1.4440482672831432, -0.0024444585930069596]
    sin: [-0.08275011405317745, 0.009768009598048466]
performance:
  velocity: [2.1881549750679578e-06, 0.000522784785630856]
  yaw_rate: -2.9281277229373385e-05
  objective: translate 0 1
  peak_friction_ratio: 0.031194948442112905
  peak_torque: 0.5106925312740507
  peak_leg_speed: 9.990358568694193
  min_leg_clearance: 0.20649509495435958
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
