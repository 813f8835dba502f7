"""The force sensor's reading less its offset and the payload's weight: the contact wrench.

A wrist force sensor reads the wrench of everything below it: contact, the weight of the
gripper, bubbles and tool (which turns with the wrist), and an offset of its own that drifts.
`WrenchCompensation` subtracts the offset (`tare`, taken with nothing in contact) and the
payload's weight (`bubble_msgs_py.cell_limits.Payload`) at the measured orientation, so that
what is left reads as contact alone. No rclpy.

Convention: wrenches (6,), force (N) then torque (N m), in the sensor's frame about its
origin, as the external wrench on what hangs below the sensor (a table pushing the tool up
reads as +z in the base frame). The base frame's z is up (REP 103): gravity is -z.
"""

from bubble_msgs_py.se3 import invert_transform
import numpy as np

GRAVITY = 9.80665  # m/s^2, along the base frame's -z


class WrenchCompensation:
    """Offset and payload compensation of the sensor's wrench.

    Args:
        payload: `Payload` (mass kg, centre of mass (3,) m in the sensor frame).
        mounting: `ArmMounting`, for the sensor's orientation in the flange frame.
    """

    def __init__(self, payload, mounting):
        self.payload = payload
        flange_to_sensor = mounting.flange_to_grasp @ invert_transform(mounting.sensor_to_grasp)
        self.flange_to_sensor_rotation = flange_to_sensor[:3, :3]
        self.offset = np.zeros(6)

    def weight(self, flange_pose):
        """Return what the payload weighs (6,) as the sensor reads it, at T_base_flange (4, 4).

        Zero before any measured pose (None): there is no orientation to turn it with.
        """
        if flange_pose is None or self.payload.mass == 0.0:
            return np.zeros(6)
        base_to_sensor = flange_pose[:3, :3] @ self.flange_to_sensor_rotation
        force = base_to_sensor.T @ np.array([0.0, 0.0, -self.payload.mass * GRAVITY])
        return np.concatenate([force, np.cross(self.payload.centre_of_mass, force)])

    def contact(self, sensor_wrench, flange_pose):
        """Return the contact wrench (6,) of a sensor reading (6,) at T_base_flange (4, 4)."""
        return np.asarray(sensor_wrench, dtype=np.float64) - self.offset - self.weight(
            flange_pose)

    def tare(self, readings):
        """Take the offset from readings with nothing in contact; return it (6,).

        readings: [(sensor wrench (6,), T_base_flange (4, 4) measured with it)], at least one.
        """
        if not readings:
            raise ValueError('no wrench readings to tare with')
        self.offset = np.mean([np.asarray(wrench) - self.weight(flange)
                               for wrench, flange in readings], axis=0)
        return self.offset
