"""The arm bridge's absolute limits: which a grasp pose breaks, and a delta kept inside them.

The limits (`bubble_msgs_py.cell_limits.ArmLimits` and the `Surface`) are fixed in the base
frame: a box for the flange and one for the grasp, a plane below which no point of the
gripper goes (plus a margin), a tilt of the grasp's z from the nominal grasp's and the
grasp's whole rotation from the nominal. They bound every equilibrium the gate accepts, so
that no sequence of deltas and no number of activations walks the arm out of them.

A delta that would leave them slides along the boxes' faces and the surface where it can
(its position clamped in, its rotation kept), and otherwise is shortened to the largest
fraction of itself that stays inside. No rclpy. Poses are (4, 4) transforms in metres.
"""

from bubble_msgs_py.se3 import axis_angle_to_matrix, matrix_to_axis_angle
import numpy as np

# bisection steps that shorten a delta: the fraction kept is within 2^-30 of the largest
BISECTION_STEPS = 30
# m and rad a pose may be past a limit and still inside: the rounding of the flange <->
# grasp transforms, not a motion
TOLERANCE = 1e-9


class ArmEnvelope:
    """The limits and the mounting that relates the flange and the grasp.

    Args:
        limits: `ArmLimits`; surface: `Surface`; mounting: `ArmMounting`.
    """

    def __init__(self, limits, surface, mounting):
        self.limits, self.surface, self.mounting = limits, surface, mounting
        # the flange's origin in the grasp frame: the flange box bounds it
        self.flange_in_grasp = mounting.flange_pose(np.eye(4))[:3, 3]

    def violations(self, grasp):
        """Return what T_base_grasp (4, 4) breaks, one text per limit ([]: inside)."""
        limits, problems = self.limits, []
        flange = grasp[:3, :3] @ self.flange_in_grasp + grasp[:3, 3]
        for name, position, (low, high) in (('grasp', grasp[:3, 3], limits.grasp_box),
                                            ('flange', flange, limits.flange_box)):
            for axis, value, lo, hi in zip('xyz', position, low, high):
                if not lo - TOLERANCE <= value <= hi + TOLERANCE:
                    problems.append(f'{name} {axis} {value:.3f} m outside its box '
                                    f'[{lo:g}, {hi:g}]')
        lowest = float(np.min(self.surface.height(self.gripper_points(grasp))))
        if lowest < limits.surface_margin - TOLERANCE:
            problems.append(f'gripper {lowest * 1000:.1f} mm above the surface, under the '
                            f'{limits.surface_margin * 1000:g} mm margin')
        tilt, rotation = self.tilt(grasp), self.rotation(grasp)
        if tilt > limits.max_tilt + TOLERANCE:
            problems.append(f'tilt {np.degrees(tilt):.1f} deg beyond '
                            f'{np.degrees(limits.max_tilt):g}')
        if rotation > limits.max_rotation + TOLERANCE:
            problems.append(f'rotation {np.degrees(rotation):.1f} deg from the nominal beyond '
                            f'{np.degrees(limits.max_rotation):g}')
        return problems

    def gripper_points(self, grasp):
        """Return the gripper's points (K, 3) in the base frame for T_base_grasp."""
        return self.limits.gripper_points @ grasp[:3, :3].T + grasp[:3, 3]

    def tilt(self, grasp):
        """Return the angle (rad) between the grasp's z and the nominal grasp's z."""
        cosine = float(grasp[:3, 2] @ self.limits.nominal_rotation[:, 2])
        return float(np.arccos(np.clip(cosine, -1.0, 1.0)))

    def rotation(self, grasp):
        """Return the angle (rad) of the grasp's rotation from the nominal orientation."""
        relative = self.limits.nominal_rotation.T @ grasp[:3, :3]
        return float(np.linalg.norm(matrix_to_axis_angle(relative)))

    def slide(self, grasp):
        """Return T_base_grasp with its position clamped into the boxes and above the surface.

        The rotation is kept. The result may still break a limit (the boxes and the surface
        disagree, or the rotation itself is out): the caller checks.
        """
        limits, slid = self.limits, grasp.copy()
        offset = grasp[:3, :3] @ self.flange_in_grasp  # flange - grasp, base frame
        low = np.maximum(limits.grasp_box[0], limits.flange_box[0] - offset)
        high = np.minimum(limits.grasp_box[1], limits.flange_box[1] - offset)
        slid[:3, 3] = np.clip(grasp[:3, 3], low, np.maximum(low, high))
        lowest = float(np.min(self.surface.height(self.gripper_points(slid))))
        if lowest < limits.surface_margin:
            slid[:3, 3] += (limits.surface_margin - lowest) * self.surface.normal
        return slid

    def limit(self, grasp, delta):
        """Return (T_base_grasp (4, 4) after the delta, kept inside; [what it broke]).

        `grasp` must be inside the limits (the gate's invariant); `delta` (4, 4) is in the
        grasp frame. Unbroken: grasp @ delta and []. Else the slid pose where it is inside,
        or grasp @ (the largest fraction of delta that stays inside).
        """
        moved = grasp @ delta
        broken = self.violations(moved)
        if not broken:
            return moved, []
        slid = self.slide(moved)
        if not self.violations(slid):
            return slid, broken
        translation, turn = delta[:3, 3], matrix_to_axis_angle(delta[:3, :3])
        inside, outside = 0.0, 1.0
        for _ in range(BISECTION_STEPS):
            middle = (inside + outside) / 2
            if self.violations(grasp @ scaled_delta(translation, turn, middle)):
                outside = middle
            else:
                inside = middle
        return grasp @ scaled_delta(translation, turn, inside), broken


def scaled_delta(translation, turn, fraction):
    """Return the delta (4, 4) of `fraction` of a translation (3,) m and a turn (3,) rad."""
    partial = np.eye(4)
    partial[:3, :3] = axis_angle_to_matrix(turn * fraction)
    partial[:3, 3] = translation * fraction
    return partial
