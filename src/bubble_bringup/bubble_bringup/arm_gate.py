"""The arm bridge's core: the commanded equilibrium and the safety gate in front of it.

No rclpy: `arm_bridge_node` feeds it the driver's measurements and the controller's deltas
as arrays, and publishes what it returns.

Frames and units: poses are homogeneous transforms (4, 4) in metres: T_base_flange
(measured, and the commanded equilibrium), T_base_grasp = T_base_flange @ T_flange_grasp.
Wrenches are (6,): force (N) then torque (N m). Times are seconds.

The equilibrium is what a delta moves (see `bubble_msgs_py.contract`): on activation it is
the measured pose; a delta D in the grasp frame takes the grasp equilibrium E to E @ D,
after the step bound (D's translation and rotation scaled down to `max_step` and
`max_step_rotation`) and the absolute limits of the calibration (`arm_limits`: boxes for
the flange and the grasp, the surface, tilt and rotation, fixed in the base frame). A
delta stamped more than `command_timeout` ago, or more than `FUTURE_TOLERANCE_S` ahead, is
refused.

While active, each of these holds: a contact wrench (the sensor's, less its offset and the
payload's weight: `wrench_compensation`) beyond `max_force` or `max_torque`, checked on
every wrench message, in order or not; no fresh measured pose or wrench for
`state_timeout` s (the deadman); the measured pose jumping by more than `max_pose_jump`
between two messages (a driver restart, the arm moved by hand); the target and the
measured flange further apart than `max_tracking_error` for `tracking_timeout` s. A hold
keeps its cause, refuses deltas until a new activation, and follows the arm: its
equilibrium and target are the measured pose at every message, never the pose of the
moment it held, so nothing snaps back when the driver resumes.

The command the driver gets follows the equilibrium without jumps: the `pose` backend's
target moves toward it at most `max_linear_speed` and `max_angular_speed`; the `twist`
backend's velocity is `twist_gain` times the measured pose's error, within the same limits.
Held, the pose backend's target is the fresh measured pose (none while the measurements are
stale: a driver holds its last target, itself a measured pose), and the twist is zero.
"""

from dataclasses import dataclass, field
import math

from bubble_bringup.arm_limits import scaled_delta
from bubble_bringup.wrench_compensation import WrenchCompensation
from bubble_msgs_py.parameters import parameter
from bubble_msgs_py.se3 import axis_angle_to_matrix, matrix_to_axis_angle
import numpy as np

# s: a delta stamped further ahead of the bridge's clock is refused; the controller and the
# bridge share the cell computer's clock, so a stamp ahead of it is bogus, and taken it
# would make every later delta look out of order
FUTURE_TOLERANCE_S = 0.1

# the driver interfaces the arm bridge commands: a target pose, or a twist
BACKENDS = ('pose', 'twist')


@dataclass(frozen=True)
class GateLimits:
    """The gate's limits and the interpolation's speeds: arm_bridge's ROS parameters."""

    max_force: float = field(default=25.0, metadata=parameter(
        'hold when the contact force at the grasp exceeds it (N)', (0.0, 1000.0)))
    max_torque: float = field(default=2.5, metadata=parameter(
        'hold when the contact torque at the grasp exceeds it (N m)', (0.0, 100.0)))
    state_timeout: float = field(default=0.25, metadata=parameter(
        'deadman: hold when no measured pose or wrench arrived for this long (s)', (0.01, 5.0)))
    command_timeout: float = field(default=1.0, metadata=parameter(
        'a delta stamped longer ago than this is stale and dropped (s)', (0.01, 10.0)))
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
    max_pose_jump: float = field(default=0.03, metadata=parameter(
        'hold when the measured flange moves more than this between two poses (m)',
        (0.001, 1.0)))
    max_pose_jump_rotation: float = field(default=0.3, metadata=parameter(
        'hold when the measured flange turns more than this between two poses (rad)',
        (0.001, 3.15)))
    max_tracking_error: float = field(default=0.05, metadata=parameter(
        'hold when the target and the measured flange are further apart (m) for '
        "tracking_timeout: above max_force over the stiffness of the arm's impedance",
        (0.001, 1.0)))
    max_tracking_rotation: float = field(default=0.5, metadata=parameter(
        'the same for their rotation apart (rad)', (0.001, 3.15)))
    tracking_timeout: float = field(default=1.0, metadata=parameter(
        'how long the target and the measured flange may stay apart (s)', (0.01, 30.0)))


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
    return scaled_delta(translation, rotation, scale), True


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
        envelope: the `ArmEnvelope` of the calibration's limits and surface.
        payload: the `Payload` below the force sensor.
    """

    def __init__(self, limits, mounting, envelope, payload):
        self.limits = limits
        self.mounting = mounting
        self.envelope = envelope
        self.compensation = WrenchCompensation(payload, mounting)
        self.active, self.hold_cause = False, None
        self.measured, self.wrench = None, None  # T_base_flange; (6,) contact at the grasp
        self.measured_at, self.wrench_at = -math.inf, -math.inf  # arrival times (s)
        self.measured_stamp, self.speed = None, math.inf  # s; m/s of the measured grasp
        self.equilibrium, self.target = None, None
        self.apart_since = None  # when the target and the measured flange parted (s)

    def grasp_pose(self, flange_pose):
        """Return T_base_grasp (4, 4) of a T_base_flange."""
        return self.mounting.grasp_pose(flange_pose)

    def flange_pose(self, grasp_pose):
        """Return T_base_flange (4, 4) of a T_base_grasp."""
        return self.mounting.flange_pose(grasp_pose)

    @property
    def holding(self):
        """Whether the gate is active and held."""
        return self.active and self.hold_cause is not None

    @property
    def commanding(self):
        """Whether the gate is active and not held: what a new hold would stop."""
        return self.active and self.hold_cause is None

    def measure_pose(self, flange_pose, stamp, now):
        """Take the driver's T_base_flange stamped `stamp`, arrived at `now` (s).

        Returns T_base_grasp (4, 4), for `/arm/grasp_pose`. While active, a jump beyond
        `max_pose_jump` from the last measured pose holds.
        """
        flange_pose = np.asarray(flange_pose, dtype=np.float64)
        grasp = self.grasp_pose(flange_pose)
        if self.measured is not None:
            moved = float(np.linalg.norm(flange_pose[:3, 3] - self.measured[:3, 3]))
            turned = float(np.linalg.norm(rotation_error(flange_pose, self.measured)))
            if self.commanding and (
                    moved > self.limits.max_pose_jump
                    or turned > self.limits.max_pose_jump_rotation):
                self._hold(f'pose jump: the measured flange moved {moved * 1000:.0f} mm and '
                           f'{math.degrees(turned):.0f} deg between two poses (a driver '
                           'restart, or the arm moved by hand)')
            if stamp > self.measured_stamp:
                previous = self.grasp_pose(self.measured)[:3, 3]
                self.speed = np.linalg.norm(grasp[:3, 3] - previous) / (
                    stamp - self.measured_stamp)
        self.measured, self.measured_stamp, self.measured_at = flange_pose, stamp, now
        if self.hold_cause is not None or not self.active:
            self._reset_to_measured()
        return grasp

    def measure_wrench(self, sensor_wrench, now, in_order=True):
        """Take the driver's wrench (6,) in the sensor frame, arrived at `now` (s).

        Returns the contact wrench (6,) at the grasp frame, for `/arm/wrench`. While
        active, one beyond the limits holds at once, whether `in_order` or not; only one in
        order is the measurement (the deadman's and the next activation's).
        """
        contact = self.compensation.contact(sensor_wrench, self.measured)
        at_grasp = self.mounting.grasp_wrench(contact)
        if in_order:
            self.wrench, self.wrench_at = at_grasp, now
        over = _over_limit(at_grasp, self.limits)
        if over and self.commanding:
            self._hold(f'wrench limit: {over}' + ('' if in_order else ' (out of order)'))
        return at_grasp

    def check_unframed_wrench(self, wrench, frame):
        """Hold on a wrench (6,) stamped in another frame than the sensor's, if beyond a limit.

        Its frame is unknown, so its force and torque are checked as they stand: the force's
        size is the same in any frame; the torque is about an unknown point.
        """
        over = _over_limit(np.asarray(wrench, dtype=np.float64), self.limits)
        if over and self.commanding:
            self._hold(f'wrench limit: {over} (a wrench in frame {frame!r})')

    def stale(self, now):
        """Return why the measurements are stale at `now` (s), or ''."""
        timeout = self.limits.state_timeout
        for what, at in (('pose', self.measured_at), ('wrench', self.wrench_at)):
            if now - at > timeout:
                age = 'never' if at == -math.inf else f'for {now - at:.2f} s'
                return f'no measured {what} {age}'
        return ''

    def activate(self, now):
        """Follow deltas from the measured pose; raise GateError if it cannot.

        It cannot without fresh measurements, with a wrench beyond the limits, or with the
        measured pose outside the absolute limits (move the arm in first).
        """
        why = self.stale(now) or (_over_limit(self.wrench, self.limits)
                                  if self.wrench is not None else '')
        if not why:
            outside = self.envelope.violations(self.grasp_pose(self.measured))
            why = f'the measured pose is outside the limits: {"; ".join(outside)}' if (
                outside) else ''
        if why:
            raise GateError(f'cannot activate: {why}')
        self.active, self.hold_cause, self.apart_since = True, None, None
        self._reset_to_measured()

    def deactivate(self):
        """Hold for good: return the last target (4, 4), the measured pose, or None."""
        self.active = False
        self._reset_to_measured()
        return self.target

    def tare(self, readings):
        """Zero the sensor's offset with `readings` [(sensor wrench, T_base_flange)]; return it.

        Raises:
            GateError: while the gate commands the arm (active and not held): a contact
                taken for the offset would hide that much force.
        """
        if self.commanding:
            raise GateError('cannot tare while commanding the arm: deactivate first')
        return self.compensation.tare(readings)

    def _hold(self, cause):
        self.hold_cause = cause
        self._reset_to_measured()

    def _reset_to_measured(self):
        if self.measured is not None:
            self.equilibrium, self.target = self.measured.copy(), self.measured.copy()

    def fresh_command(self, age):
        """Return whether a delta stamped `age` s ago is neither stale nor from the future."""
        return -FUTURE_TOLERANCE_S <= age <= self.limits.command_timeout

    def command(self, delta, age):
        """Move the equilibrium by a delta (4, 4) in the grasp frame, stamped `age` s ago.

        Returns the bounds that applied ('step bound', 'limits: <what the delta broke>'),
        for the counts.

        Raises:
            Refused: inactive, held, or a stale or future-stamped delta; nothing moves.
        """
        if not self.active:
            raise Refused('inactive')
        if self.hold_cause is not None:
            raise Refused('held')
        if age > self.limits.command_timeout:
            raise Refused('stale command')
        if age < -FUTURE_TOLERANCE_S:
            raise Refused('future-stamped command')
        limits = self.limits
        delta, scaled = bound_delta(delta, limits.max_step, limits.max_step_rotation)
        grasp, broken = self.envelope.limit(self.grasp_pose(self.equilibrium), delta)
        self.equilibrium = self.flange_pose(grasp)
        bounds = ['step bound'] if scaled else []
        return bounds + ([f'limits: {"; ".join(broken)}'] if broken else [])

    def tick(self, now, dt):
        """Advance `dt` s at `now`: the deadman and the tracking watchdog, then the commands.

        Returns (target T_base_flange (4, 4) or None, twist (6,): m/s then rad/s in the
        base frame), or None while inactive. Held, the target is the measured pose while it
        is fresh, else None (send nothing), and the twist zero.
        """
        if not self.active:
            return None
        limits = self.limits
        if self.hold_cause is None:
            stale = self.stale(now)
            why = f'deadman: {stale}' if stale else self._tracking(now)
            if why:
                self._hold(why)
        if self.hold_cause is not None:
            self._reset_to_measured()
            return (None if self.stale(now) else self.target), np.zeros(6)
        self.target = step_toward(self.target, self.equilibrium, limits.max_linear_speed * dt,
                                  limits.max_angular_speed * dt)
        linear = limits.twist_gain * (self.equilibrium[:3, 3] - self.measured[:3, 3])
        angular = limits.twist_gain * rotation_error(self.equilibrium, self.measured)
        scale = min(_fraction(np.linalg.norm(linear), limits.max_linear_speed),
                    _fraction(np.linalg.norm(angular), limits.max_angular_speed))
        return self.target, np.concatenate([linear, angular]) * scale

    def _tracking(self, now):
        """Return the tracking watchdog's cause at `now` (s), or ''."""
        limits = self.limits
        apart = float(np.linalg.norm(self.target[:3, 3] - self.measured[:3, 3]))
        turned = float(np.linalg.norm(rotation_error(self.target, self.measured)))
        if apart <= limits.max_tracking_error and turned <= limits.max_tracking_rotation:
            self.apart_since = None
            return ''
        if self.apart_since is None:
            self.apart_since = now
        if now - self.apart_since < limits.tracking_timeout:
            return ''
        return (f'tracking error: the target and the measured flange {apart * 1000:.0f} mm and '
                f'{math.degrees(turned):.0f} deg apart for {now - self.apart_since:.2f} s')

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


def _over_limit(wrench, limits):
    """Return why a wrench (6,) is beyond the limits, or ''."""
    force, torque = np.linalg.norm(wrench[:3]), np.linalg.norm(wrench[3:])
    if force > limits.max_force:
        return f'force {force:.1f} N > {limits.max_force:g} N'
    if torque > limits.max_torque:
        return f'torque {torque:.2f} N m > {limits.max_torque:g} N m'
    return ''
