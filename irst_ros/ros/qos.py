"""QoS profiles of the stack, named for their use (the one place they are defined).

Every stream at the loop's rate is reliable and volatile, as ROS tools expect of a
stream: ``joint_states`` (and what the sensors measure, the inertial view), the answers
(``torque_cmd``, ``disturbance``) and the plant's other per-step outputs (motor
``current``, ``friction``, the ``base`` motion). A default ``ros2 topic echo`` (or
Foxglove, PlotJuggler) follows each live. (A transient-local writer of a 1 kHz stream
makes Fast DDS report lost samples to every transient-local reader that joins it late,
whatever the writer's history, 1 to 2000 samples measured; a default echo is such a
reader.)

Their writers keep the last :data:`STATE_HISTORY` samples: a reliable KEEP_LAST writer
drops a sample that a slow reader has not acknowledged once its history is full, so
with a short history a recorder or test reader that falls briefly behind loses
messages. With 100 samples, a recorder lost 99 states in a row in one suite run: the
virtual machines here stall one core for 100 ms and more at times (the realtime
benchmark's floor).

Being volatile, nothing is replayed to a late joiner, and a sample written before its
writer has matched a reader (discovery is per pair of endpoints) never reaches that
reader. So the lockstep loop never depends on a late match: the plant holds state 0
until every reader of its streams has matched (``lockstep.min_subscribers`` and the
like), and an answering node holds its answers until as many readers as the stack gives
it have matched (``answer_readers``: the plant, and the recorder;
:mod:`irst_ros.ros.answers`). A node that starts (or restarts) late gets the state the
lockstep plant waits on because the plant sends it again when its answer is overdue
(``lockstep.retransmit_after``); every reader drops a repeated stamp, and a node answers
a stamp at most once.

The monitor's figures (``stability/*``) come at its own, lower rate and are
transient-local: a reader that joins late (the plant waiting on ``max_real``, a runner,
a recorder) is sent the newest.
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

COMMAND = STATE
"""``torque_cmd``, ``disturbance`` and the plant's other per-step streams (``current``,
``friction``, ``base``, ``measured/`` and ``inertial/joint_states``): one sample per
state, the states' profile."""

ANALYSIS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_HISTORY,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The monitor's ``stability/max_real``, ``eigenvalues`` and ``margins``."""

COMMAND_SUBSCRIPTION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                  reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.VOLATILE)
"""The plant's readers of its inputs; depth > 1 so duplicates can be counted. Volatile:
they match writers of either durability (``ros2 topic pub`` at its defaults too)."""

SYNC_SUBSCRIPTION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The lockstep plant's reader of ``stability/max_real`` when it waits for the monitor."""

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
"""Readers that must see every sample of a stream, states and answers (recorder, tests,
the monitor's observer): the DDS layer queues without bound while Python catches up, so
nothing is overwritten."""

ANALYSIS_RECORDING = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Readers that must see every figure of the monitor (recorder, runner, tests): as
STATE_RECORDING, and sent what a writer they matched late still holds."""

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

VIEW_LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATUS.depth,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The Foxglove bridge's reader of a topic whose every writer is TRANSIENT_LOCAL (the
description, the monitor's laws and status, the plant's status): what they last sent
reaches a client that subscribes late, as foxglove_bridge reads such topics."""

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
