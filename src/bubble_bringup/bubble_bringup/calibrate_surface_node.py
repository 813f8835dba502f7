"""`calibrate_surface`: measure the table with the grasped tool and write it into a calibration.

    ros2 run bubble_bringup calibrate_surface --ros-args -p out_file:=/path/calibration.yaml
        [-p calibration_file:=...] [-p points:=3] [-p spacing:=0.04] [-p force:=true]

With the cell running (the drivers, the bridges active, `deformation` and `pose_estimator`)
and a tool in the grasp, it probes the surface (bubble_bringup.surface_probe): lifts the
tool, moves it along the surface within the grasp plane and lowers it 1 mm per command,
one settled observation each, until the wrench shows contact, at `points` places; the
contact is the grasp's place plus the tool's tip below it, averaged from pose estimates
taken still at the top of each probe. Its commands are the
controller's (/gripper/width_cmd, holding the measured width, and
/arm/cartesian_delta_cmd), so the arm bridge's gate and limits hold them as they hold the
controller's; nothing else should command meanwhile (deactivate the controller). Then it
fits the plane, prints it, and writes the calibration in use (`calibration_file`) with
that surface to `out_file`. It never writes over an existing file, the calibration in use
above all, unless `force` is true; it refuses before any motion. Ends with status 0 once
written, or 1 and one line that says why.
"""

import math
from pathlib import Path
import time

from bubble_bringup.surface_probe import (fit_surface, ProbeError, ProbeSettings,
                                          SurfaceProbe, write_surface)
from bubble_msgs_py import contract
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.calibration import calibration_path, CalibrationError
from bubble_msgs_py.cell_limits import load_surface
from bubble_msgs_py.health import InputHealth
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import (declare_parameters, parse_node_args, spin_node,
                                        spin_until, StartupError)
from bubble_msgs_py.parameters import (dataclass_from_parameters, dataclass_parameters,
                                       ParameterSpec)
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.settle import SettleDetector
from bubble_msgs_py.subscription import subscribe_decoded
import numpy as np
from rclpy.node import Node

PARAMETERS = dataclass_parameters(ProbeSettings) + [
    ParameterSpec('out_file', '', 'where to write the calibration with the measured surface '
                  '(required)'),
    ParameterSpec('force', False, 'write over an existing out_file, even the calibration in '
                  'use'),
    ParameterSpec('calibration_file', '', "the calibration in use: its surface is the probe's "
                  "prior (its normal is 'down'), the rest is copied ('' = bubble_msgs_py's)"),
    ParameterSpec('settle_timeout', 20.0, 's to wait for the cell to settle after a command',
                  (0.1, 600.0)),
]
INPUTS = {'grasp_pose': contract.GRASP_POSE, 'wrench': contract.WRENCH,
          'width': contract.GRIPPER_WIDTH, 'tool_pose': contract.TOOL_POSE,
          'tool_model': contract.TOOL_MODEL}
STARTUP_TIMEOUT_S = 30.0


class CalibrateSurface(Node):
    """The probe's wiring: inputs in, the probe's moves out as the controller's commands."""

    def __init__(self):
        super().__init__('calibrate_surface')
        self.param = declare_parameters(self, PARAMETERS)
        self.settings = dataclass_from_parameters(ProbeSettings, self.param)
        self.source = calibration_path(self.param('calibration_file'))
        self.out = self.param('out_file')
        if not self.out:
            raise StartupError('out_file: say where to write the measured calibration')
        if Path(self.out).exists() and not self.param('force'):
            in_use = Path(self.out).resolve() == Path(self.source).resolve()
            raise StartupError(f'{self.out} exists' + (', the calibration in use' if in_use
                                                       else '') + ': set force to replace it')
        try:
            self.prior = load_surface(self.source)
        except CalibrationError as err:
            raise StartupError(str(err)) from None
        self.health = InputHealth()
        self.latest, self.arrival = {}, {}
        self.settle = SettleDetector()
        for key, topic in INPUTS.items():
            subscribe_decoded(self, topic, lambda msg, value, k=key: self._on_input(k, value),
                              self.health, cause=f'bad {key}')
        self.pub = {topic.name: self.create_publisher(message_class(topic.msg_type),
                                                      topic.name, to_rclpy(topic.qos))
                    for topic in (contract.GRIPPER_WIDTH_CMD, contract.CARTESIAN_DELTA_CMD)}

    def _on_input(self, key, value):
        self.latest[key], self.arrival[key] = value, time.monotonic()
        self.settle.received(key, self.get_clock().now().nanoseconds, value)

    def spin_until(self, predicate, timeout, what):
        """Spin until `predicate()`; ProbeError naming `what` after `timeout` s."""
        spin_until(self, predicate, timeout, what, ProbeError)

    def probe(self):
        """Run the probe to its last contact; return the `SurfaceFit`."""
        self.spin_until(lambda: INPUTS.keys() <= self.latest.keys(), STARTUP_TIMEOUT_S,
                        'input on ' + ', '.join(t.name for t in INPUTS.values()))
        probe = SurfaceProbe(self.latest['tool_model'], self.prior, self.settings)
        width = self.latest['width']
        spacing_mm = 1e3 * self.settings.spacing
        self.get_logger().info(f'probing {self.settings.points} places {spacing_mm:.0f} mm '
                               f'apart, from the surface of {self.source}')
        reported = 0
        while True:
            move = probe.observe(self.latest['grasp_pose'], self.latest['wrench'],
                                 self.latest['tool_pose'])
            if len(probe.contacts) > reported:
                reported = len(probe.contacts)
                self.get_logger().info(f'contact {reported}: '
                                       f'{np.round(probe.contacts[-1], 4).tolist()} m')
            if move is None:
                break
            commanded = self.get_clock().now().nanoseconds
            width_msg, delta = action_to_commands([width, move.dy, move.dz, 0.0], commanded)
            self.pub[contract.GRIPPER_WIDTH_CMD.name].publish(width_msg)
            self.pub[contract.CARTESIAN_DELTA_CMD.name].publish(delta)
            self.spin_until(lambda: self.settle.settled_since(commanded),
                            self.param('settle_timeout'),
                            'settled cell after a command (is the arm bridge active?)')
            settled = time.monotonic()
            self.spin_until(lambda: self.arrival['tool_pose'] > settled,
                            self.param('settle_timeout'), 'tool pose estimate')
        return fit_surface(probe.contacts, self.prior)


def run(node):
    """Probe, fit, write, report; raise ProbeError or CalibrationError with the reason."""
    fit = node.probe()
    write_surface(node.source, node.out, fit)
    tilt = math.degrees(math.acos(min(1.0, float(fit.surface.normal @ node.prior.normal))))
    node.get_logger().info(
        f'surface: point {np.round(fit.surface.point, 4).tolist()} m, normal '
        f'{np.round(fit.surface.normal, 4).tolist()} ({tilt:.2f} deg from the prior), '
        f'contacts {1e3 * fit.rms:.2f} mm RMS off it, the {fit.observed} observed'
        + (" (the tilt across the probes is the prior's)" if fit.observed == 'line' else '')
        + f'; written to {node.out}')


def main(argv=None):
    parse_node_args('calibrate_surface', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(CalibrateSurface, argv, run=run, errors=(ProbeError, CalibrationError))


if __name__ == '__main__':
    raise SystemExit(main())
