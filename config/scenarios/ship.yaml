# The IRST on a ship: the hull rolls 5 deg at 0.1 Hz, pitches 2 deg at 0.14 Hz and
# yaws 1 deg at 0.08 Hz, with a seeded sea on top (Pierson-Moskowitz shaped, peak
# 0.1 Hz). The azimuth scans at 1 Hz in inertial space and pitch and roll hold their
# inertial angles at 0: the laws read inertial/joint_states (what rate gyros on the
# axes and an attitude reference give), so the loops hold the line of sight against
# the hull's motion. The report gives the LOS error in inertial space and the
# isolation: the LOS's motion over what it would be with pitch and roll locked to the
# hull, against frequency.
/**/stack:
  ros__parameters:
    description: "Ship: the scan on a rolling, pitching, yawing hull; LOS held in inertial space"
    duration: 60.0
    nodes: [plant, azimuth_controller, pitch_controller, roll_controller, stability_monitor, recorder]
/**/plant:
  ros__parameters:
    base:
      amplitude: [0.0873, 0.0349, 0.0175]    # rad: 5, 2 and 1 deg of roll, pitch, yaw
      frequency_hz: [0.1, 0.14, 0.08]
      phase: [0.0, 1.0, 2.0]
      sea_rms: [0.02, 0.01, 0.005]           # rad
      sea_peak_hz: [0.1, 0.12, 0.1]
      sea_seed: 5
/**/azimuth_controller:
  ros__parameters:
    law: rate_pi
    rate_setpoint: 6.283185307179586   # 1 Hz scan in inertial space (rad/s)
    kp: 10.0
    ki: 10.0
# Stabilization loops of about 10 Hz (the scan's are about 1.5 Hz): the hull's tilt
# reaches the elevation and roll loops at the scan rate, 1 Hz, where the scan's own
# gains would leave about a quarter of it.
/**/pitch_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 3200.0, kd: 70.0, ki: 2000.0}
/**/roll_controller:
  ros__parameters: {law: position_pd, setpoint: 0.0, kp: 400.0, kd: 9.0, ki: 300.0}
