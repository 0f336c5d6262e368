# Case III (paper figs 6-7): velocity feedback (eq 30) with k = 1.5 c on every axis,
# started from a small pitch/roll offset:
# the motion grows at (k - c)/(2 I) per axis (a short run: it diverges).
# The gains are k_v = 1.5 x gimbal.c1, c2, c3 of config/gimbal.yaml; test_scenarios.py
# holds them to that relation.
/**/stack:
  ros__parameters:
    description: "Case III: k = 1.5 c; the motion grows at (k - c)/(2 I) per axis (a short run: it diverges)"
    duration: 10.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, stability_monitor, recorder]
    damping_ratio: 1.5       # k_v / c on every axis, checked by the tests
/**:
  ros__parameters:
    allow_unstable: true    # the point of case III: controllers would refuse these gains
/**/plant:
  ros__parameters:
    initial_position: [0.0, 0.01, 0.005]
/**/azimuth_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.75}
/**/pitch_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.6}
/**/roll_controller:
  ros__parameters: {law: velocity_feedback, k_v: 0.15}
