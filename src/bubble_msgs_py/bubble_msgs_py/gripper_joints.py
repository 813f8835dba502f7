"""The gripper's finger convention: grasp width (m) <-> the driver's joint positions.

The contract speaks of the grasp width: the total gap between the two fingers, in metres
(`/gripper/width_cmd`, `/gripper/width`). Finger drivers speak of joints, in one of two
conventions:

    per finger (`per_finger=True`): each joint is one finger's travel, so the grasp width
        is twice one finger's share (one joint, the other finger mimics it) or the sum of
        both (two joints);
    total (`per_finger=False`): one joint whose position is the whole gap.

A joint reads `offset` at closed fingers (zero grasp width); the offset is given in metres
whatever the driver's unit, and the joint's position in metres grows with the width:

    per finger:  position_m = offset + width / 2      (each of the joints)
    total:       position_m = offset + width
    position = position_m * 1000 for a driver in millimetres ('mm'), position_m for 'm'.

Revolute fingers (a Robotiq-style knuckle: 0 rad open, 0.8 rad closed) take a table
instead: `joint_table` (the joint's positions, in its own unit, rad for a revolute joint)
and `width_table` (the grasp width, m, at each), both strictly monotonic, so that the map
may be inverted (closing as the angle grows) and curved; each joint is interpolated
piecewise linearly to the whole grasp width, and `per_finger`, `unit` and `offset` are not
used. A position beyond the table's ends by more than `TABLE_SLACK` of its span is refused.

A measured JointState becomes a grasp width by the inverse; the fingers of a per-finger
driver must agree (within `finger_tolerance`), or the message is refused: which finger to
believe is not the bridge's guess. The gripper bridge converts live messages with it, and
the bags recorded on a cell are read through it (`bubble_msgs_py.bag.cell_bag`). This
module needs no rclpy.
"""

from dataclasses import dataclass
import math

from bubble_msgs_py.contract import ContractError
import numpy as np

# joint units per metre
UNITS = {'m': 1.0, 'mm': 1000.0}
# how far beyond its table's ends a joint may read (a fraction of the table's span): a
# knuckle reads a hair past its stops
TABLE_SLACK = 0.05
# the finger joints' names where the driver's are not given (the gripper bridge's default,
# the simulated cell's fingers)
FINGER_JOINTS = ('left_finger_joint', 'right_finger_joint')


@dataclass(frozen=True)
class FingerConvention:
    """How a driver's joints encode the grasp width; see the module docstring.

    Attributes:
        joint_names: the driver's joint names (per finger: one or two; total: one).
        per_finger: True if each joint is one finger's travel, False if one joint is the
            whole gap.
        unit: the joints' unit, 'm' or 'mm'.
        offset: m, the position of each joint at zero grasp width (closed fingers), in
            metres even for a driver in millimetres.
        min_width: m, the smallest grasp width commanded (the fingers' closed stop or
            the least the gripper is allowed).
        max_width: m, the largest grasp width commanded (the fingers' stroke).
        finger_tolerance: m, how far the grasp widths that two fingers imply may differ,
            and how far below zero a measured width may read (rounding, calibration)
            before a JointState is refused.
        joint_table, width_table: a table map, joint positions (driver's unit) and the
            grasp widths (m) at them; empty: the linear convention above.
    """

    joint_names: tuple
    per_finger: bool = True
    unit: str = 'm'
    offset: float = 0.0
    min_width: float = 0.0
    max_width: float = 0.1
    finger_tolerance: float = 0.002
    joint_table: tuple = ()
    width_table: tuple = ()

    def __post_init__(self):
        # a list from a ROS parameter becomes a tuple, so that the convention stays frozen
        for name in ('joint_names', 'joint_table', 'width_table'):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        self._check_table()
        names = self.joint_names
        if not names or any(not isinstance(n, str) or not n for n in names):
            raise ValueError(f'joint_names must be non-empty names, got {list(names)}')
        if len(set(names)) != len(names):
            raise ValueError(f'joint_names repeat a name: {list(names)}')
        if self.per_finger and len(names) > 2 and not self.joint_table:
            raise ValueError(f'per finger: one or two joints (a gripper has two fingers), '
                             f'got {len(names)}')
        if not self.per_finger and len(names) != 1:
            raise ValueError(f'total gap: exactly one joint, got {len(names)}')
        if self.unit not in UNITS:
            raise ValueError(f'unit {self.unit!r}, not one of {", ".join(UNITS)}')
        values = (self.offset, self.min_width, self.max_width, self.finger_tolerance)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f'offset, widths and tolerance must be finite, got {values}')
        if not 0.0 <= self.min_width <= self.max_width:
            raise ValueError(f'need 0 <= min_width <= max_width, got [{self.min_width}, '
                             f'{self.max_width}] m')
        if self.finger_tolerance < 0:
            raise ValueError(f'finger_tolerance {self.finger_tolerance} m is negative')

    def _check_table(self):
        joints, widths = self.joint_table, self.width_table
        if len(joints) != len(widths):
            raise ValueError(f'joint_table has {len(joints)} entries, width_table '
                             f'{len(widths)}: one width per joint position')
        if not joints:
            return
        if len(joints) < 2 or not all(math.isfinite(v) for v in (*joints, *widths)):
            raise ValueError('a finger table needs two or more finite entries')
        for name, values in (('joint_table', joints), ('width_table', widths)):
            steps = [b - a for a, b in zip(values, values[1:])]
            if not (all(d > 0 for d in steps) or all(d < 0 for d in steps)):
                raise ValueError(f'{name} {list(values)} is not strictly monotonic')
        if min(widths) < 0:
            raise ValueError(f'width_table {list(widths)} has a negative width')

    @property
    def width_range(self):
        """(low, high) m, the widths commanded: [min_width, max_width] within the table's."""
        if not self.joint_table:
            return self.min_width, self.max_width
        low = max(self.min_width, min(self.width_table))
        return low, max(low, min(self.max_width, max(self.width_table)))

    @property
    def scale(self):
        """Joint units per metre: 1 ('m') or 1000 ('mm')."""
        return UNITS[self.unit]

    @property
    def share(self):
        """The fraction of the grasp width that each joint travels: 1/2 per finger, else 1."""
        return 0.5 if self.per_finger else 1.0


@dataclass(frozen=True)
class ClampedWidth:
    """A commanded grasp width after clamping: `width` (m) and whether it was `clamped`."""

    width: float
    clamped: bool


def clamp_grasp_width(width, convention):
    """Clamp a commanded grasp width (m) into the convention's `width_range`; say if it moved.

    Raises:
        ContractError: the width is not finite (NaN is refused, never clamped).
    """
    width = float(width)
    if not math.isfinite(width):
        raise ContractError(f'grasp width must be finite, got {width}')
    low, high = convention.width_range
    clamped = min(max(width, low), high)
    return ClampedWidth(clamped, clamped != width)


def grasp_width_to_joint_positions(width, convention):
    """Return the joint positions, in the driver's unit, of a grasp width (m).

    One position per name of `convention.joint_names`, in that order (list of float).
    The width is taken as given; clamp it first (`clamp_grasp_width`).

    Raises:
        ContractError: the width is not finite.
    """
    width = float(width)
    if not math.isfinite(width):
        raise ContractError(f'grasp width must be finite, got {width}')
    if convention.joint_table:
        position = float(_interpolate(width, convention.width_table, convention.joint_table))
    else:
        position = (convention.offset + width * convention.share) * convention.scale
    return [position] * len(convention.joint_names)


def parse_finger_table(text):
    """Return [(joint position, grasp width m)] of a 'joint:width joint:width ...' text.

    '' (or only spaces) gives []: no table. Raises ValueError naming the bad pair.
    """
    pairs = []
    for item in str(text).replace(',', ' ').split():
        joint, sep, width = item.partition(':')
        try:
            if not sep:
                raise ValueError
            pairs.append((float(joint), float(width)))
        except ValueError:
            raise ValueError(f'finger_table entry {item!r} is not joint:width') from None
    return pairs


def _interpolate(value, xs, ys):
    """Piecewise-linear y at x = value of a strictly monotonic table, clamped at its ends."""
    xs, ys = list(xs), list(ys)
    if xs[0] > xs[-1]:
        xs, ys = xs[::-1], ys[::-1]
    return float(np.interp(value, xs, ys))


def _table_width(position, convention):
    """Return the grasp width (m) of one joint's position through the table."""
    joints = convention.joint_table
    low, high = min(joints), max(joints)
    slack = TABLE_SLACK * (high - low)
    if not low - slack <= position <= high + slack:
        raise ContractError(f'joint position {position} beyond the finger table '
                            f'[{low}, {high}]')
    return _interpolate(position, joints, convention.width_table)


def joint_positions_to_grasp_width(names, positions, convention):
    """Return the grasp width (m) that a JointState's joints report.

    Args:
        names: the JointState's joint names (any order; joints of no finger are ignored).
        positions: their positions (same length as `names`), in the driver's unit.
        convention: the `FingerConvention`.

    A width within `finger_tolerance` below zero reads as 0 (the offset's calibration).

    Raises:
        ContractError: names and positions of different lengths, a finger joint missing or
            named twice, a position that is not finite, fingers that disagree by more than
            `finger_tolerance`, or a width below zero by more than it.
    """
    names, positions = list(names), list(positions)
    if len(names) != len(positions):
        raise ContractError(f'joint state with {len(names)} names and {len(positions)} '
                            'positions')
    index = {}
    for i, name in enumerate(names):
        if name in convention.joint_names and name in index:
            raise ContractError(f'joint {name!r} appears twice in the joint state')
        index[name] = i
    missing = [name for name in convention.joint_names if name not in index]
    if missing:
        raise ContractError(f'joint state lacks finger joint(s) {missing}; it has {names}')
    widths = []
    for name in convention.joint_names:
        position = float(positions[index[name]])
        if not math.isfinite(position):
            raise ContractError(f'joint {name!r} at {position}')
        widths.append(_table_width(position, convention) if convention.joint_table else
                      (position / convention.scale - convention.offset) / convention.share)
    if max(widths) - min(widths) > convention.finger_tolerance:
        raise ContractError(
            f'fingers disagree: grasp widths {[round(w, 6) for w in widths]} m from '
            f'{list(convention.joint_names)}, more than {convention.finger_tolerance} m apart')
    width = sum(widths) / len(widths)
    if width < -convention.finger_tolerance:
        raise ContractError(f'grasp width {width:.6g} m below zero: is the offset '
                            f'({convention.offset} m) right?')
    return max(width, 0.0)


def gripper_command_goal(width, convention, max_effort):
    """Return (position, max_effort) of a control_msgs GripperCommand goal for a grasp width.

    gripper_action_controller drives one joint, the first of `joint_names` (a second
    finger mimics it): the goal's position is that joint's position, in the driver's
    unit. `width` (m) is taken as given (clamp it first); `max_effort` (the controller's
    effort unit, N for a linear finger joint) passes through.

    Raises:
        ContractError: the width or the effort is not finite.
    """
    max_effort = float(max_effort)
    if not math.isfinite(max_effort):
        raise ContractError(f'max_effort must be finite, got {max_effort}')
    return grasp_width_to_joint_positions(width, convention)[0], max_effort
