# Case II (paper fig 5): velocity feedback (eq 30) with k = 0.5 c on every axis,
# started from a small pitch/roll offset:
# the motion decays at -(c - k)/(2 I) per axis.
# The gains are k_v = 0.5 x gimbal.c1, c2, c3 of config/gimbal.yaml; test_scenarios.py
# holds them to that relation.
/**/stack:
  ros__parameters:
    description: "Case II: k = 0.5 c; the motion decays at -(c - k)/(2 I) per axis"
    duration: 20.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, stability_monitor, recorder]
    damping_ratio: 0.5       # k_v / c on every axis, checked by the tests
/**/plant:
  ros__parameters:
    initial_position: [0.0, 0.05, 0.03]
/**/azimuth_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.25}
/**/pitch_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.2}
/**/roll_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.05}
