# Paper figures 2 and 3: the open-loop response of pitch and roll to a constant
# azimuth torque M_A = 10 N*m, no viscous friction and no bearing stiffness, from
# q2(0) = 0, 10 and 30 degrees. From q2(0) = 0 pitch and roll stay at zero whatever
# the azimuth does; the larger q2(0), the larger the fluctuation of q2 and q3.
/**/stack:
  ros__parameters:
    description: "Paper figs 2-3: M_A = 10 N*m open loop, no damping or stiffness, q2(0) = 0, 10, 30 deg"
    duration: 10.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, stability_monitor, recorder]
    run_q2_deg: [0.0, 10.0, 30.0]
/**:
  ros__parameters:
    gimbal: {c1: 0.0, c2: 0.0, c3: 0.0, k2: 0.0, k3: 0.0}
/**/azimuth_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.0, feedforward: 10.0}   # M_A = 10 N*m
/**/pitch_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.0}                      # M_B = 0
/**/roll_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.0}                      # M_C = 0
