"""The arm bridge's core: the commanded equilibrium and the safety gate in front of it.

No rclpy: `arm_bridge_node` feeds it the driver's measurements and the controller's deltas
as arrays, and publishes what it returns.

Frames and units: poses are homogeneous transforms (4, 4) in metres: T_base_flange
(measured, and the commanded equilibrium), T_base_grasp = T_base_flange @ T_flange_grasp.
Wrenches are (6,): force (N) then torque (N m). Times are seconds.

The equilibrium is what a delta moves (see `bubble_msgs_py.contract`): on activation it is
the measured pose; a delta D in the grasp frame takes the grasp equilibrium E to E @ D,
after the step bound (D's translation and rotation scaled down to `max_step` and
`max_step_rotation`) and the workspace box (E's position clamped to `workspace_*` half-sizes
about the grasp position at activation, in the base frame). While active, a measured wrench
beyond `max_force` or `max_torque`, or no fresh measured pose or wrench for
`state_timeout` s (the deadman), holds: the equilibrium goes back to the measured pose and
deltas are refused until a new activation. Every hold keeps its cause.

The command the driver gets follows the equilibrium without jumps: the `pose` backend's
target moves toward it at most `max_linear_speed` and `max_angular_speed`; the `twist`
backend's velocity is `twist_gain` times the measured pose's error, within the same limits,
and zero while held, inactive or stale.
"""

from dataclasses import dataclass, field
import math

from bubble_msgs_py.parameters import parameter
from bubble_msgs_py.se3 import axis_angle_to_matrix, matrix_to_axis_angle
import numpy as np

# the driver interfaces the arm bridge commands: a target pose, or a twist
BACKENDS = ('pose', 'twist')


@dataclass(frozen=True)
class GateLimits:
    """The gate's limits and the interpolation's speeds: arm_bridge's ROS parameters."""

    max_force: float = field(default=25.0, metadata=parameter(
        'hold when the measured force at the grasp exceeds it (N)', (0.0, 1000.0)))
    max_torque: float = field(default=2.5, metadata=parameter(
        'hold when the measured torque at the grasp exceeds it (N m)', (0.0, 100.0)))
    state_timeout: float = field(default=0.25, metadata=parameter(
        'deadman: hold when no measured pose or wrench arrived for this long (s)', (0.01, 5.0)))
    command_timeout: float = field(default=1.0, metadata=parameter(
        'a delta stamped longer ago than this is stale and dropped (s)', (0.01, 10.0)))
    workspace_x: float = field(default=0.15, metadata=parameter(
        'workspace box half-size along base x, about the grasp at activation (m)', (0.0, 2.0)))
    workspace_y: float = field(default=0.15, metadata=parameter(
        'workspace box half-size along base y (m)', (0.0, 2.0)))
    workspace_z: float = field(default=0.1, metadata=parameter(
        'workspace box half-size along base z (m)', (0.0, 2.0)))
    max_step: float = field(default=0.05, metadata=parameter(
        'largest translation of one delta (m)', (0.0, 0.5)))
    max_step_rotation: float = field(default=0.6, metadata=parameter(
        'largest rotation of one delta (rad)', (0.0, 3.15)))
    max_linear_speed: float = field(default=0.1, metadata=parameter(
        'top speed of the commanded flange (m/s)', (0.001, 2.0)))
    max_angular_speed: float = field(default=1.0, metadata=parameter(
        'top angular speed of the commanded flange (rad/s)', (0.01, 10.0)))
    twist_gain: float = field(default=2.0, metadata=parameter(
        'twist backend: velocity per unit of pose error (1/s)', (0.01, 100.0)))
    settle_tolerance: float = field(default=0.002, metadata=parameter(
        'settled: measured grasp within this of the equilibrium (m)', (0.0, 0.1)))
    settle_rotation_tolerance: float = field(default=0.02, metadata=parameter(
        'settled: within this rotation of the equilibrium (rad)', (0.0, 1.0)))
    settle_speed: float = field(default=0.005, metadata=parameter(
        'settled: measured grasp slower than this (m/s)', (0.0, 1.0)))


class GateError(Exception):
    """The gate cannot do what was asked (activate without measurements); the text says why."""


class Refused(Exception):
    """A delta the gate does not apply; the text is the cause, for the counts."""


def rotation_error(goal, current):
    """Return the axis-angle (3,) rad that turns `current` into `goal`, in the base frame."""
    return matrix_to_axis_angle(goal[:3, :3] @ current[:3, :3].T)


def bound_delta(delta, max_step, max_rotation):
    """Return (delta (4, 4) scaled into the step bound, whether it was scaled).

    Translation and rotation are scaled by one factor, so a bounded delta is the same
    motion, shorter.
    """
    translation, rotation = delta[:3, 3], matrix_to_axis_angle(delta[:3, :3])
    scale = min(1.0, _fraction(np.linalg.norm(translation), max_step),
                _fraction(np.linalg.norm(rotation), max_rotation))
    if scale >= 1.0:
        return delta, False
    bounded = np.eye(4)
    bounded[:3, :3] = axis_angle_to_matrix(rotation * scale)
    bounded[:3, 3] = translation * scale
    return bounded, True


def step_toward(current, goal, max_translation, max_rotation):
    """Return the pose (4, 4) one bounded step from `current` toward `goal`.

    At most `max_translation` m and `max_rotation` rad: position along the line, rotation
    along the geodesic, one fraction of both.
    """
    offset, turn = goal[:3, 3] - current[:3, 3], rotation_error(goal, current)
    fraction = min(1.0, _fraction(np.linalg.norm(offset), max_translation),
                   _fraction(np.linalg.norm(turn), max_rotation))
    pose = np.eye(4)
    pose[:3, :3] = axis_angle_to_matrix(turn * fraction) @ current[:3, :3]
    pose[:3, 3] = current[:3, 3] + offset * fraction
    return pose


def _fraction(length, limit):
    return 1.0 if length <= limit else limit / length


class ArmGate:
    """The equilibrium, the gate and both backends' commands; see the module docstring.

    Args:
        limits: `GateLimits`.
        mounting: the `ArmMounting` (T_flange_grasp, T_sensor_grasp) of the calibration's
            `arm` section.
    """

    def __init__(self, limits, mounting):
        self.limits = limits
        self.mounting = mounting
        self.active, self.hold_cause = False, None
        self.measured, self.wrench = None, None  # T_base_flange; (6,) at the grasp
        self.measured_at, self.wrench_at = -math.inf, -math.inf  # arrival times (s)
        self.measured_stamp, self.speed = None, math.inf  # s; m/s of the measured grasp
        self.equilibrium, self.target, self.centre = None, None, None

    def grasp_pose(self, flange_pose):
        """Return T_base_grasp (4, 4) of a T_base_flange."""
        return self.mounting.grasp_pose(flange_pose)

    def flange_pose(self, grasp_pose):
        """Return T_base_flange (4, 4) of a T_base_grasp."""
        return self.mounting.flange_pose(grasp_pose)

    def measure_pose(self, flange_pose, stamp, now):
        """Take the driver's T_base_flange stamped `stamp`, arrived at `now` (s).

        Returns T_base_grasp (4, 4), for `/arm/grasp_pose`.
        """
        flange_pose = np.asarray(flange_pose, dtype=np.float64)
        grasp = self.grasp_pose(flange_pose)
        if self.measured is not None and stamp > self.measured_stamp:
            moved = np.linalg.norm(grasp[:3, 3] - self.grasp_pose(self.measured)[:3, 3])
            self.speed = moved / (stamp - self.measured_stamp)
        self.measured, self.measured_stamp, self.measured_at = flange_pose, stamp, now
        return grasp

    def measure_wrench(self, sensor_wrench, now):
        """Take the driver's wrench (6,) in the sensor frame, arrived at `now` (s).

        Returns the wrench (6,) at the grasp frame, for `/arm/wrench`. While active, one
        beyond the limits holds at once.
        """
        self.wrench = self.mounting.grasp_wrench(sensor_wrench)
        self.wrench_at = now
        if self.active and self.hold_cause is None:
            over = self._over_limit()
            if over:
                self._hold(f'wrench limit: {over}')
        return self.wrench

    def _over_limit(self):
        force, torque = np.linalg.norm(self.wrench[:3]), np.linalg.norm(self.wrench[3:])
        if force > self.limits.max_force:
            return f'force {force:.1f} N > {self.limits.max_force:g} N'
        if torque > self.limits.max_torque:
            return f'torque {torque:.2f} N m > {self.limits.max_torque:g} N m'
        return ''

    def stale(self, now):
        """Return why the measurements are stale at `now` (s), or ''."""
        timeout = self.limits.state_timeout
        for what, at in (('pose', self.measured_at), ('wrench', self.wrench_at)):
            if now - at > timeout:
                age = 'never' if at == -math.inf else f'for {now - at:.2f} s'
                return f'no measured {what} {age}'
        return ''

    def activate(self, now):
        """Follow deltas from the measured pose; raise GateError if the arm is not measured."""
        why = self.stale(now) or (self._over_limit() if self.wrench is not None else '')
        if why:
            raise GateError(f'cannot activate: {why}')
        self.active, self.hold_cause = True, None
        self._reset_to_measured()
        self.centre = self.grasp_pose(self.measured)[:3, 3].copy()

    def deactivate(self):
        """Hold for good: return the last target (4, 4), the measured pose, or None."""
        self.active = False
        self._reset_to_measured()
        return self.target

    def _hold(self, cause):
        self.hold_cause = cause
        self._reset_to_measured()

    def _reset_to_measured(self):
        if self.measured is not None:
            self.equilibrium, self.target = self.measured.copy(), self.measured.copy()

    def command(self, delta, age):
        """Move the equilibrium by a delta (4, 4) in the grasp frame, stamped `age` s ago.

        Returns the bounds that applied ('step bound', 'workspace'), for the counts.

        Raises:
            Refused: inactive, held, or a stale delta; nothing moves.
        """
        if not self.active:
            raise Refused('inactive')
        if self.hold_cause is not None:
            raise Refused('held')
        if age > self.limits.command_timeout:
            raise Refused('stale command')
        limits = self.limits
        delta, scaled = bound_delta(delta, limits.max_step, limits.max_step_rotation)
        grasp = self.grasp_pose(self.equilibrium) @ delta
        half = np.array([limits.workspace_x, limits.workspace_y, limits.workspace_z])
        inside = np.clip(grasp[:3, 3], self.centre - half, self.centre + half)
        clamped = bool(np.any(inside != grasp[:3, 3]))
        grasp[:3, 3] = inside
        self.equilibrium = self.flange_pose(grasp)
        return [name for name, applied in (('step bound', scaled), ('workspace', clamped))
                if applied]

    def tick(self, now, dt):
        """Advance `dt` s at `now`: the deadman, then the backends' commands.

        Returns (target T_base_flange (4, 4), twist (6,): m/s then rad/s in the base frame),
        or None while inactive.
        """
        if not self.active:
            return None
        limits = self.limits
        if self.hold_cause is None:
            why = self.stale(now)
            if why:
                self._hold(f'deadman: {why}')
        if self.hold_cause is not None:
            return self.target, np.zeros(6)
        self.target = step_toward(self.target, self.equilibrium, limits.max_linear_speed * dt,
                                  limits.max_angular_speed * dt)
        linear = limits.twist_gain * (self.equilibrium[:3, 3] - self.measured[:3, 3])
        angular = limits.twist_gain * rotation_error(self.equilibrium, self.measured)
        scale = min(_fraction(np.linalg.norm(linear), limits.max_linear_speed),
                    _fraction(np.linalg.norm(angular), limits.max_angular_speed))
        return self.target, np.concatenate([linear, angular]) * scale

    def settled(self, now):
        """Return whether the arm is still, measured fresh, and at its equilibrium if active."""
        limits = self.limits
        if self.stale(now) or self.speed > limits.settle_speed:
            return False
        if self.equilibrium is None or not self.active:
            return True
        grasp, goal = self.grasp_pose(self.measured), self.grasp_pose(self.equilibrium)
        return bool(np.linalg.norm(goal[:3, 3] - grasp[:3, 3]) <= limits.settle_tolerance
                    and np.linalg.norm(rotation_error(goal, grasp))
                    <= limits.settle_rotation_tolerance)
