"""QoS profiles of the stack, named for their use (the one place they are defined).

State and commands are reliable and transient-local with depth 1: a node that
starts late, or a controller restarted mid-run, receives the newest state at once
and answers it, so a lockstep loop neither deadlocks on start-up order nor waits
on a republish (which would put duplicate states in the bag).
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``joint_states`` publisher: the newest state reaches late joiners."""

STATE_SUBSCRIPTION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Readers of ``joint_states`` that answer it (controllers, disturbance)."""

COMMAND = STATE
"""``torque_cmd`` and ``disturbance`` publishers: one answer per state."""

COMMAND_SUBSCRIPTION = STATE_SUBSCRIPTION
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
