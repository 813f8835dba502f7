"""Faults across the node graph, as separate processes: kills and restarts, a lossy link.

The closed loop (sim_cell, deformation, pose_estimator, controller) keeps the tool at its
start angle with the Jacobian model (cheap, so the faults, not the model, set the pace).
Throughout, every command the controller sends must be finite and inside the action space.
"""

from pathlib import Path
import signal
import time

from bubble_experiments.closed_loop import ClosedLoop, NODES
from bubble_msgs_py.action_space import pivoting_space
from bubble_msgs_py.contract import CARTESIAN_DELTA_CMD, DIAGNOSTICS, LATCHED_QOS, WRENCH
from bubble_msgs_py.faults import FaultInjector, FaultPlan
from bubble_msgs_py.process_group import module_command, ros_args
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.stamp import time_to_ns
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TransformStamped
import numpy as np
import pytest
from std_msgs.msg import String

SIM = {'task': 'pivoting', 'tool': 'marker_20', 'seed': 2, 'initial_angle_deg': 20.0,
       'initial_grasp_angle_deg': 25.0}
# the goal is the feed angle, and these tests watch the commands: never hold there
CONTROLLER = {'task': 'pivoting', 'model': 'jacobian', 'goal_angle_deg': 20.0, 'seed': 0,
              'goal_tolerance_deg': 0.0, 'max_input_age': 1.0}
FAULTY_WRENCH = '/faulty' + WRENCH.name
# Fast DDS 2.14 can stop delivering some writers' samples to a reader whose process was
# SIGKILLed and restarted at once (eProsima/Fast-DDS#5469, open): the restarted controller
# got no wrench, pose or width for 120 s. The kill test is about our nodes' restarts, so
# `ClosedLoop.restart` respawns a killed node once the graph has forgotten it, and the
# processes talk over UDP on loopback (the shared-memory segments of a killed process stay).
UDP_ONLY = {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
# The nodes of the kill test announce a 4 s lease instead of 20 s: the respawn's wait for
# the graph to forget a killed node is then seconds, as a supervisor's respawn delay is.
# (FASTRTPS_: the name Fast DDS 2.x reads)
SHORT_LEASE = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(Path(__file__).with_name(
    'fastdds_short_lease.xml'))}


def assert_every_command_valid(commands):
    space = pivoting_space()
    assert commands
    for _, action in commands:
        assert np.all(np.isfinite(action)) and space.contains(action, tol=1e-6), action


def steps_since(loop, t):
    return [s for s in loop.watcher.steps if s['arrival_s'] > t]


# simulated seconds without a tool pose estimate, with the imprints too small, after which
# the tool counts as out of the membranes' view (`Watcher.out_of_view`)
UNSEEN_S = 5.0


def refed(loop):
    """Feed the tool again if it left the grasp or the membranes' view (as the user would)."""
    if loop.watcher.dropped or loop.watcher.out_of_view(UNSEEN_S):
        loop.refeeds += 1
        assert loop.refeed()
    return False


def test_the_fault_plan_drops_duplicates_reorders_delays_and_blacks_out():
    injector = FaultInjector(FaultPlan(drop=0.2, duplicate=0.2, reorder=0.2, delay=0.5,
                                       blackout_start=50.0, blackout_duration=10.0, seed=1))
    sent = []
    for t in range(100):
        injector.receive(float(t), t)
        sent += injector.due(float(t))
    sent += injector.due(1e9)
    counts = injector.counts
    assert counts['blacked out'] == 10 and not set(range(50, 60)) & set(sent)
    assert counts['dropped'] > 10 and counts['duplicated'] > 10 and counts['reordered'] > 5
    assert len(sent) == counts['sent'] == (100 - counts['blacked out'] - counts['dropped']
                                           + counts['duplicated'])
    assert sent != sorted(sent)  # reordered
    assert injector.due(1e9) == []
    with pytest.raises(ValueError, match='probability'):
        FaultPlan(drop=1.5)


@pytest.mark.ros
def test_every_node_killed_and_restarted_the_loop_resumes(tmp_path):
    reference = {'reference_file': str(tmp_path / 'reference.npz')}
    episode = dict(CONTROLLER, episode_file=str(tmp_path / 'episode.json'))
    with ClosedLoop(SIM, episode, deformation=reference, env=UDP_ONLY | SHORT_LEASE) as loop:
        assert loop.start_with_empty_membranes(), loop.watcher.reporting
        assert loop.spin_until(lambda: len(loop.watcher.steps) >= 2, 120), \
            loop.processes['controller'].output[-3000:]
        restarts, loop.refeeds = 0, 0
        for name in NODES:
            for signum in (signal.SIGTERM, signal.SIGKILL):
                loop.restart(name, signum)
                restarts += 1
                # a step on inputs the restarted node has had its part in
                fresh = time.monotonic() + CONTROLLER['max_input_age']
                resumed = loop.spin_until(lambda: refed(loop) or steps_since(loop, fresh), 120)
                others = {n: up for n, up in loop.alive().items() if n != name}
                assert all(others.values()), (name, signum, others)
                # a string, so that pytest shows all of it
                assert resumed, (f'{name} {signum!r} {loop.watcher.diagnostics}\n'
                                 f'{loop.processes[name].output[-2000:]}\n'
                                 f'{loop.processes["controller"].output[-2000:]}')
                if name == 'controller':  # it went on with the episode's width band
                    assert 'width band anchored at' in loop.processes[name].output
        assert_every_command_valid(loop.watcher.commands)
    # A refeed revives no node, so it cannot pass for a resume; this bounds only how often
    # the loop lost its tool (the Jacobian controller slides it in hand now and then)
    assert restarts == 8 and loop.refeeds < restarts


@pytest.mark.ros
def test_a_lossy_link_and_a_blackout_stop_the_controller_and_it_recovers():
    # the faulty link is the arm's wrench: it flows whatever the tool does, so the blackout
    # always has messages to hold back (a tool pose stops when the tool leaves the view)
    injector = module_command('bubble_msgs_py.fault_injector_node', *ros_args({
        'topic': WRENCH.name, 'output': FAULTY_WRENCH, 'drop': 0.2,
        'duplicate': 0.2, 'reorder': 0.2, 'delay': 0.05, 'blackout_start': 20.0,
        'blackout_duration': 8.0, 'seed': 1}))
    with ClosedLoop(SIM, CONTROLLER, controller_remaps={WRENCH.name: FAULTY_WRENCH},
                    extra={'fault_injector': injector}) as loop:
        changes, reports, sent = [], [], []

        def on_diagnostics(msg):
            reports.extend((time.monotonic(), time_to_ns(msg.header.stamp), status.message)
                           for status in msg.status if status.name == 'controller')

        def on_delta(msg):
            sent.append((time.monotonic(), time_to_ns(msg.header.stamp)))
        loop.watcher.create_subscription(
            String, '/fault_injector/state',
            lambda msg: changes.append((time.monotonic(), msg.data)), to_rclpy(LATCHED_QOS))
        loop.watcher.create_subscription(DiagnosticArray, DIAGNOSTICS.name, on_diagnostics,
                                         to_rclpy(DIAGNOSTICS.qos))
        loop.watcher.create_subscription(TransformStamped, CARTESIAN_DELTA_CMD.name, on_delta,
                                         to_rclpy(CARTESIAN_DELTA_CMD.qos))
        assert loop.start_with_empty_membranes(), loop.watcher.reporting
        ended = lambda: [t for t, state in changes if state == 'flowing'][1:]  # noqa: E731
        loop.refeeds = 0  # a tool that slipped out in the blackout leaves nothing to estimate
        recovered = loop.spin_until(
            lambda: ended() and (refed(loop) or steps_since(loop, ended()[0])), 180)
        if not recovered:  # printed whole: an assertion's message is shortened in the report
            print(f'in grasp {loop.watcher.in_grasp}, held {loop.watcher.held}')
            for name, process in loop.processes.items():
                print(f'--- {name} ---\n{process.output[-6000:]}')
        assert recovered, (changes, loop.refeeds)
        began = [t for t, state in changes if state == 'blackout'][0]
        # From the controller's first report of stale input in the blackout (it reports every
        # second, stale until the flow resumes) to the flow's end it must send nothing.
        # Its stamps on the report and on the commands are its own clock: they order what it
        # sent against when it saw its input stale, whatever the delivery's delays.
        streak = []
        for t, stamp, message in reports:
            if t >= ended()[0]:
                break
            streak = streak + [(t, stamp)] if message.startswith('stale input') else []
        stale = [stamp for t, stamp in streak if t > began]
        assert stale, (began, reports)
        during = [stamp for t, stamp in sent if stamp > stale[0] and t < ended()[0]]
        assert steps_since(loop, 0.0)[0]['arrival_s'] < began  # it acted before
        assert during == [], 'commands sent on stale input'
        assert_every_command_valid(loop.watcher.commands)
        health = loop.watcher.diagnostics['controller']
        assert any(k.startswith('count stale input') for k in health), health
        counts = loop.watcher.diagnostics['fault_injector']
        assert int(counts['dropped']) > 0 and int(counts['duplicated']) > 0
        assert int(counts['reordered']) > 0 and int(counts['blacked out']) > 0
