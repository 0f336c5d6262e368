"""LoopExecutor's registration API and the rclpy internals its fast path relies on
(issue 17): a changed private API fails loudly, a misregistered entity is refused, and
hot and cold entities both run, in the order registered."""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from std_msgs.msg import Float64

from irst_ros.ros import qos
from irst_ros.ros.executor import (
    PRIVATE_API, LoopExecutor, check_rclpy, make_cold, make_hot, set_batch_period)

from rosutil import fresh_domain_id

pytestmark = pytest.mark.ros


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=fresh_domain_id())
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def spin_until(executor: LoopExecutor, done, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < end, f'no {what} within {timeout:g} s'
        executor.spin_for(0.02)


def test_the_private_rclpy_api_is_there_and_a_missing_piece_is_named(context):
    executor = LoopExecutor(context=context)   # checks its own internals
    node = Node('probe', context=context)
    sub = node.create_subscription(Float64, 'x', lambda m: None, 10)
    check_rclpy(executor=executor, subscription=sub)
    assert set(PRIVATE_API) >= {'Executor', 'Subscription', 'rclpy_implementation.WaitSet'}

    class Changed:   # an rclpy that renamed what the fast path reads
        _guard = _sigint_gc = _context = None
    with pytest.raises(RuntimeError, match=r'Executor\._is_shutdown'):
        check_rclpy(executor=Changed())
    with pytest.raises(RuntimeError, match=r'Subscription\._callback_type'):
        check_rclpy(subscription=object())
    executor.shutdown()
    node.destroy_node()


def test_registration_refuses_what_would_never_run(context):
    a, b = Node('a', context=context), Node('b', context=context)
    foreign = b.create_subscription(Float64, 'x', lambda m: None, 10)
    with pytest.raises(ValueError, match="not an entity of node 'a'"):
        make_hot(a, foreign)
    with pytest.raises(TypeError, match='only subscriptions and timers'):
        make_hot(a, a.create_publisher(Float64, 'x', 10))
    with pytest.raises(TypeError, match='need an rclpy Node'):
        make_hot(object())
    with pytest.raises(ValueError, match='batch period is >= 0'):
        set_batch_period(a, -0.1)
    a.destroy_node()
    b.destroy_node()


def test_hot_and_cold_entities_run_in_registration_order(context):
    node = Node('loop', context=context)
    seen: list[str] = []
    pub_a = node.create_publisher(Float64, 'a', qos.COMMAND)
    pub_b = node.create_publisher(Float64, 'b', qos.COMMAND)
    sub_a = node.create_subscription(Float64, 'a', lambda m: seen.append('a'),
                                     qos.STATE_RECORDING)
    # With message info: the path that reads Subscription._callback_type.
    sub_b = node.create_subscription(
        Float64, 'b', lambda m, info: seen.append(f'b{info["publication_sequence_number"]}'),
        qos.STATE_RECORDING)
    cold: list[float] = []
    node.create_subscription(Float64, 'c', lambda m: cold.append(m.data), 10)
    pub_c = node.create_publisher(Float64, 'c', 10)
    ticks: list[int] = []

    def tick() -> None:   # hot: run by the fast path, after the messages of its wake-up
        ticks.append(len(ticks))
        if len(ticks) == 3:
            pub_a.publish(Float64(data=1.0))
            pub_b.publish(Float64(data=2.0))
            pub_c.publish(Float64(data=3.0))
    timer = node.create_timer(0.02, tick)
    make_hot(node, sub_a, timer)
    make_hot(node, sub_b, first=True)   # taken before a's in one wake-up
    # The general (slow) path only when a spin starts: the wake-up after the tick is the
    # fast path's.
    executor = LoopExecutor(context=context, slow_period=60.0)
    executor.add_node(node)
    spin_until(executor, lambda: sub_a.get_publisher_count() and sub_b.get_publisher_count()
               and pub_c.get_subscription_count(), 10, 'matched endpoints')
    ticks.clear()
    executor.spin_for(0.3)
    assert len(ticks) >= 5
    assert seen == ['b1', 'a'], seen
    spin_until(executor, lambda: cold, 10, 'the cold subscription')
    assert cold == [3.0]   # the slow path runs what is not hot
    # Cold again: the fast path no longer takes it; the slow path still does.
    make_cold(node, sub_a)
    pub_a.publish(Float64(data=4.0))
    spin_until(executor, lambda: len(seen) == 3, 10, 'the subscription made cold')
    executor.shutdown()
    node.destroy_node()


def test_a_batching_node_sleeps_only_among_followers(context):
    follower, loop = Node('follower', context=context), Node('loop', context=context)
    set_batch_period(follower, 0.02)
    executor = LoopExecutor(context=context)
    executor.add_node(follower)
    executor.spin_for(0.0)
    assert executor.batch_period == 0.02
    executor.add_node(loop)   # a loop node in the same process must never wait
    executor.spin_for(0.0)
    assert executor.batch_period == 0.0
    executor.shutdown()
    follower.destroy_node()
    loop.destroy_node()



def test_in_process_answers_are_taken_without_a_wait_per_message(context, monkeypatch):
    """A composed loop's messages to its own process are there when their publish
    returns: the executor takes them in its next pass and waits only when a pass finds
    nothing, so a ping-pong of 2000 messages costs a handful of waits, not 2000."""
    import irst_ros.ros.executor as executor_module

    real = executor_module._rclpy.WaitSet
    waits = [0]

    class CountingWaitSet(real):
        def wait(self, timeout_ns):
            waits[0] += 1
            return super().wait(timeout_ns)
    monkeypatch.setattr(executor_module._rclpy, 'WaitSet', CountingWaitSet)

    ping, pong = Node('ping', context=context), Node('pong', context=context)
    to_pong = ping.create_publisher(Float64, 'to_pong', qos.COMMAND)
    to_ping = pong.create_publisher(Float64, 'to_ping', qos.COMMAND)
    count = [0]

    def on_ping(msg: Float64) -> None:   # ping's side: send the next until 2000
        count[0] += 1
        if count[0] < 2000:
            to_pong.publish(Float64(data=msg.data + 1.0))
    make_hot(ping, ping.create_subscription(Float64, 'to_ping', on_ping, qos.COMMAND))
    make_hot(pong, pong.create_subscription(
        Float64, 'to_pong', lambda m: to_ping.publish(Float64(data=m.data)), qos.COMMAND))
    executor = LoopExecutor(context=context)
    executor.add_node(ping)
    executor.add_node(pong)
    executor.spin_for(0.2)   # matched
    waits[0] = 0
    to_pong.publish(Float64(data=0.0))
    spin_until(executor, lambda: count[0] >= 2000, 30.0, '2000 round trips')
    assert waits[0] < 100, f'{waits[0]} waits for 2000 round trips in one process'
    executor.shutdown()
    ping.destroy_node()
    pong.destroy_node()

def test_importing_a_node_module_changes_no_environment():
    import os
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items() if not k.endswith('_NUM_THREADS')}
    code = ('import os, irst_ros.nodes.plant, irst_ros.nodes.recorder\n'
            'print(sorted(k for k in os.environ if k.endswith("_NUM_THREADS")))')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == '[]'


def test_a_saturated_loop_still_answers_its_services(context):
    """A hot timer that is always due (a realtime loop behind the wall clock) must not
    starve a service of the same process: the slow path runs every entity ready in its
    round, not only up to the first hot one."""
    import threading
    from std_srvs.srv import Trigger
    loop = Node('loop', context=context)
    ticks = []

    def tick() -> None:   # 1 ms of work every 0.1 ms: always due
        ticks.append(1)
        end = time.perf_counter() + 1e-3
        while time.perf_counter() < end:
            pass
    make_hot(loop, loop.create_timer(1e-4, tick))
    loop.create_service(Trigger, 'poke', lambda req, res: setattr(res, 'success', True) or res)
    executor = LoopExecutor(context=context)
    executor.add_node(loop)
    # The caller in its own context and thread, as another process would be.
    other = Context()
    rclpy.init(context=other, domain_id=context.get_domain_id())
    caller = Node('caller', context=other)
    client = caller.create_client(Trigger, '/poke')
    from rclpy.executors import SingleThreadedExecutor
    side = SingleThreadedExecutor(context=other)
    side.add_node(caller)
    thread = threading.Thread(target=side.spin, daemon=True)
    thread.start()
    try:
        answers = []
        spin_until(executor, lambda: client.service_is_ready(), 20, 'the service matched')
        spin_until(executor, lambda: len(ticks) > 100, 20, 'the loop saturated')
        for _ in range(3):
            before = len(ticks)
            future = client.call_async(Trigger.Request())
            spin_until(executor, future.done, 5, 'an answer while the loop is saturated')
            answers.append(future.result().success)
            # The hot timer ran while the answer came: the loop stayed saturated. (A count
            # of ticks over the whole test depended on how fast the answers came.)
            assert len(ticks) > before
        assert answers == [True] * 3
    finally:
        side.shutdown()
        rclpy.try_shutdown(context=other)
        thread.join(timeout=5)
        executor.shutdown()


SIGNALLED_NODE = '''
import os, signal, sys
from rclpy.node import Node
from irst_ros.ros.executor import make_hot
from irst_ros.ros.runtime import run_many

class Busy(Node):
    """A callback that signals its own process, then goes on working (Python code, where
    a signal handler runs): a Ctrl-C at the worst moment."""
    def __init__(self):
        super().__init__('busy')
        self.steps = 0
        timer = self.create_timer(0.01, self.work)
        if sys.argv[1] == 'hot':
            make_hot(self, timer)
    def work(self):
        os.kill(os.getpid(), signal.SIGINT)
        print('signalled', flush=True)
        for self.steps in range(1, int(sys.argv[2]) + 1):
            pass
    def destroy_node(self):
        print(f'steps={self.steps}', flush=True)
        super().destroy_node()

sys.exit(run_many([Busy], 'busy'))
'''


def run_signalled(path: str, steps: float, *, repeat_s: float = 0.0,
                  timeout: float = 60.0) -> tuple[int, str]:
    """Run SIGNALLED_NODE on ``path`` ('hot' or 'cold') with a callback of ``steps`` steps;
    with ``repeat_s``, send SIGINT again every that many seconds after it says it
    signalled itself. Return its exit code and output."""
    import os
    import signal
    import subprocess
    import sys
    from irst_ros.procs import ros_env
    proc = subprocess.Popen([sys.executable, '-c', SIGNALLED_NODE, path, str(int(steps))],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=ros_env(fresh_domain_id(), dict(os.environ)))
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first.strip() == 'signalled', first + proc.stdout.read()
        end = time.monotonic() + timeout
        while repeat_s and proc.poll() is None and time.monotonic() < end:
            try:
                proc.wait(timeout=repeat_s)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=timeout)
        return proc.returncode, first + rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize('path', ['hot', 'cold'])
def test_ctrl_c_never_cuts_a_callback_in_half(path):
    """The callback running when SIGINT comes completes, then the process ends cleanly:
    a recorder interrupted inside an MCAP record once left a bag it could not read."""
    code, out = run_signalled(path, 2e6)
    assert code == 0, out
    assert 'steps=2000000' in out, out


def test_a_callback_that_never_returns_yields_to_a_later_signal():
    from irst_ros.ros.runtime import STUCK_S
    start = time.monotonic()
    code, out = run_signalled('hot', 1e15, repeat_s=STUCK_S / 2)
    assert code == 0, out
    assert 'steps=' in out and 'steps=1000000000000000' not in out, out
    assert time.monotonic() - start > STUCK_S


def test_a_due_timer_waits_for_the_answers_its_messages_made(context):
    """Messages before timers, also across passes: a realtime plant's tick that falls due
    while a controller of its process is answering must run after the plant has taken
    that answer (which lands in a reader the pass had already passed), not before: else
    every such state counts as unanswered."""
    plant, controller = Node('plant', context=context), Node('controller', context=context)
    to_controller = plant.create_publisher(Float64, 'state', qos.COMMAND)
    to_plant = controller.create_publisher(Float64, 'command', qos.COMMAND)
    seen = {'sent': 0, 'answered': 0, 'unanswered': 0}

    def on_command(msg: Float64) -> None:
        seen['answered'] = int(msg.data)
        if seen['answered'] >= 100:
            executor.request_stop()

    def tick() -> None:   # counted from the first answer on (before it, discovery)
        if seen['answered'] and seen['answered'] < seen['sent']:
            seen['unanswered'] += 1
        seen['sent'] += 1
        to_controller.publish(Float64(data=float(seen['sent'])))

    def on_state(msg: Float64) -> None:   # longer than a period: the next tick falls due
        end = time.perf_counter() + 0.003
        while time.perf_counter() < end:
            pass
        to_plant.publish(Float64(data=msg.data))
    # The plant's reader first: in the pass where the controller answers, it is passed.
    make_hot(plant, plant.create_subscription(Float64, 'command', on_command, qos.COMMAND))
    make_hot(plant, plant.create_timer(0.002, tick))
    make_hot(controller, controller.create_subscription(Float64, 'state', on_state,
                                                        qos.COMMAND))
    # One spin, and rclpy's general path (the slow one, which keeps an order of its own)
    # out of the way after its first turn.
    executor = LoopExecutor(context=context, slow_period=60.0)
    executor.add_node(plant)
    executor.add_node(controller)
    executor.spin_for(30.0)
    assert seen['answered'] >= 100, seen
    assert seen['unanswered'] == 0, seen
    executor.shutdown()
    plant.destroy_node()
    controller.destroy_node()


STUCK_TEARDOWN_NODE = '''
import ctypes, sys
from rclpy.node import Node
from irst_ros.ros.runtime import NodeFinished, close_before_teardown, run_many

class Writer(Node):
    """Ends at once (its job done, or a callback's error); its bag (a file here) is closed
    before the teardown, which then hangs inside a C call that keeps the GIL, as Fast
    DDS's destruction of the participant (in the last node's destroy_node) once did."""
    def __init__(self):
        super().__init__('writer')
        close_before_teardown(self, Writer.close)
        self.create_timer(0.01, self.done)
    def done(self):
        if sys.argv[3] == 'crash':
            raise RuntimeError('the law raised')
        raise NodeFinished
    def close(self):
        with open(sys.argv[1], 'w') as f:
            f.write('closed')
        print('printed before the teardown')  # block-buffered: a pipe
    def destroy_node(self):
        ctypes.PyDLL(None).sleep(int(sys.argv[2]))  # the GIL held all along
        super().destroy_node()

sys.exit(run_many([Writer], 'writer'))
'''


@pytest.mark.parametrize(('hang_s', 'end', 'status'),
                         [(0, 'done', 0), (60, 'done', 0), (0, 'crash', 1), (60, 'crash', 1)])
def test_a_teardown_that_hangs_ends_the_process_with_its_status_after_the_bags_are_closed(
        tmp_path, hang_s, end, status):
    import os
    import subprocess
    import sys
    from irst_ros.procs import ros_env
    from irst_ros.ros.runtime import TEARDOWN_S
    closed = tmp_path / 'bag'
    start = time.monotonic()
    env = ros_env(fresh_domain_id(), dict(os.environ))
    del env['PYTHONUNBUFFERED']  # as under a plain `ros2 launch`: stdout block-buffered
    out = subprocess.run([sys.executable, '-c', STUCK_TEARDOWN_NODE, str(closed), str(hang_s),
                          end], capture_output=True, text=True, timeout=60, env=env)
    took = time.monotonic() - start
    assert closed.read_text() == 'closed'
    assert out.returncode == status, out
    assert 'printed before the teardown' in out.stdout, out
    # A callback's error is told before the teardown, so a hang there cannot lose it.
    assert ('RuntimeError: the law raised' in out.stderr) == (end == 'crash'), out.stderr
    if hang_s:
        assert 'Timeout' in out.stderr and 'destroy_node' in out.stderr, out.stderr
        assert TEARDOWN_S <= took < hang_s, took
    else:
        assert 'Timeout' not in out.stderr, out.stderr
