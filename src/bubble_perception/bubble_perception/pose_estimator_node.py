"""`pose_estimator`: imprint + wrench + tool model -> tool pose, contact flag, markers.

For each imprint cloud, fits the tool model by ICP (`fast` closest-point field by
default), decides contact from the wrench and projects the pose onto the table or board
(the calibration's `surface`), and publishes /tool/pose (grasp frame), /tool/in_contact
and RViz markers on ~/markers. The previous estimate's axis resolves which way the tool
points. The wrench and grasp pose used are the buffered ones nearest the imprint's stamp;
if none lies within `max_input_age` of it, the imprint is dropped (counted on
/diagnostics).
"""

import bisect
from collections import deque
import math
import time

from bubble_msgs_py import contract, decoders
from bubble_msgs_py.calibration import calibration_path, CalibrationError
from bubble_msgs_py.cell_limits import load_surface
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, InputHealth, OK, WARN
from bubble_msgs_py.node_runner import (contract_publishers, declare_parameters,
                                        parse_node_args, spin_node, StartupError)
from bubble_msgs_py.parameters import (DEVICE_DESCRIPTION, DEVICE_PATTERN, ParameterSpec,
                                       SEED_RANGE)
from bubble_msgs_py.pose import matrix_to_pose_stamped
from bubble_msgs_py.stamp import make_header, time_to_ns
from bubble_msgs_py.subscription import subscribe_decoded
from bubble_perception.device import describe_device, resolve_device
from bubble_perception.icp import IcpParams
from bubble_perception.imprint import ImprintParams
from bubble_perception.pose_estimation import (AxisPrior, MODES, PoseEstimator,
                                               PoseEstimatorParams)
from geometry_msgs.msg import Point
import numpy as np
from rclpy.node import Node
from std_msgs.msg import Bool, ColorRGBA
import torch
from visualization_msgs.msg import Marker, MarkerArray

# The estimator is built from them when a tool model arrives, except max_input_age,
# which is read for every imprint.
PARAMETERS = [
    ParameterSpec('mode', 'fast', "ICP correspondences: 'fast' (closest-point field) or "
                  "'exact'", choices=MODES),
    ParameterSpec('iterations', 20, 'ICP iterations', (1, 1000)),
    ParameterSpec('start_noise_deg', math.degrees(IcpParams.init_max_angle),
                  "ICP's start: the imprint's main axis turned by a uniform random angle up "
                  "to this (deg; the paper's A.3: 20)", (0.0, 90.0)),
    ParameterSpec('min_axis_ratio', IcpParams.min_axis_ratio,
                  'an imprint whose variances differ by less than this ratio has no main '
                  "axis: ICP starts at the previous estimate's axis (0: never, the paper's "
                  'A.3)', (0.0, 1000.0)),
    ParameterSpec('contact_threshold', 1.5,
                  'force along the surface normal that means contact (N)', (0.0, 1000.0)),
    ParameterSpec('calibration_file', '',
                  "calibration YAML whose surface section is the table or board ('' = "
                  "bubble_msgs_py's)"),
    ParameterSpec('max_input_age', 0.2,
                  'largest stamp gap between the imprint and wrench/grasp pose (s)',
                  (0.0, 60.0), read_only=False),
    ParameterSpec('device', 'auto', DEVICE_DESCRIPTION, pattern=DEVICE_PATTERN),
    ParameterSpec('seed', 0, 'seeds the random ICP initialisation', SEED_RANGE),
]
MAX_POINTS = ImprintParams().max_points  # a longer cloud is thinned to the imprint's size
# the drop cause of an imprint with too few points for ICP, counted on /diagnostics
IMPRINT_TOO_SMALL = 'imprint too small (no contact with the membranes?)'
BUFFER = 200  # wrench and grasp-pose messages kept, to match imprints by stamp


class PoseEstimatorNode(Node):
    """The observation model on the contract's topics."""

    def __init__(self):
        super().__init__('pose_estimator')
        self._value = declare_parameters(self, PARAMETERS)
        try:  # at start-up: a missing GPU is one line now, not a failed tool model later
            self.device = resolve_device(self._value('device'))
        except ValueError as err:
            raise StartupError(f'bad parameter: {err}') from None
        try:
            self.surface = load_surface(calibration_path(self._value('calibration_file')))
        except CalibrationError as err:
            raise StartupError(str(err)) from None
        self.get_logger().info(f'torch device: {describe_device(self.device)} '
                               f'(device {self._value("device")!r})')
        self.health = InputHealth()
        self.estimator, self.prior = None, AxisPrior()
        self.buffers = {'wrench': deque(maxlen=BUFFER), 'grasp': deque(maxlen=BUFFER)}
        self.timings, self.estimates, self.last_rmse = {}, 0, math.nan
        for topic, cause, callback in (
                (contract.TOOL_MODEL, 'bad tool model', self._on_model),
                (contract.WRENCH, 'bad wrench', self._keep('wrench')),
                (contract.GRASP_POSE, 'bad grasp', self._keep('grasp'))):
            subscribe_decoded(self, topic, callback, self.health, cause=cause)
        # decoded after the tool-model check: without a model, an imprint is not looked at
        subscribe_decoded(self, contract.IMPRINT, self._on_imprint, self.health)
        topics = [contract.TOOL_POSE, contract.TOOL_IN_CONTACT, contract.DIAGNOSTICS]
        self.pub = contract_publishers(self, topics)
        self.markers = self.create_publisher(MarkerArray, '~/markers', 1)
        self.create_timer(1.0, self._publish_diagnostics)

    def _drop(self, cause, detail=''):
        self.health.drop(self.get_logger(), cause, detail)

    def _keep(self, key):
        def callback(msg, value):
            self.buffers[key].append((time_to_ns(msg.header.stamp), value))
        return callback

    def _nearest(self, key, stamp):
        """Return (|stamp gap| s, value) of the buffered `key` nearest `stamp`, or None."""
        buffer = self.buffers[key]
        if not buffer:
            return None
        stamps = [s for s, _ in buffer]
        i = bisect.bisect_left(stamps, stamp)
        best = min((j for j in (i - 1, i) if 0 <= j < len(buffer)),
                   key=lambda j: abs(stamps[j] - stamp))
        return abs(stamps[best] - stamp) / 1e9, buffer[best][1]

    def _on_model(self, msg, model):
        start = time.perf_counter()
        params = PoseEstimatorParams(
            mode=self._value('mode'), icp=IcpParams(
                iterations=self._value('iterations'),
                init_max_angle=math.radians(self._value('start_noise_deg')),
                min_axis_ratio=self._value('min_axis_ratio')),
            contact_threshold=self._value('contact_threshold'),
            plane_point=self.surface.as_tuples()[0], plane_normal=self.surface.as_tuples()[1])
        self.estimator = PoseEstimator(model, params, device=self.device,
                                       seed=self._value('seed'))
        self.model = model
        self.prior = AxisPrior()
        self.get_logger().info(f'tool model of {len(model)} points ready in '
                               f'{time.perf_counter() - start:.2f} s ({params.mode} ICP)')

    def _on_imprint(self, msg):
        if self.estimator is None:
            return self._drop('no tool model yet')
        try:
            points = decoders.imprint(msg)
        except ContractError as err:
            return self._drop('bad imprint', err)
        stamp = time_to_ns(msg.header.stamp)
        inputs = []
        for key in ('wrench', 'grasp'):
            nearest = self._nearest(key, stamp)
            if nearest is None:
                return self._drop(f'no {key} yet')
            gap, value = nearest
            if gap > self._value('max_input_age'):
                return self._drop(f'no {key} within max_input_age of the imprint', f'{gap:.3f} s')
            inputs.append(value)
        if len(points) < self.estimator.params.min_imprint_points:
            return self._drop(IMPRINT_TOO_SMALL)
        start = time.perf_counter()
        estimate = self._estimate(points, *inputs)
        # read back inside the timing: on CUDA the estimate is queued work until then
        transform = estimate.transform[0].cpu().numpy().astype(np.float64)
        self.timings['estimate_ms'] = (time.perf_counter() - start) * 1e3
        self.last_rmse = float(estimate.rmse[0])
        self.estimates += 1
        self.pub[contract.TOOL_POSE.name].publish(
            matrix_to_pose_stamped(transform, stamp, contract.GRASP_FRAME))
        self.pub[contract.TOOL_IN_CONTACT.name].publish(Bool(data=bool(estimate.in_contact[0])))
        self.markers.publish(self._markers(transform, points, msg.header))

    def _estimate(self, points, wrench, grasp_pose):
        if len(points) > MAX_POINTS:
            points = points[np.linspace(0, len(points) - 1, MAX_POINTS).astype(int)]
        tensor = torch.as_tensor(points, dtype=torch.float32)[None]
        mask = torch.ones(tensor.shape[:2], dtype=torch.bool)
        return self.prior.estimate(self.estimator, tensor, mask, torch.as_tensor(wrench)[None],
                                   torch.as_tensor(grasp_pose)[None])

    def _markers(self, transform, imprint, header):
        posed = self.model @ transform[:3, :3].T + transform[:3, 3]
        header = make_header(time_to_ns(header.stamp), contract.GRASP_FRAME)

        def points_marker(marker_id, ns, xyz, color):
            marker = Marker(header=header, ns=ns, id=marker_id, type=Marker.POINTS,
                            action=Marker.ADD, color=ColorRGBA(**color))
            marker.scale.x = marker.scale.y = 0.001
            marker.pose.orientation.w = 1.0
            marker.points = [Point(x=float(x), y=float(y), z=float(z))
                             for x, y, z in xyz[::4]]
            return marker
        return MarkerArray(markers=[
            points_marker(0, 'tool', posed, {'r': 0.2, 'g': 0.6, 'b': 1.0, 'a': 1.0}),
            points_marker(1, 'imprint', imprint, {'r': 1.0, 'g': 0.4, 'b': 0.1, 'a': 1.0})])

    def _publish_diagnostics(self):
        ready = self.estimator is not None
        values = {'estimates': self.estimates, 'rmse_mm': self.last_rmse * 1e3, **self.timings,
                  **self.health.values()}
        status = diagnostic_status('pose_estimator', OK if ready else WARN,
                                   'running' if ready else 'waiting for the tool model', values)
        self.pub[contract.DIAGNOSTICS.name].publish(
            diagnostic_array([status], self.get_clock().now().nanoseconds))


def main(argv=None):
    parse_node_args('pose_estimator', __doc__.split('\n')[0], PARAMETERS, argv)
    torch.set_num_threads(1)
    return spin_node(PoseEstimatorNode, argv)


if __name__ == '__main__':
    raise SystemExit(main())
