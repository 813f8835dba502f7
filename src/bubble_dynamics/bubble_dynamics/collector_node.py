"""`collector`: records training transitions by driving the cell with the paper's policies.

    collector --ros-args -p task:=pivoting -p bag:=data/pivoting -p transitions:=4000

One blocking cycle per transition (appendix B.1): wait until the cell has settled, take the
observation s_t, send the policy's action a_t, wait until settled, take s_t+1 (which is
also the next cycle's s_t). Pivoting runs sequences of `sequence_length` random actions and
discards a sequence (marker 'discard') when the tool leaves the grasp or an action never
settles; drawing runs episodes of `sequence_length` actions, two thirds epsilon-greedy
around the Jacobian controller, a third random lines.

Before each sequence the tool is fed. On the cell (`reset_service` ''), a person feeds it:
the collector opens the gripper (the action space's widest width), reports 'waiting for
the tool (call ~/tool_fed)' and waits for a call of its std_srvs/Trigger `~/tool_fed`
(`collector_feed` makes it, and sets the `tool` parameter first); the answer names the
sequence it starts. With a reset service (the simulated cell's /sim_cell/reset) it calls
that instead. Either way it then waits until the tool is back in the membranes, up to
`feed_timeout` wall seconds (0: forever). Every 'sequence' marker records the `tool` and
its `tool_id` (free text: a label or serial, to tell two copies of a tool apart).

Settled: the grasp pose, width and wrench have stopped changing (`SettleDetector`) and,
where the arm bridge's report is used (`settled_source`: 'auto' once an `arm_bridge`
status is heard on /diagnostics, 'arm_bridge' always, 'streams' never), the bridge says
its arm is at the equilibrium, in a report that counts the delta just sent
(`BridgeSettle`).

The tool is in the grasp while `in_grasp_topic` says so (the simulated cell's ground
truth) or, with `in_grasp_topic` '', while the tactile signature (/bubbles/tactile) deforms
more than `grasp_imprint` m and a tool pose estimate is fresh; a tool lost mid-sequence
discards the sequence, and the tool is fed again.

Before the first sequence it records `reference_frames` depth pairs of the empty
membranes (marker 'reference'), so the bag carries its own perception reference: it
resets the cell (or opens the gripper) first and records while the gripper is empty (the
simulated cell: start it with `tool_fed_after` of at least reference_frames / depth_rate
seconds).

The bag (rosbag2, MCAP) holds, per observation, the latest depth images and camera_info of
both bubbles, wrench, grasp pose, width, the tool pose (ground truth on the simulated
cell, the estimate on the real one) and a marker; the commands sent; the tool model.
It records the observations it takes, not the streams between them. Chunks are flushed
every `flush_period` seconds, so a SIGKILL loses at most the last one. A collector started
again with the same `bag` writes a new bag, `bag`/run_NNN, and leaves the earlier ones as
they are (`run_bag_path`); `train --bags bag` takes every run.
"""

import time

from bubble_dynamics.collection import (bridge_report, BridgeSettle, DrawingLine,
                                        DrawingPolicy, GraspWatch, PivotingPolicy, run_bag_path,
                                        SETTLED_SOURCES, SettleDetector)
from bubble_msgs_py import contract, decoders
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.action_space import action_space, pivoting_space, TASKS
from bubble_msgs_py.bag import BagWriter
from bubble_msgs_py.calibration import calibration_path, CalibrationError
from bubble_msgs_py.cell_limits import load_surface
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, InputHealth, OK
from bubble_msgs_py.markers import marker
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import (contract_publishers, declare_parameters,
                                        parse_node_args, spin_node, spin_until,
                                        StartupError)
from bubble_msgs_py.parameters import ParameterSpec, SEED_RANGE
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.stamp import time_to_ns
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

MARKER = contract.COLLECTOR_MARKER
PIVOTING_SPACE = pivoting_space()
# Those read as the collection goes (the sequence settings and the timeouts) may change
# at run time; the rest set the bag and the policy up once.
PARAMETERS = [
    ParameterSpec('task', 'pivoting', "'pivoting' or 'drawing'", choices=TASKS),
    ParameterSpec('bag', 'transitions',
                  'output bag folder; where it exists, a new bag in it: run_001, run_002, ...'),
    ParameterSpec('transitions', 100, 'kept transitions to record (whole sequences: up to '
                  'sequence_length - 1 more)', (1, 10_000_000)),
    ParameterSpec('sequence_length', 5, 'actions per pivoting sequence / drawing episode',
                  (1, 10_000), read_only=False),
    ParameterSpec('epsilon', 0.15, 'drawing: probability of a random action', (0.0, 1.0)),
    ParameterSpec('max_lift', float(PIVOTING_SPACE.high[2]),
                  'pivoting: the largest upward grasp move dz of a random action (m; the '
                  "default is the action space's, as the paper; collection.PivotingPolicy)",
                  (float(PIVOTING_SPACE.low[2]), float(PIVOTING_SPACE.high[2]))),
    ParameterSpec('random_line_fraction', 1.0 / 3.0, 'drawing: share of random-line episodes',
                  (0.0, 1.0), read_only=False),
    ParameterSpec('seed', 0, 'seeds the policies', SEED_RANGE),
    ParameterSpec('calibration_file', '',
                  "calibration YAML whose surface section is the drawing board ('' = "
                  "bubble_msgs_py's)"),
    ParameterSpec('reference_frames', 10,
                  'empty-membrane depth pairs recorded first (0: none)', (0, 1000),
                  read_only=False),
    ParameterSpec('reset_service', '',
                  "std_srvs/Trigger called between sequences ('': a person feeds the tool "
                  'and calls ~/tool_fed; /sim_cell/reset on the simulated cell)'),
    ParameterSpec('tool', '', 'name of the tool being fed, recorded with every sequence',
                  read_only=False),
    ParameterSpec('tool_id', '', "the fed tool's own id (a label or serial), recorded with "
                  'every sequence', read_only=False),
    ParameterSpec('tool_pose_topic', contract.TOOL_POSE.name,
                  'tool pose for the Jacobian controller, the bag and the grasp check '
                  '(/sim/tool_pose on the simulated cell)'),
    ParameterSpec('in_grasp_topic', '',
                  "std_msgs/Bool, false when the tool is lost ('': from the membranes; "
                  '/sim/tool_in_grasp on the simulated cell)'),
    ParameterSpec('grasp_imprint', 0.002,
                  "in_grasp_topic '': the tactile signature's deformation (m) above which the "
                  'tool is in the grasp', (0.0, 0.1), read_only=False),
    ParameterSpec('tool_pose_age', 1.0,
                  "in_grasp_topic '': stamp seconds a tool pose may lag the tactile "
                  'signature', (0.0, 3600.0), read_only=False),
    ParameterSpec('settled_source', 'auto',
                  "'auto': the arm bridge's settled report once its /diagnostics status is "
                  "heard, else the streams; 'streams'; 'arm_bridge' (and the streams)",
                  choices=SETTLED_SOURCES),
    ParameterSpec('settle_timeout', 10.0,
                  'seconds (stamp time) an action may take to settle', (0.0, 3600.0),
                  read_only=False),
    ParameterSpec('feed_timeout', 0.0,
                  'wall seconds to wait for the tool to be fed (0: forever)', (0.0, 1e6),
                  read_only=False),
    ParameterSpec('flush_period', 1.0, 'wall seconds between bag chunk flushes',
                  (0.0, 3600.0)),
]
MAX_FAILED_RESETS = 5
FED_DEFORMATION_M = 0.003  # the tool is in the membranes when some pixel deforms this much
WAITING = 'waiting for the tool (call ~/tool_fed)'
ARM_BRIDGE_STATUS = 'arm_bridge'  # the name of the arm bridge's /diagnostics status


class CollectionStopped(Exception):
    """The collection cannot go on (no input, no reset service); its message says why."""


class Collector(Node):
    """Drives the cell and records what it sees at every settled state."""

    def __init__(self):
        super().__init__('collector')
        param = declare_parameters(self, PARAMETERS)
        self.task = param('task')
        try:
            self.space = action_space(self.task)
        except ContractError as err:
            raise StartupError(str(err)) from None
        try:
            path = run_bag_path(param('bag'))
        except ValueError as err:
            raise StartupError(str(err)) from None
        self.bag_path = path
        rng = np.random.default_rng(param('seed'))
        self.rng = rng
        try:
            surface = load_surface(calibration_path(param('calibration_file')))
        except CalibrationError as err:
            raise StartupError(str(err)) from None
        self.policy = (PivotingPolicy(self.space, rng, max_lift=param('max_lift'))
                       if self.task == 'pivoting'
                       else DrawingPolicy(self.space, rng, param('epsilon'),
                                          DrawingLine(surface=surface)))
        self.target = int(param('transitions'))
        self.settle = SettleDetector()
        self.bridge = BridgeSettle()
        self.settled_source = param('settled_source')
        self.health = InputHealth()
        self.latest, self.raw = {}, {}
        self.counts = {'kept': 0, 'discarded_sequences': 0, 'observations': 0}
        self._log_ns, self._model_written = 0, False
        self._started = time.monotonic()

        recorded = [*contract.DEPTH_IMAGE.values(), *contract.CAMERA_INFO.values(),
                    contract.WRENCH, contract.GRASP_POSE, contract.GRIPPER_WIDTH]
        self.tool_pose_topic = param('tool_pose_topic')
        if self.tool_pose_topic:
            recorded.append(contract.Topic(self.tool_pose_topic, 'geometry_msgs/msg/PoseStamped',
                                           contract.SENSOR_QOS, 'm', 'tool pose'))
        self.writer = BagWriter(path, flush_period_s=param('flush_period'))
        print(f'collector: recording into {path}', flush=True)
        for topic in recorded + [contract.TOOL_MODEL, contract.GRIPPER_WIDTH_CMD,
                                 contract.CARTESIAN_DELTA_CMD, MARKER]:
            self.writer.add_topic(topic.name, topic.msg_type, [topic.qos])
        for key, value in (('task', self.task), ('collector_seed', param('seed'))):
            self.writer.set_custom_data(key, value)
        for topic in recorded + [contract.TOOL_MODEL]:
            self.create_subscription(message_class(topic.msg_type), topic.name,
                                     lambda data, t=topic: self._on_message(t, data),
                                     to_rclpy(topic.qos), raw=True)
        self._in_grasp = True
        self.watch_grasp = bool(param('in_grasp_topic'))
        self.grasp = None
        if self.watch_grasp:
            self.create_subscription(message_class('std_msgs/msg/Bool'),
                                     param('in_grasp_topic'), self._on_in_grasp,
                                     to_rclpy(contract.SIM_TOOL_IN_GRASP.qos))
        else:
            self.grasp = GraspWatch(param('grasp_imprint'), param('tool_pose_age'),
                                    watch_pose=bool(self.tool_pose_topic))
            self.create_subscription(message_class(contract.TACTILE.msg_type),
                                     contract.TACTILE.name, self._on_tactile,
                                     to_rclpy(contract.TACTILE.qos))
        self.state = 'collecting'
        self._feed = None  # while waiting for ~/tool_fed: the sequence it starts
        self._fed = False
        self.create_service(Trigger, '~/tool_fed', self._on_tool_fed)
        if self.settled_source != 'streams':
            self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name,
                                     self._on_diagnostics, to_rclpy(contract.DIAGNOSTICS.qos))
        self._pub = contract_publishers(self, [contract.GRIPPER_WIDTH_CMD,
                                               contract.CARTESIAN_DELTA_CMD,
                                               contract.DIAGNOSTICS])
        self._marker_pub = self.create_publisher(String, MARKER.name, to_rclpy(MARKER.qos))
        self.reset_client = (self.create_client(Trigger, param('reset_service'))
                             if param('reset_service') else None)
        self.create_timer(1.0, self._publish_diagnostics)

    # inputs

    @property
    def in_grasp(self):
        if self.grasp is None:
            return self._in_grasp
        self.grasp.imprint = self.get_parameter('grasp_imprint').value
        self.grasp.pose_age_ns = int(self.get_parameter('tool_pose_age').value * 1e9)
        return self.grasp.in_grasp()

    def _on_in_grasp(self, msg):
        self._in_grasp = bool(msg.data)

    def _on_tactile(self, msg):
        try:
            tactile = decoders.tactile_signature(msg)
        except ContractError as err:
            return self.health.drop(self.get_logger(), f'bad {contract.TACTILE.name}', err)
        self.grasp.add_tactile(time_to_ns(msg.header.stamp), tactile)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == ARM_BRIDGE_STATUS:
                try:
                    report = bridge_report({kv.key: kv.value for kv in status.values})
                except ValueError as err:
                    return self.health.drop(self.get_logger(), 'bad arm bridge report', err)
                self.bridge.add(*report)

    @property
    def bridge_settles(self):
        """True where the arm bridge's report decides that the arm has settled."""
        return self.settled_source == 'arm_bridge' or (
            self.settled_source == 'auto' and self.bridge.seen)

    def _on_tool_fed(self, request, response):
        tool = self.get_parameter('tool').value or 'unnamed'
        if self._feed is None:
            response.success = False
            response.message = f'not waiting for the tool ({self.state})'
        else:
            self._fed = True
            response.success = True
            tool_id = self.get_parameter('tool_id').value
            response.message = (f'sequence {self._feed} starts with tool {tool}'
                                + (f' ({tool_id})' if tool_id else ''))
        return response

    def _on_message(self, topic, data):
        try:
            msg = deserialize_message(data, message_class(topic.msg_type))
            value, stamp = self._decode(topic, msg)
        except (ContractError, ValueError) as err:
            return self.health.drop(self.get_logger(), f'bad {topic.name}', err)
        self.raw[topic.name] = data
        self.latest[topic.name] = (stamp, value)
        if topic.name == self.tool_pose_topic and self.grasp is not None:
            self.grasp.add_pose(stamp)
        if topic.name == contract.TOOL_MODEL.name and not self._model_written:
            self._model_written = True
            self._write(topic.name, data)
        if topic.name == contract.WRENCH.name and {
                contract.GRASP_POSE.name, contract.GRIPPER_WIDTH.name} <= self.latest.keys():
            self.settle.add(stamp, self.latest[contract.GRASP_POSE.name][1],
                            self.latest[contract.GRIPPER_WIDTH.name][1], value)

    def _decode(self, topic, msg):
        """Return (value, stamp ns or None) of a recorded topic's message (decoders)."""
        name = topic.name
        decoder = (decoders.grasp_frame_pose if name == self.tool_pose_topic
                   else decoders.DECODERS[name])
        stamped = name not in (contract.GRIPPER_WIDTH.name, contract.TOOL_MODEL.name)
        return decoder(msg), time_to_ns(msg.header.stamp) if stamped else None

    def _stamp(self, name):
        return self.latest[name][0] if name in self.latest else None

    # recording

    def _write(self, topic, data, stamp_ns=None):
        # bag log time: the cell's stamps, kept strictly increasing
        self._log_ns = max(self._log_ns + 1, stamp_ns or 0)
        self.writer.write(topic, self._log_ns, data)

    def _mark(self, event, **fields):
        text = marker(event, **fields)
        self._write(MARKER.name, serialize_message(String(data=text)))
        self._marker_pub.publish(String(data=text))

    def _record_observation(self, event, **fields):
        stamp = self._depth_stamp()
        for name in self.raw:
            if name != contract.TOOL_MODEL.name:
                self._write(name, self.raw[name], stamp)
        self.counts['observations'] += 1
        self._mark(event, **fields)

    def _depth_stamp(self):
        stamps = [self._stamp(contract.DEPTH_IMAGE[s].name) for s in contract.SIDES]
        return min(stamps) if None not in stamps else None

    # waiting

    def _spin_until(self, predicate, timeout_s, what):
        spin_until(self, predicate, timeout_s, what, CollectionStopped)

    def _newest_stamp(self):
        return max((v[0] for v in self.latest.values() if v[0] is not None), default=0)

    def _wait_for_settled(self, since_ns, timeout_s, grasped=True, mark=None):
        """Wait until settled after `since_ns` and a depth pair newer than that; bool.

        False as soon as the tool leaves the grasp, unless `grasped` is False. `mark`: the
        `BridgeSettle.mark` taken before the command (default: now, no delta sent).
        """
        mark = self.bridge.mark() if mark is None else mark
        deadline_ns = since_ns + int(timeout_s * 1e9)
        wall_deadline = time.monotonic() + max(30.0, 4 * timeout_s)
        settled_at = None
        while time.monotonic() < wall_deadline:
            rclpy.spin_once(self, timeout_sec=0.02)
            if grasped and not self.in_grasp:
                return False
            if settled_at is None and self.settle.settled_since(since_ns) and (
                    not self.bridge_settles or self.bridge.settled_after(mark)):
                settled_at = self._newest_stamp()
            depth = self._depth_stamp()
            if settled_at is not None and depth is not None and depth >= settled_at:
                return True
            if self._newest_stamp() > deadline_ns:
                return False
        return False

    def _wait_for_inputs(self):
        needed = [*(contract.DEPTH_IMAGE[s].name for s in contract.SIDES),
                  *(contract.CAMERA_INFO[s].name for s in contract.SIDES),
                  contract.WRENCH.name, contract.GRASP_POSE.name, contract.GRIPPER_WIDTH.name]
        if self.task == 'drawing':
            needed += [contract.TOOL_MODEL.name, self.tool_pose_topic]
        self._spin_until(lambda: all(n in self.latest for n in needed), 60.0,
                         'input on ' + ', '.join(n for n in needed if n not in self.latest))

    def _max_deformation(self, reference):
        depth = [self.latest[contract.DEPTH_IMAGE[s].name][1] for s in contract.SIDES]
        valid = [(d > 0) & (r > 0) for d, r in zip(depth, reference)]
        return max(float(np.max(np.where(v, r - d, 0.0))) for d, r, v in
                   zip(depth, reference, valid))

    def _record_reference(self, count, since):
        """Record `count` empty-membrane depth pairs stamped after `since`; return the median.

        The median is (2, H, W), left then right.
        """
        frames, last = [], since
        while len(frames) < count:
            self._spin_until(lambda: (self._depth_stamp() or 0) > last, 10.0, 'depth pair')
            last = self._depth_stamp()
            frames.append([self.latest[contract.DEPTH_IMAGE[s].name][1]
                           for s in contract.SIDES])
            self._record_observation('reference', index=len(frames) - 1)
        return np.median(np.array(frames), axis=0)

    def _reset_cell(self):
        """Call the reset service (if any); return the newest stamp before the reset."""
        since = self._newest_stamp()
        if self.reset_client is None:
            return since
        if not self.reset_client.wait_for_service(timeout_sec=10.0):
            raise CollectionStopped(f'reset service {self.reset_client.srv_name} not available')
        # cleared before the call: the cell may report the tool back in the grasp while the
        # call is answered, and clearing afterwards would lose that report for good
        self._in_grasp = not self.watch_grasp
        future = self.reset_client.call_async(Trigger.Request())
        self._spin_until(future.done, 10.0, 'answer from the reset service')
        return since

    def _open_gripper(self):
        """Command the action space's widest grasp width (recorded in the bag)."""
        width = Float64(data=float(self.space.high[0]))
        self._pub[contract.GRIPPER_WIDTH_CMD.name].publish(width)
        self._write(contract.GRIPPER_WIDTH_CMD.name, serialize_message(width))

    def _empty_the_grasp(self, since):
        """Open the gripper and let the cell settle (the reference without a reset)."""
        self._open_gripper()
        self._wait_for_settled(since, self.get_parameter('settle_timeout').value,
                               grasped=False)
        return self._newest_stamp()

    def _wait_for_feed(self, sequence):
        """Open the gripper and wait for a ~/tool_fed call; return the newest stamp then."""
        self._open_gripper()
        self._feed, self._fed, self.state = sequence, False, WAITING
        print(f'collector: {WAITING} for sequence {sequence}', flush=True)
        self._publish_diagnostics()
        try:
            self._spin_until(lambda: self._fed, self.get_parameter('feed_timeout').value,
                             'call of ~/tool_fed')
        finally:
            self._feed, self.state = None, 'collecting'
        return self._newest_stamp()

    def _wait_for_tool(self, since, reference):
        """Wait until the tool is in the membranes again after a reset or a feed."""
        timeout = self.get_parameter('feed_timeout').value
        if reference is not None:
            self._spin_until(lambda: (self._depth_stamp() or 0) > since and
                             self._max_deformation(reference) > FED_DEFORMATION_M,
                             timeout, 'tool in the membranes')
        in_grasp = ((lambda: self.in_grasp) if self.grasp is None else
                    (lambda: self.in_grasp and self.grasp.in_grasp(since)))
        self._spin_until(in_grasp, timeout, 'tool in the grasp')

    # the collection

    def run(self):
        """Collect until `transitions` are kept; return the counts."""
        self._wait_for_inputs()
        count = self.get_parameter('reference_frames').value
        since = self._reset_cell()  # the membranes are empty until the tool is fed
        if self.reset_client is None and count > 0:
            since = self._empty_the_grasp(since)
        reference = self._record_reference(count, since) if count > 0 else None
        length = self.get_parameter('sequence_length').value
        timeout = self.get_parameter('settle_timeout').value
        sequence, failures = 0, 0
        while self.counts['kept'] < self.target:
            if self.reset_client is None:
                since = self._wait_for_feed(sequence)
            elif sequence > 0:
                since = self._reset_cell()
            self._wait_for_tool(since, reference)
            if not self._wait_for_settled(self._newest_stamp(), timeout):
                self._mark('discard', sequence=sequence, reason='did not settle after reset')
                self.counts['discarded_sequences'] += 1
                sequence, failures = sequence + 1, failures + 1
                if failures >= MAX_FAILED_RESETS:
                    raise CollectionStopped(f'the cell did not settle after {failures} resets')
                continue
            failures = 0
            self._run_sequence(sequence, length, timeout)
            sequence += 1
        self._mark('done', **self.counts)
        return self.counts

    def _run_sequence(self, sequence, length, timeout):
        width = self.latest[contract.GRIPPER_WIDTH.name][1]
        random_line = (self.task == 'drawing' and self.rng.random()
                       < self.get_parameter('random_line_fraction').value)
        if self.task == 'drawing':
            self.policy.start_sequence(width, random_line)
        else:
            self.policy.start_sequence(width)
        self._mark('sequence', sequence=sequence, kind='random_line' if random_line else
                   ('line' if self.task == 'drawing' else 'random'),
                   tool=self.get_parameter('tool').value,
                   tool_id=self.get_parameter('tool_id').value)
        kept = 0
        for step in range(length):
            self._record_observation('observation', sequence=sequence, step=step)
            action, source = self.policy.act(
                self.latest[contract.GRASP_POSE.name][1],
                self.latest.get(self.tool_pose_topic, (None, None))[1],
                self.latest.get(contract.TOOL_MODEL.name, (None, None))[1])
            since, mark = self._newest_stamp(), self.bridge.mark(sending=True)
            self._send(action, sequence, step, source)
            if not self._wait_for_settled(since, timeout, mark=mark):
                reason = 'tool left the grasp' if not self.in_grasp else 'did not settle'
                if self.in_grasp and self.bridge_settles and self.bridge.deltas < mark[1]:
                    # a bridge that is not active drops deltas: say so, not just 'settle'
                    reason = 'the arm bridge took no delta (is it active?)'
                self._mark('discard', sequence=sequence, reason=reason)
                self.counts['discarded_sequences'] += 1
                self.counts['kept'] -= kept
                return
            kept += 1
            self.counts['kept'] += 1
        self._record_observation('observation', sequence=sequence, step=length)
        self._progress()

    def _send(self, action, sequence, step, source):
        action = self.space.clamp(action)
        width, delta = action_to_commands(action, self.get_clock().now().nanoseconds)
        self._mark('action', sequence=sequence, step=step, source=source,
                   action=[float(a) for a in action])
        self._pub[contract.GRIPPER_WIDTH_CMD.name].publish(width)
        self._pub[contract.CARTESIAN_DELTA_CMD.name].publish(delta)
        self._write(contract.GRIPPER_WIDTH_CMD.name, serialize_message(width))
        self._write(contract.CARTESIAN_DELTA_CMD.name, serialize_message(delta))

    def _progress(self):
        # one line per sequence: a steady cadence of `sequence_length` transitions
        elapsed = time.monotonic() - self._started
        kept = self.counts['kept']
        rate = kept / max(elapsed, 1e-9)
        left = f'{max(self.target - kept, 0) / rate:.0f} s' if rate > 0 else 'unknown'
        print(f'collector: {kept}/{self.target} transitions, {rate:.2f}/s, '
              f'{self.counts["discarded_sequences"]} sequences discarded, '
              f'{elapsed:.0f} s elapsed, about {left} left', flush=True)

    def _publish_diagnostics(self):
        values = {**self.counts, 'target': self.target,
                  'settled from': 'arm_bridge' if self.bridge_settles else 'streams',
                  **self.health.values()}
        self._pub[contract.DIAGNOSTICS.name].publish(diagnostic_array(
            [diagnostic_status('collector', OK, self.state, values, 'collector')],
            self.get_clock().now().nanoseconds))

    def destroy_node(self):
        self.writer.close()
        super().destroy_node()


def run_collection(node):
    """Collect with a `Collector` node until its target; print the outcome."""
    counts = node.run()
    print(f'collector: done, {counts["kept"]} transitions in {node.bag_path}', flush=True)


def main(argv=None):
    parse_node_args('collector', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(Collector, argv, run=run_collection, errors=(CollectionStopped,))


if __name__ == '__main__':
    raise SystemExit(main())
