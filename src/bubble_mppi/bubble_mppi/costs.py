"""The task costs of the controller (appendix A.4): equation 1 plus 1e-4 x wrench MSE.

J(x_t) = L_obj_pose(q_t, q_g) + alpha_w MSE(w_t, w_g), with Q = I and R = 0.

Goals, where the paper leaves the details open (each a parameter):
- pivoting: the goal tool pose is each predicted pose turned to the goal angle about the
  grasp axis, so equation 1 measures the orientation only (the paper scores pivoting by
  the angle alone, appendix B.3). A goal that also fixed the position in hand would
  penalise every push that pivots, since a pivoting push also moves the tool in the grasp
  (bubble_experiments.pivoting_cost_check compares the two). The goal wrench is
  `PIVOTING_PRESS_FORCE` newtons from the table, pushing up.
- drawing: the marker upright on the board (its working tip, the tool frame's +z end,
  along the board's downward normal) with the tip `press` into the board under where it is;
  the goal wrench is `force` newtons from the board, pushing up.
Poses are compared in the grasp frame for pivoting and in the base frame for drawing. The
table and the board are the calibration's `surface` (a point and an upward normal in the
base frame, `bubble_msgs_py.cell_limits.Surface`; the shipped one where none is given).

Both add a penalty on predicted lift-off (`lift_off`, our choice, beside the paper's
cost): the squared height above the surface that a predicted grasp would raise the tool's
lowest point to, were the tool to stay where the latest estimate has it in the grasp. A
tool on the surface that the grasp lifts stops pivoting or drawing, and the models'
predicted wrench and imprint barely tell a lifted state from a pressed one, so nothing
else in the cost brings it back; pressing down costs nothing.
"""

from dataclasses import dataclass, field
import math

from bubble_dynamics.poses import transform_error
from bubble_msgs_py.cell_limits import shipped_surface, Surface
from bubble_msgs_py.se3 import axis_angle_to_matrix, rotation_x as rotation_x_np
from bubble_perception.contact import surface_distance
from bubble_perception.se3_torch import rotation_x
import numpy as np
import torch

WRENCH_WEIGHT = 1e-4
# The pivoting goal wrench's force from the table (N). With a goal wrench of zero, the
# wrench term (1e-4 N^-2 against equation 1's m^2, which a few degrees of pivoting move
# by 1e-5) pays the controller to lift the tool off the table wherever the predicted
# angles barely differ, and a lifted tool no longer pivots. 5 N keeps it pressed (the
# simulated grip slides in hand at 36 N; the arm bridge holds at 25 N).
PIVOTING_PRESS_FORCE = 5.0
# The drawing goal wrench's force from the board (N): enough for ink (the simulated board
# takes 0.2 N), far under the arm bridge's limit.
DRAWING_PRESS_FORCE = 2.0
# The lift-off penalty's weight, per m^2 of height (equation 1's unit): 1 mm of lift costs
# 1e-4, what 12 degrees of marker_20's pivoting error does in equation 1, so a sample that
# lifts ranks below those that keep the tool down (docs/design.md, the lift-off penalty).
LIFT_OFF_WEIGHT = 100.0


def _scalar(value, like):
    """Return a 0-d tensor of `value` on `like`'s device and dtype, made there.

    A fill on the device: torch.tensor(value, device=...) copies from the host, which on
    CUDA waits for the rollout's queued work, mid control step.
    """
    return torch.full((), value, dtype=like.dtype, device=like.device)


class SurfaceTensors:
    """A `Surface` as tensors on each device it is asked for, made there once.

    A goal's cost runs in every MPPI iteration; torch.tensor(..., device=...) copies from
    the host, which on CUDA waits for the rollout's queued work, mid control step.
    """

    def __init__(self, surface):
        self.values = (surface.point, surface.normal, upright_rotation(surface.normal))
        self.cache = {}

    def __call__(self, like):
        """Return (point (3,), upward unit normal (3,), `upright_rotation` (3, 3)).

        On `like`'s device and dtype.
        """
        key = (like.device, like.dtype)
        if key not in self.cache:
            self.cache[key] = tuple(torch.as_tensor(np.asarray(v), dtype=like.dtype,
                                                    device=like.device) for v in self.values)
        return self.cache[key]


def pressing_wrench(grasp_pose, force, normal=None):
    """Return (B, 6) goal wrenches at the grasp: `force` N from the surface, no torque.

    grasp_pose (B, 4, 4) T_base_grasp; the force is along the surface's upward `normal`
    (3,) tensor (None: the base frame's +z), expressed in the grasp frame as the measured
    wrench is.
    """
    if normal is None:
        up = torch.zeros(3, dtype=grasp_pose.dtype, device=grasp_pose.device)
        up[2] = force  # (a fill: torch.tensor of a list would be a copy from the host)
    else:
        up = normal * force
    goal_force = grasp_pose[:, :3, :3].transpose(1, 2) @ up
    return torch.cat([goal_force, torch.zeros_like(goal_force)], -1)


def lift_off(grasp_pose, current_tool_pose, points, point, normal):
    """Return (B,) the height (m, >= 0) of the tool's lowest point above the surface.

    grasp_pose (B, 4, 4) T_base_grasp of predicted states; current_tool_pose (4, 4)
    T_grasp_tool, the latest estimate, kept in the grasp; points (P, 3), tool frame; the
    surface through `point` (3,) with upward unit `normal` (3,), base frame.
    """
    return surface_distance(grasp_pose @ current_tool_pose, points, point,
                            normal).clamp(min=0.0)


def upright_rotation(normal):
    """Return R_base_tool (3, 3) of a tool whose +z points into the surface along -`normal`.

    The upright of a level surface (a half turn about x), tilted by the least rotation that
    takes the base frame's z to `normal`.
    """
    normal = np.asarray(normal, dtype=np.float64)
    axis = np.cross([0.0, 0.0, 1.0], normal)
    tilt = math.atan2(np.linalg.norm(axis), normal[2])
    if np.linalg.norm(axis) < 1e-12:
        level = np.eye(3) if normal[2] > 0 else rotation_x_np(math.pi)
        return level @ rotation_x_np(math.pi)
    return axis_angle_to_matrix(axis / np.linalg.norm(axis) * tilt) @ rotation_x_np(math.pi)


@dataclass
class PivotingGoal:
    """Reach a tool angle in hand (rad, bubble_msgs_py.pose.tool_angle's convention).

    `force`: the goal wrench's force from the table (N), which keeps the tool pressed on
    it (see PIVOTING_PRESS_FORCE); 0 is a goal wrench of zero, which a lifted tool meets.
    """

    angle: float
    wrench_weight: float = WRENCH_WEIGHT
    force: float = PIVOTING_PRESS_FORCE
    lift_weight: float = LIFT_OFF_WEIGHT
    surface: Surface = field(default_factory=shipped_surface)  # the table

    def __post_init__(self):
        self._surface = SurfaceTensors(self.surface)

    def cost(self, tool_pose, wrench, grasp_pose, current_tool_pose, points):
        """Return (B,) costs of predicted tool poses T_grasp_tool (B, 4, 4), wrenches (B, 6).

        `current_tool_pose` (4, 4), the latest estimate, sets the lift-off penalty only:
        the goal pose is position free.
        """
        point, normal, _ = self._surface(tool_pose)
        goal = tool_pose.clone()
        goal[:, :3, :3] = rotation_x(_scalar(self.angle + math.pi, tool_pose))
        wrench_goal = pressing_wrench(grasp_pose, self.force, normal)
        lift = lift_off(grasp_pose, current_tool_pose, points, point, normal)
        return (transform_error(tool_pose, goal, points)
                + self.wrench_weight * ((wrench - wrench_goal) ** 2).mean(-1)
                + self.lift_weight * lift ** 2)


@dataclass
class DrawingGoal:
    """The marker upright, its tip `press` (m) into the board, `force` (N) from it."""

    surface: Surface = field(default_factory=shipped_surface)  # the board
    press: float = 0.002
    force: float = DRAWING_PRESS_FORCE
    wrench_weight: float = WRENCH_WEIGHT
    lift_weight: float = LIFT_OFF_WEIGHT

    def __post_init__(self):
        self._surface = SurfaceTensors(self.surface)

    def cost(self, tool_pose, wrench, grasp_pose, current_tool_pose, points):
        """Return (B,) costs; grasp_pose (B, 4, 4) T_base_grasp of each predicted state."""
        point, normal, upright = self._surface(tool_pose)
        in_base = grasp_pose @ tool_pose
        # the working tip: the +z end (a gather, not an int index: that would read the
        # argmax back from the device)
        tip = points.index_select(0, torch.argmax(points[:, 2]).reshape(1))[0]
        goal = torch.eye(4, dtype=tool_pose.dtype, device=tool_pose.device).repeat(
            len(tool_pose), 1, 1)
        goal[:, :3, :3] = upright  # tool z into the board
        tip_now = (in_base[:, :3, :3] @ tip) + in_base[:, :3, 3]
        # the tip moved along the normal to `press` below the board, under where it is
        height = ((tip_now - point) * normal).sum(-1, keepdim=True)
        target = tip_now - (height + self.press) * normal
        goal[:, :3, 3] = target - goal[:, :3, :3] @ tip
        wrench_goal = pressing_wrench(grasp_pose, self.force, normal)
        lift = lift_off(grasp_pose, current_tool_pose, points, point, normal)
        return (transform_error(in_base, goal, points)
                + self.wrench_weight * ((wrench - wrench_goal) ** 2).mean(-1)
                + self.lift_weight * lift ** 2)


GOALS = {'pivoting': PivotingGoal, 'drawing': DrawingGoal}


def make_goal(task, goal_angle=0.0, **settings):
    """Return the goal of a task: 'pivoting' toward `goal_angle` (rad), or 'drawing'.

    `settings`: the goal's other fields (`force`, `lift_weight`, ...), defaults otherwise.

    Raises:
        ValueError: an unknown task.
    """
    if task == 'pivoting':
        return PivotingGoal(goal_angle, **settings)
    if task == 'drawing':
        return DrawingGoal(**settings)
    raise ValueError(f"unknown task {task!r}; tasks: 'drawing', 'pivoting'")
