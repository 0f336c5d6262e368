# Case I (paper fig 4): velocity feedback (eq 30) with k = 1.0 c on every axis,
# started from a small pitch/roll offset:
# pitch and roll oscillate with constant amplitude (eigenvalues on the imaginary axis, lambda1 = 0).
# The gains are k_v = 1.0 x gimbal.c1, c2, c3 of config/gimbal.yaml; test_scenarios.py
# holds them to that relation.
/**/stack:
  ros__parameters:
    description: "Case I: k = 1.0 c; pitch and roll oscillate with constant amplitude (eigenvalues on the imaginary axis, lambda1 = 0)"
    duration: 20.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, stability_monitor, recorder]
    damping_ratio: 1.0       # k_v / c on every axis, checked by the tests
/**/plant:
  ros__parameters:
    initial_position: [0.0, 0.05, 0.03]
/**/azimuth_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.5}
/**/pitch_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.4}
/**/roll_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.1}
