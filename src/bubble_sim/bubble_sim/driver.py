"""The real drivers' side of the simulated cell: flange targets, sensor wrench, finger joints.

Real arm drivers take the target (equilibrium) pose of the flange in the base frame, or
its twist, and report the measured flange pose and a wrench in the force sensor's frame;
grippers take a joint trajectory and report joint states. This module converts between
those and the simulated cell's planar grasp (y, z, phi in the grasp plane, world x = 0),
through the gripper's mounting of the calibration YAML (`ArmMounting`) and the cell's
placement (T_base_world, `bubble_sim.placement`: base_link need not be the world).
No ROS.

The simulated arm only moves in the grasp plane. A target off it is projected onto it:
the grasp's x is set to 0 and its rotation reduced to the part about the grasp axis (the
closest rotation about x); beyond `PLANE_TOLERANCE` the caller reports it. A grasp outside
the generous `WORKSPACE` is clamped into it, so that no target can send the simulated arm
where no real one goes.
"""

from dataclasses import dataclass
import math

from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.gripper_joints import FINGER_JOINTS
from bubble_msgs_py.se3 import (axis_angle_to_matrix, invert_transform, matrix_to_axis_angle,
                                rotation_x, transform_wrench)
import numpy as np

# (low, high) of the grasp's world y and z (m): a metre-wide reach, from the table up
WORKSPACE = (np.array([-0.5, 0.0]), np.array([0.5, 0.6]))
# how far off the grasp plane a target may be before it is reported (m, rad): rounding and
# calibration noise stay below these
PLANE_TOLERANCE = (1e-3, math.radians(1.0))


@dataclass(frozen=True)
class PlanarTarget:
    """A target brought into the grasp plane and the workspace.

    pose: (3,) commanded grasp (y, z, phi), world; off_plane: (m, rad) the distance of the
    target grasp from the plane and its rotation away from one about x; clamped: True when
    (y, z) was outside `WORKSPACE`.
    """

    pose: np.ndarray
    off_plane: tuple
    clamped: bool

    @property
    def in_plane(self):
        """True when the target lay in the grasp plane, within `PLANE_TOLERANCE`."""
        return all(off <= tol for off, tol in zip(self.off_plane, PLANE_TOLERANCE))


def grasp_matrix(pose):
    """Return T_world_grasp (4, 4) of a planar grasp (y, z, phi) in the cell's world."""
    y, z, phi = pose
    transform = np.eye(4)
    transform[:3, :3] = rotation_x(phi)
    transform[1:3, 3] = (y, z)
    return transform


def planar_target(world_to_grasp):
    """Return the `PlanarTarget` of a grasp pose T_world_grasp (4, 4) in the cell's world."""
    rotation = world_to_grasp[:3, :3]
    # the rotation about x closest to `rotation` (largest trace of R_x(phi)^T R)
    phi = math.atan2(rotation[2, 1] - rotation[1, 2], rotation[1, 1] + rotation[2, 2])
    residual = float(np.linalg.norm(matrix_to_axis_angle(rotation_x(phi).T @ rotation)))
    position = world_to_grasp[1:3, 3]
    clamped_position = np.clip(position, *WORKSPACE)
    return PlanarTarget(np.array([*clamped_position, phi]),
                        (abs(float(world_to_grasp[0, 3])), residual),
                        bool(np.any(clamped_position != position)))


class DriverInterface:
    """Flange, sensor and finger views of the simulated cell's grasp, wrench and width.

    Args:
        mounting: the `ArmMounting` (T_flange_grasp, T_sensor_grasp).
        finger_joints: the gripper's two joint names; each finger is at half the width.
        placement: T_base_world (4, 4) of the cell (None: the identity).
    """

    def __init__(self, mounting, finger_joints=FINGER_JOINTS, placement=None):
        if len(finger_joints) != 2 or len(set(finger_joints)) != 2 or not all(finger_joints):
            raise ValueError(f'finger_joints needs two distinct joint names, got '
                             f'{list(finger_joints)}')
        self.mounting = mounting
        self.finger_joints = tuple(finger_joints)
        self.placement = np.eye(4) if placement is None else np.asarray(placement, dtype=float)
        self.world_from_base = invert_transform(self.placement)

    def target_grasp(self, base_to_flange):
        """Return the `PlanarTarget` commanded by a flange target T_base_flange (4, 4)."""
        return planar_target(self.world_from_base @ self.mounting.grasp_pose(base_to_flange))

    def flange_pose(self, base_to_grasp):
        """Return T_base_flange (4, 4) of a grasp pose T_base_grasp."""
        return self.mounting.flange_pose(base_to_grasp)

    def sensor_wrench(self, grasp_wrench):
        """Return a grasp-frame wrench (6,) as the force sensor measures it.

        In the sensor's frame, about its origin: the same force, its torque about the sensor.
        """
        return transform_wrench(grasp_wrench, self.mounting.sensor_to_grasp)

    def grasp_wrench(self, sensor_wrench):
        """Return a sensor-frame wrench (6,) re-expressed at the grasp frame, in it."""
        return self.mounting.grasp_wrench(sensor_wrench)

    def twist_target(self, pose, linear, angular, dt):
        """Return the `PlanarTarget` after moving the grasp `pose` (y, z, phi) by a flange twist.

        linear (m/s) and angular (rad/s) are the flange's velocity in the base frame, held
        for `dt` seconds; the flange rotates about its own origin.
        """
        flange = self.flange_pose(self.placement @ grasp_matrix(pose))
        moved = np.eye(4)
        moved[:3, :3] = axis_angle_to_matrix(np.asarray(angular) * dt) @ flange[:3, :3]
        moved[:3, 3] = flange[:3, 3] + np.asarray(linear) * dt
        return self.target_grasp(moved)

    def twist_off_plane(self, pose, linear, angular):
        """Return (m/s, rad/s): how fast a flange twist would move the grasp off its plane."""
        grasp = self.placement @ grasp_matrix(pose)
        lever = grasp[:3, 3] - self.flange_pose(grasp)[:3, 3]
        grasp_velocity = np.asarray(linear) + np.cross(angular, lever)
        # in the world, where the grasp plane is x = 0
        to_world = self.world_from_base[:3, :3]
        velocity, spin = to_world @ grasp_velocity, to_world @ np.asarray(angular)
        return abs(float(velocity[0])), float(np.linalg.norm(spin[1:]))

    def finger_positions(self, width):
        """Return the two finger joints' positions (m) for a grasp width (m)."""
        return [width / 2, width / 2]

    def trajectory_width(self, msg):
        """Return the width (m) a JointTrajectory commands: its last finger positions' sum.

        Raises:
            ContractError: no points, a finger joint missing, or positions not finite.
        """
        if not msg.points:
            raise ContractError('joint trajectory without points')
        names = list(msg.joint_names)
        missing = [joint for joint in self.finger_joints if joint not in names]
        positions = list(msg.points[-1].positions)
        if missing or len(positions) != len(names):
            raise ContractError(f'joint trajectory of {names} with {len(positions)} positions '
                                f'does not hold the finger joints {list(self.finger_joints)}')
        fingers = [positions[names.index(joint)] for joint in self.finger_joints]
        if not all(math.isfinite(p) for p in fingers):
            raise ContractError(f'finger positions {fingers} are not finite')
        return float(sum(fingers))
