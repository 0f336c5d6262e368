# Frequency response: the scan's loops at 1 Hz of azimuth scan, a small logarithmic
# chirp injected at pitch's torque input (0.3-40 Hz over 30 s, 3 s of record either side), nothing else. The
# injection is small enough that no motor saturates: the linear regime, where the
# measured response must overlay the prediction (irst analyze --frf). Sweep another
# axis with irst up frf --sweep-axis roll (or the launch argument sweep_axis:=roll).
/**/stack:
  ros__parameters:
    description: "Frequency response: a log chirp at pitch's torque input, scan loops at 1 Hz"
    duration: 36.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, disturbance, stability_monitor, recorder]
/**/plant:
  ros__parameters:
    initial_velocity: [6.283185307179586, 0.0, 0.0]   # start at the scan rate
/**/azimuth_controller:
  ros__parameters:
    law: rate_pi
    rate_setpoint: 6.283185307179586
    kp: 10.0
    ki: 10.0
/**/pitch_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 20.0, kd: 6.0, ki: 5.0}
/**/roll_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 8.0, kd: 1.0, ki: 2.0}
/**/disturbance:
  ros__parameters:
    pitch:
      log_chirp: {enabled: true, amplitude: 0.05, frequency_hz: 0.3, frequency_end_hz: 40.0, start: 3.0, duration: 30.0}
