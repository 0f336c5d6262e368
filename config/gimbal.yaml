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
    answer_readers: 1       # controllers, disturbance: hold answers until this many readers match (the plan counts them)
    # Controller defaults for any axis (open loop); scenario files give per-axis laws
    # in sections /**/<axis>_controller. They sit here because rcl has no partial
    # wildcard such as /**/*_controller; nodes that do not declare them ignore them.
    axis: ''                # set per node below, or with -p axis:=pitch
    law: velocity_feedback  # velocity_feedback | rate_pi | position_pd
    state_topic: joint_states   # what the law reads: joint_states | measured/joint_states | inertial/joint_states
    k_v: 0.0                # eq 30 gain, torque = k_v * q' (N*m*s/rad)
    kp: 0.0
    ki: 0.0
    kd: 0.0
    setpoint: 0.0           # position_pd angle (rad)
    rate_setpoint: 0.0      # rate_pi rate (rad/s)
    feedforward: 0.0        # constant torque added to the law (N*m)
    tuning_enabled: true    # accept <axis>/tune/<gain> topics
    allow_unstable: false   # refuse gains whose predicted closed loop is unstable
    min_phase_margin_deg: 0.0   # gate floor on every axis' sampled loop (deg; 0 is off)
    min_gain_margin_db: 0.0     # gate floor, in magnitude (dB; 0 is off)
    operating_point:
      time_constant: 2.0    # s: lag of the operating point the monitor and gate use
    on_law_error: stop      # the law raised: stop (the node ends) | skip (the axis goes unanswered; the plan's choice in realtime)
    hardware:               # the plant's linear hardware in the monitor's and gate's loops (the plan sets it)
      motor_bandwidth_hz: [0.0, 0.0, 0.0]   # Hz
      gyro_bandwidth_hz: [0.0, 0.0, 0.0]    # Hz
      gyro_delay_periods: 0

/**/plant:
  ros__parameters:
    substeps: 4             # RK4 steps per control period
    initial_position: [0.0, 0.0, 0.0]   # q1, q2, q3 (rad)
    initial_velocity: [0.0, 0.0, 0.0]   # q1', q2', q3' (rad/s)
    max_input_magnitude: 1000.0         # |input| above this (N*m) is refused as garbage
    stop_after: 0.0         # simulated seconds after which the plant exits (0: never)
    start_paused: false     # hold state 0 until ~/set_paused false (or ~/step)
    step_count: 1           # control periods one ~/step call advances while paused
    lockstep:
      wait_for: [azimuth/torque_cmd, pitch/torque_cmd, roll/torque_cmd, disturbance]
      warn_after: 1.0       # wall seconds waiting for an input before it is reported
      retransmit_after: 0.25  # wall s waiting for an answer before the state is sent again
      min_subscribers: 0    # hold state 0 until this many joint_states readers match
      min_law_subscribers: 0  # and this many readers of what the laws read (sensors or a moving base)
      min_output_subscribers: 0  # and this many readers of each other stream (current, friction, base)
      start_delay: 0.5      # wall s after they match, so each reader has matched back too
      wait_ready: ['']      # topics that must say ready before state 0 (the plan: recorder/ready)
    friction:               # bearing and seal friction beyond the viscous c (all 0: none)
      coulomb: [0.0, 0.0, 0.0]            # sliding friction per axis (N*m, >= 0)
      static: [0.0, 0.0, 0.0]             # breakaway torque (N*m, >= coulomb)
      stribeck_velocity: [0.01, 0.01, 0.01]  # rate over which static falls to Coulomb (rad/s, > 0)
    sensors:                # what the loop closes on (enabled: false is the true state)
      enabled: false
      noise_density: [0.0, 0.0, 0.0]      # gyro white noise, sqrt of one-sided PSD (rad/s/sqrt(Hz))
      bias: [0.0, 0.0, 0.0]               # gyro bias at the start (rad/s)
      bias_walk: [0.0, 0.0, 0.0]          # gyro rate random walk (rad/s/sqrt(s))
      bandwidth_hz: [0.0, 0.0, 0.0]       # gyro first-order bandwidth (Hz; 0: no lag; < rate_hz / 2)
      delay_periods: 0                    # gyro delay in whole control periods
      counts_per_rev: [0.0, 0.0, 0.0]     # encoder counts per revolution (0: exact angle)
      seed: 0                             # noise seed (axis i uses seed + i)
    faults:                 # scheduled faults, one entry per fault in each array ([''] : none)
      kind: ['']                          # dropout | gyro_bias | torque_limit (irst_ros.core.faults)
      axis: ['']                          # azimuth | pitch | roll
      start: [0.0]                        # s (simulated)
      end: [0.0]                          # s (.inf: to the end)
      value: [0.0]                        # gyro_bias rad/s; torque_limit N*m; dropout unused
    motor:                  # amplifier and motor (current_limit and bandwidth_hz 0: the torque as commanded)
      torque_constant: [1.0, 1.0, 1.0]    # N*m/A (> 0)
      current_limit: [0.0, 0.0, 0.0]      # A (0: none)
      bandwidth_hz: [0.0, 0.0, 0.0]       # current loop, first order (Hz; 0: the current follows at once)
    base:                   # the vehicle under the gimbal turns (all amplitudes 0: a fixed base)
      amplitude: [0.0, 0.0, 0.0]          # sine angle of base roll, pitch, yaw (rad)
      frequency_hz: [0.1, 0.1, 0.1]       # of each sine (Hz, > 0)
      phase: [0.0, 0.0, 0.0]              # of each sine (rad)
      sea_rms: [0.0, 0.0, 0.0]            # RMS angle of the seeded sea motion per axis (rad)
      sea_peak_hz: [0.1, 0.1, 0.1]        # its spectrum's peak (Hz, > 0)
      sea_seed: 0
    safety:
      command_timeout: 0.25 # realtime: s without a torque_cmd (once heard) before the safe torque
      torque: brake         # zero (motors off) | brake (-brake_gain * rate)
      brake_gain: 2.0       # N*m*s/rad
      max_rate: 100.0       # rad/s: any rate above latches a safety stop (0: never)

/**/azimuth_controller:
  ros__parameters:
    axis: azimuth
/**/pitch_controller:
  ros__parameters:
    axis: pitch
/**/roll_controller:
  ros__parameters:
    axis: roll

/**/stability_monitor:
  ros__parameters:
    observe:
      window: 10.0          # simulated s of history for the observed rates
    recompute:
      every: 100            # states between recomputations at a steady point
    margins:
      period: 0.1           # simulated s between margin updates while only the operating point moves
    controlled_axes: [azimuth, pitch, roll]   # the others are taken as open loop
    answer_every_state: false   # true when the plant waits for the monitor (lockstep)

/**/recorder:
  ros__parameters:
    output: ''              # bag directory to create (irst up sets it per run)
    topics: ['']            # empty: every topic
    regex: ''
    exclude: ''
    expected_topics: ['']   # 'name=pkg/msg/Type' to subscribe before publishers exist
    compression: zstd       # zstd | lz4 | none (MCAP chunk compression)
    max_bag_size: 0         # bytes; 0 never splits
    max_bag_duration: 0.0   # s; 0 never splits
    log_time: clock         # clock (node clock; /clock under use_sim_time) | state (newest joint_states stamp)
    frames_hz: 50.0         # simulated Hz of the /tf frames written from the states (0: none)

/**/replay:
  ros__parameters:
    bag: ''                 # bag directory to replay
    rate: 1.0               # speed factor
    loop: false
    start_offset: 0.0       # s of bag time to skip
    duration: 0.0           # s of bag time to play; 0 plays to the end
    topics: ['']            # empty: every topic
    remap: ['']             # 'from:=to' entries
    publish_clock: true     # /clock follows the bag (a recorded /clock is not replayed)
    wait_for_subscribers: 0 # start once every replayed topic has this many readers
    start_delay: 0.5        # wall s after they match, so each reader has matched back too

/**/disturbance:
  ros__parameters:
    enabled: true
    azimuth:
      scale: 1.0
      constant: {enabled: false, value: 0.0}
      step: {enabled: false, amplitude: 0.0, start: 0.0}
      sine: {enabled: false, amplitude: 0.0, frequency_hz: 1.0, phase: 0.0, start: 0.0}
      chirp: {enabled: false, amplitude: 0.0, frequency_hz: 1.0, frequency_end_hz: 10.0, start: 0.0, duration: 10.0}
      log_chirp: {enabled: false, amplitude: 0.0, frequency_hz: 0.1, frequency_end_hz: 50.0, start: 0.0, duration: 60.0}
      stepped: {enabled: false, amplitude: 0.0, frequency_hz: 0.1, frequency_end_hz: 50.0, points: 20, dwell: 2.0, start: 0.0}
      noise: {enabled: false, std: 0.0, bandwidth_hz: 20.0, seed: 1}
      pulse: {enabled: false, amplitude: 0.0, period: 1.0, width: 0.01, start: 0.0}
    pitch:
      scale: 1.0
      constant: {enabled: false, value: 0.0}
      step: {enabled: false, amplitude: 0.0, start: 0.0}
      sine: {enabled: false, amplitude: 0.0, frequency_hz: 1.0, phase: 0.0, start: 0.0}
      chirp: {enabled: false, amplitude: 0.0, frequency_hz: 1.0, frequency_end_hz: 10.0, start: 0.0, duration: 10.0}
      log_chirp: {enabled: false, amplitude: 0.0, frequency_hz: 0.1, frequency_end_hz: 50.0, start: 0.0, duration: 60.0}
      stepped: {enabled: false, amplitude: 0.0, frequency_hz: 0.1, frequency_end_hz: 50.0, points: 20, dwell: 2.0, start: 0.0}
      noise: {enabled: false, std: 0.0, bandwidth_hz: 20.0, seed: 1}
      pulse: {enabled: false, amplitude: 0.0, period: 1.0, width: 0.01, start: 0.0}
    roll:
      scale: 1.0
      constant: {enabled: false, value: 0.0}
      step: {enabled: false, amplitude: 0.0, start: 0.0}
      sine: {enabled: false, amplitude: 0.0, frequency_hz: 1.0, phase: 0.0, start: 0.0}
      chirp: {enabled: false, amplitude: 0.0, frequency_hz: 1.0, frequency_end_hz: 10.0, start: 0.0, duration: 10.0}
      log_chirp: {enabled: false, amplitude: 0.0, frequency_hz: 0.1, frequency_end_hz: 50.0, start: 0.0, duration: 60.0}
      stepped: {enabled: false, amplitude: 0.0, frequency_hz: 0.1, frequency_end_hz: 50.0, points: 20, dwell: 2.0, start: 0.0}
      noise: {enabled: false, std: 0.0, bandwidth_hz: 20.0, seed: 1}
      pulse: {enabled: false, amplitude: 0.0, period: 1.0, width: 0.01, start: 0.0}

/**/viewer:
  ros__parameters:
    port: 8765              # Foxglove WebSocket port (0: any free port)
    host: 127.0.0.1         # listen address (0.0.0.0: every interface)
    exclude: ^/clock$       # topics not to bridge (regex); time goes by Foxglove's Time capability
    frames_hz: 50.0         # simulated Hz of the /tf frames made from the states (0: none)
