# Gimbal, model and loop settings shared by every node of the stack (DESIGN §2, §4).
# The one source of truth for the defaults: nodes declare their parameters from
# this file, and a scenario file passed after it overrides what it names.
/**:
  ros__parameters:
    gimbal:
      # Principal inertias (kg*m^2).
      I3A: 2.0
      I1B: 0.40
      I2B: 0.50
      I3B: 0.45
      I1C: 0.10
      I2C: 0.30
      I3C: 0.30
      # Viscous damping (N*m*s/rad) and bearing stiffness (N*m/rad).
      c1: 0.5
      c2: 0.4
      c3: 0.1
      k2: 5.0
      k3: 2.0
    model: paper            # paper | exact (body C's axes turn with q3)
    mode: lockstep          # lockstep | realtime
    rate_hz: 1000.0         # control and publish rate (Hz)
    torque_limit: 20.0      # motor torque limit of each axis (N*m)

/**/plant:
  ros__parameters:
    substeps: 4             # RK4 steps per control period
    initial_position: [0.0, 0.0, 0.0]   # q1, q2, q3 (rad)
    initial_velocity: [0.0, 0.0, 0.0]   # q1', q2', q3' (rad/s)
    max_input_magnitude: 1000.0         # |input| above this (N*m) is refused as garbage
    stop_after: 0.0         # simulated seconds after which the plant exits (0: never)
    lockstep:
      wait_for: [azimuth/torque_cmd, pitch/torque_cmd, roll/torque_cmd,
                 azimuth/disturbance, pitch/disturbance, roll/disturbance]
      warn_after: 1.0       # wall seconds waiting for an input before it is reported
