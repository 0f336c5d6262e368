"""QoS profiles of the stack, named for their use (the one place they are defined).

State and commands are reliable and transient-local: a node that starts late, or a
controller restarted mid-run, receives the newest state at once and answers it, so
a lockstep loop neither deadlocks on start-up order nor waits on a republish (which
would put duplicate states in the bag).

The writers keep the last 400 samples (0.4 s at 1 kHz): a reliable KEEP_LAST writer
drops a sample that a slow reader has not acknowledged once its history is full, so
with depth 1 a recorder or test reader that falls briefly behind loses messages. With
100 samples, a recorder lost 99 states in a row in one suite run: the virtual machines
here stall one core for 100 ms and more at times (the realtime benchmark's floor).
The answering readers keep depth 1 and settle briefly on their first state (see
:mod:`irst_ros.ros.settle`), so a late joiner answers only the newest of the history
it is sent.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE_HISTORY = 400
"""Samples a state or command writer keeps for readers that have not acknowledged: Fast
DDS's default 400 samples per instance of a KEEP_ALL reader, so the history a late
joiner is sent cannot overflow it."""

STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_HISTORY,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``joint_states`` publisher: late joiners receive the recent states."""

STATE_SUBSCRIPTION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Readers of ``joint_states`` that answer it (controllers, disturbance): the newest."""

COMMAND = STATE
"""``torque_cmd``, ``disturbance`` and the monitor's publishers: one answer per state."""

COMMAND_SUBSCRIPTION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                  reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The plant's readers of its inputs; depth > 1 so duplicates can be counted."""

TUNING = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
"""``<axis>/tune/<gain>``: a gain request is an event, not a state."""

CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
"""``/clock``: reliable so every lockstep tick arrives; best-effort readers match it."""

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""``/diagnostics``."""

STATE_RECORDING = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Readers that must see every state (recorder, tests, the monitor's observer): the
DDS layer queues without bound while Python catches up, so nothing is overwritten."""
