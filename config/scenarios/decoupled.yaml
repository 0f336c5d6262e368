# The scan duty of scan.yaml with inertias meeting eq 23 (I1B = 0.65, so
# I3B + I3C = I1B + I1C): the pitch stiffness no longer depends on the scan rate
# (eq 21), so the pitch loop sees the same plant at rest and at 1 Hz.
/**/stack:
  ros__parameters:
    description: "Decoupled (eq 23, I1B = 0.65): the scan duty with pitch independent of the scan rate"
    duration: 20.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, disturbance, stability_monitor, recorder]
/**:
  ros__parameters:
    gimbal: {I1B: 0.65}     # eq 23: I3B + I3C = I1B + I1C = 0.75
/**/azimuth_controller:
  ros__parameters:
    law: rate_pi
    rate_setpoint: 6.283185307179586   # 1 Hz scan (rad/s)
    kp: 10.0                           # N*m*s/rad
    ki: 10.0                           # N*m/rad
/**/pitch_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 20.0, kd: 6.0, ki: 5.0}
/**/roll_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 8.0, kd: 1.0, ki: 2.0}
/**/disturbance:
  ros__parameters:
    azimuth:
      sine: {enabled: true, amplitude: 1.0, frequency_hz: 2.0}
      noise: {enabled: true, std: 0.3, bandwidth_hz: 20.0, seed: 11}
    pitch:
      sine: {enabled: true, amplitude: 0.5, frequency_hz: 1.5}
      noise: {enabled: true, std: 0.1, bandwidth_hz: 20.0, seed: 12}
    roll:
      sine: {enabled: true, amplitude: 0.2, frequency_hz: 3.0}
      noise: {enabled: true, std: 0.05, bandwidth_hz: 20.0, seed: 13}
