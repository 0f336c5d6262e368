"""QoS profiles of the stack, named for their use (the one place they are defined).

``joint_states`` is reliable and volatile, as ROS tools expect of a stream: a default
``ros2 topic echo`` (or Foxglove, PlotJuggler) follows it live. Its writer keeps the
last :data:`STATE_HISTORY` samples: a reliable KEEP_LAST writer drops a sample that a
slow reader has not acknowledged once its history is full, so with a short history a
recorder or test reader that falls briefly behind loses messages. With 100 samples, a
recorder lost 99 states in a row in one suite run: the virtual machines here stall one
core for 100 ms and more at times (the realtime benchmark's floor). Being volatile, that
history is never replayed to a late joiner: a node that starts (or restarts) late gets
the state the lockstep plant waits on because the plant sends it again when its answer
is overdue (``lockstep.retransmit_after``); every reader drops a repeated stamp, and
a node answers a stamp at most once.

Answers (``torque_cmd``, ``disturbance``, ``stability/*``) are reliable and
transient-local: an answer that leaves before the plant's reader has matched a new
writer (discovery is per pair of endpoints) is still delivered. The plant's readers
also take volatile writers (:mod:`irst_ros.ros.any_durability`), so ``ros2 topic pub``
at its defaults reaches them.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE_HISTORY = 2000
"""Samples a state or answer writer keeps for readers that have not acknowledged them:
1.3 s of a 1.5 kHz composed loop. With 400 (0.27 s at that rate) a recorder beside a
CPU hog lost a state in one of three runs. A KEEP_ALL reader holds at most 400 unread
samples per instance (Fast DDS's default); the writer resends what it refused once the
reader has taken some, so only the writer's history bounds a slow reader's lag."""

STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_HISTORY,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
"""``joint_states`` publisher."""

STATE_SUBSCRIPTION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
"""Readers of ``joint_states`` that answer it (controllers, disturbance): the newest."""

COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_HISTORY,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``torque_cmd``, ``disturbance``, the monitor's publishers and the plant's ``friction``:
one sample per state."""

COMMAND_SUBSCRIPTION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                  reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The plant's readers of its inputs; depth > 1 so duplicates can be counted."""

TUNING = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
"""``<axis>/tune/<gain>``: a gain request is an event, not a state."""

CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_HISTORY,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
"""``/clock``: reliable so every lockstep tick arrives, with the states' history so a
reader that falls behind (``ros2 topic echo``) loses none; best-effort readers match it."""

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""``/diagnostics``."""

STATE_RECORDING = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
"""Readers that must see every state (recorder, tests, the monitor's observer): the
DDS layer queues without bound while Python catches up, so nothing is overwritten."""

ANSWER_RECORDING = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Readers that must see every answer (recorder, runner, tests): as STATE_RECORDING, and
sent what a writer they matched late still holds."""

STATUS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The monitor's ``stability/status`` and ``stability/laws``: the newest few, to every
reader that ever joins (a runner, a recorder or an echo started late), and no more
than a default ``ros2 topic echo`` holds."""

READY = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``recorder/ready``: said once, heard by a reader that comes later too."""

DESCRIPTION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``robot_description``: the newest, to every reader that ever joins (as
robot_state_publisher offers it)."""

VIEW = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_HISTORY,
                  reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.VOLATILE)
"""The Foxglove bridge's readers of streams: reliable, so a short stall loses nothing
(a best-effort reader lost 46 % of a lockstep run's messages on two loaded cores; a
100-deep one 32 % in a full suite run), but KEEP_LAST and volatile: the writers'
KEEP_LAST histories never wait for it, so a slow or stalled viewer cannot hold the
loop back; past their history it misses messages."""

FRAMES = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
"""``/tf`` as tf2's broadcaster offers it (what the recorder says of the frames it writes)."""
