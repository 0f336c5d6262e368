# Stick-slip: a slow azimuth scan (0.01 rad/s, 0.57 deg/s) through bearing friction.
# Coulomb friction with a Stribeck breakaway on every axis; the scan's rate PI loop.
# Below the Stribeck velocity the azimuth sticks, the integrator winds up the torque
# past the breakaway, the axis lurches and sticks again: the rate hunts around its
# setpoint instead of tracking it (the same loop tracks 0.05 rad/s smoothly).
# Pitch and roll, held at 0, stay stuck there. The report gives the stuck share, the
# stick-slip frequency, the friction torques and the rate tracking error.
/**/stack:
  ros__parameters:
    description: "Friction: azimuth scanned at 0.01 rad/s through Coulomb + Stribeck friction; stick-slip"
    duration: 20.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, stability_monitor, recorder]
/**/plant:
  ros__parameters:
    friction:
      coulomb: [0.3, 0.2, 0.05]            # N*m
      static: [0.5, 0.3, 0.08]             # N*m: breakaway
      stribeck_velocity: [0.01, 0.01, 0.01]  # rad/s
/**/azimuth_controller:
  ros__parameters:
    law: rate_pi
    rate_setpoint: 0.01                # rad/s: a slow scan, at the Stribeck velocity
    kp: 10.0                           # N*m*s/rad
    ki: 10.0                           # N*m/rad
/**/pitch_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 20.0, kd: 6.0, ki: 5.0}
/**/roll_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 8.0, kd: 1.0, ki: 2.0}
