# The scan's loops closed on real sensors instead of the true state: a MEMS-grade rate
# gyro per axis (white noise, a bias that walks, 100 Hz bandwidth, one period late) and
# a 16-bit encoder. No disturbance, so the line-of-sight jitter is what the sensors put
# in. The report compares what the sensors read with the truth (the plant's
# joint_states) and gives the jitter's spectrum.
/**/stack:
  ros__parameters:
    description: "Sensors: the scan's loops on a MEMS gyro and a 16-bit encoder; the jitter they cause"
    duration: 20.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, stability_monitor, recorder]
/**/plant:
  ros__parameters:
    initial_velocity: [6.283185307179586, 0.0, 0.0]
    sensors:
      enabled: true
      noise_density: [1.7e-4, 1.7e-4, 1.7e-4]   # rad/s/sqrt(Hz): 0.01 deg/s/sqrt(Hz)
      bias: [0.0, 5.0e-4, -5.0e-4]              # rad/s (0.1 deg/s)
      bias_walk: [1.0e-5, 1.0e-5, 1.0e-5]       # rad/s/sqrt(s)
      bandwidth_hz: [100.0, 100.0, 100.0]
      delay_periods: 1
      counts_per_rev: [65536.0, 65536.0, 65536.0]   # 16 bits: 96 urad per count
      seed: 21
/**/azimuth_controller:
  ros__parameters:
    law: rate_pi
    rate_setpoint: 6.283185307179586   # 1 Hz scan (rad/s)
    kp: 10.0
    ki: 10.0
/**/pitch_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 20.0, kd: 6.0, ki: 5.0}
/**/roll_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 8.0, kd: 1.0, ki: 2.0}
