# Step responses: the scan's loops, azimuth already at the 1 Hz scan rate, pitch and
# roll commanded from 0 to 10 and 5 mrad at t = 0, no disturbance. The report gives
# each loop's rise time, overshoot, settling time and steady-state error.
/**/stack:
  ros__parameters:
    description: "Step: pitch 0 -> 10 mrad, roll 0 -> 5 mrad at 1 Hz of scan; rise, overshoot, settling"
    duration: 15.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, stability_monitor, recorder]
/**/plant:
  ros__parameters:
    initial_velocity: [6.283185307179586, 0.0, 0.0]
/**/azimuth_controller:
  ros__parameters:
    law: rate_pi
    rate_setpoint: 6.283185307179586
    kp: 10.0
    ki: 10.0
/**/pitch_controller:
  ros__parameters: {law: position_pd, setpoint: 0.01, kp: 20.0, kd: 6.0, ki: 5.0}
/**/roll_controller:
  ros__parameters: {law: position_pd, setpoint: 0.005, kp: 8.0, kd: 1.0, ki: 2.0}
