"""Measuring the table: probe it with the grasped tool, fit the plane (`calibrate_surface`).

A pure core, no ROS: `SurfaceProbe` takes each settled observation (the grasp pose, the
wrench, the tool pose estimate in hand) and returns the next motion of the grasp frame,
until it has touched the surface at `points` places; `fit_surface` fits the plane through
the contacts; `write_surface` puts it into a calibration file.

Each probe: lift the tool until the wrench shows no contact and `lift` more; move along
the surface, within the grasp plane, to the probe's place (`spacing` apart, centred on
the start); lower it `step` at a time, one settled observation each, until the force along
the surface normal exceeds `contact_force`. The contact is the tool model's lowest point
there: the grasp's place, measured by the arm, plus the tip below it, the mean of
`estimates` pose estimates taken still at the top of the probe, the tool lifted clear.
Not an estimate in contact: there the pose estimator moves its estimate onto the
calibrated surface (bubble_perception.contact), the very surface being measured, and a
contact read from it would return the prior.
Directions come from the prior surface (the calibration in use): its normal is the
probes' "down". The cell's actions move the grasp frame within its own plane only
(bubble_msgs_py.action), so the contacts lie on one line: the fit then measures the height
and the tilt along it, and keeps the prior's tilt across it (`SurfaceFit.observed`
'line'); contacts from more than one grasp plane fit the whole plane.
"""

from dataclasses import dataclass, field
import math
import os

from bubble_msgs_py.calibration import read_document
from bubble_msgs_py.cell_limits import Surface
from bubble_msgs_py.parameters import parameter
import numpy as np
import yaml

# the least spread (m) of the contacts across their line that shows a plane, not a line
PLANE_SPREAD_M = 0.005
MOVE_STEP_M = 0.005  # m: the most one lift or move along the surface commands


class ProbeError(RuntimeError):
    """The probe cannot go on; the text says why and what to change."""


@dataclass(frozen=True)
class ProbeSettings:
    """How `SurfaceProbe` probes; the fields are `calibrate_surface`'s parameters."""

    points: int = field(default=3, metadata=parameter(
        'contacts to fit the surface through (at least 3)', (3, 50)))
    spacing: float = field(default=0.04, metadata=parameter(
        'm between the probes along the surface, centred on the start', (0.001, 0.5)))
    step: float = field(default=0.001, metadata=parameter(
        'm lowered per command, one settled observation each', (0.0001, 0.01)))
    contact_force: float = field(default=1.5, metadata=parameter(
        "N along the surface normal that means contact (the pose estimator's 1.5)",
        (0.1, 50.0)))
    lift: float = field(default=0.01, metadata=parameter(
        'm lifted above the surface between probes', (0.001, 0.1)))
    max_descent: float = field(default=0.08, metadata=parameter(
        'm lowered at one probe without contact before it gives up', (0.001, 0.5)))
    estimates: int = field(default=8, metadata=parameter(
        "pose estimates averaged for the tool's tip at the top of each probe", (1, 100)))


@dataclass(frozen=True)
class SurfaceFit:
    """The fitted surface, the contacts' RMS distance from it (m) and what they observed.

    `observed`: 'plane', or 'line' where the contacts lie on one line (the tilt across it
    is the prior's).
    """

    surface: Surface
    rms: float
    observed: str
    contacts: np.ndarray  # (K, 3) base frame, m


def fit_surface(contacts, prior):
    """Return the `SurfaceFit` of contacts (K >= 3, 3) in the base frame, m.

    Least squares; the normal points to the prior's side. Contacts on one line (a spread
    across it under `PLANE_SPREAD_M`) keep the prior normal's tilt across that line.
    """
    contacts = np.asarray(contacts, dtype=np.float64)
    if len(contacts) < 3:
        raise ProbeError(f'{len(contacts)} contacts: a surface needs 3 or more')
    centre = contacts.mean(0)
    _, spread, axes = np.linalg.svd(contacts - centre)
    prior_normal = np.asarray(prior.normal, dtype=np.float64)
    if spread[1] / math.sqrt(len(contacts)) < PLANE_SPREAD_M:
        line = axes[0]
        normal, observed = prior_normal - (prior_normal @ line) * line, 'line'
        if np.linalg.norm(normal) < 1e-6:
            raise ProbeError('the contacts lie along the prior normal: no surface through them')
    else:
        normal, observed = axes[2], 'plane'
    normal = normal / np.linalg.norm(normal)
    if normal @ prior_normal < 0:
        normal = -normal
    rms = float(np.sqrt(np.mean(((contacts - centre) @ normal) ** 2)))
    return SurfaceFit(Surface(centre, normal), rms, observed, contacts)


@dataclass(frozen=True)
class Move:
    """The next motion: the grasp frame's (dy, dz) in itself (m), as the cell's action."""

    dy: float
    dz: float


class SurfaceProbe:
    """The probing protocol as a state machine (see the module).

    `observe(grasp_pose, wrench, tool_pose)` with each settled observation (T_base_grasp
    (4, 4), the wrench (6,) at the grasp frame in it, the latest estimate T_grasp_tool
    (4, 4)) returns the next `Move`, or None once every contact is in `contacts` (base
    frame, m). `model`: the tool model's points (P, 3), tool frame, m; `prior`: the
    `Surface` of the calibration in use. The probes' places are the grasp's, measured by
    the arm; the tip below the grasp is the mean of `estimates` pose estimates taken at the
    top of each probe, the tool lifted clear (`tip_in_grasp`).
    """

    def __init__(self, model, prior, settings=ProbeSettings()):
        self.settings = settings
        self.model = np.asarray(model, dtype=np.float64)
        self.normal = np.asarray(prior.normal, dtype=np.float64)
        self.contacts = []
        self.phase, self.start, self.descended = 'lift', None, 0.0
        self._lifted_from = None  # the grasp's height when the tool left the surface
        self._tips = []  # this probe's tip estimates (3,) in the grasp frame
        self.tip_in_grasp = None  # (3,) m, their mean

    def normal_force(self, grasp_pose, wrench):
        """Return |the force (N) along the surface normal| of a wrench at T_base_grasp."""
        return float(abs((grasp_pose[:3, :3] @ np.asarray(wrench[:3])) @ self.normal))

    def lowest_point(self, grasp_pose, tool_pose):
        """Return the model's lowest point along the normal (3,), in the grasp frame, m."""
        points = self.model @ tool_pose[:3, :3].T + tool_pose[:3, 3]  # grasp frame
        return points[np.argmin(points @ (grasp_pose[:3, :3].T @ self.normal))]

    def _in_grasp(self, grasp_pose, direction):
        """Return the `Move` of a base-frame motion (3,) m: its part in the grasp plane."""
        local = grasp_pose[:3, :3].T @ direction
        return Move(float(local[1]), float(local[2]))

    def observe(self, grasp_pose, wrench, tool_pose):
        """Return the next `Move` after this settled observation, or None when done."""
        grasp_pose, tool_pose = np.asarray(grasp_pose, float), np.asarray(tool_pose, float)
        settings = self.settings
        position = grasp_pose[:3, 3]
        if self.start is None:
            self._begin(grasp_pose)
        touching = self.normal_force(grasp_pose, wrench) > settings.contact_force
        if self.phase == 'lift':
            if touching:
                self._lifted_from = None
                return self._in_grasp(grasp_pose, MOVE_STEP_M * self.normal)
            if self._lifted_from is None:
                self._lifted_from = float(position @ self.normal)
            risen = float(position @ self.normal) - self._lifted_from
            if risen < settings.lift - 1e-4:
                return self._in_grasp(grasp_pose,
                                      min(MOVE_STEP_M, settings.lift - risen) * self.normal)
            self.phase = 'move'
        if self.phase == 'move':
            offset = (len(self.contacts) - (settings.points - 1) / 2) * settings.spacing
            # along the probes' line only: the arm cannot leave the grasp plane
            remaining = float((self.start - position) @ self.along) + offset
            if abs(remaining) > 2e-4:
                step = math.copysign(min(abs(remaining), MOVE_STEP_M), remaining)
                return self._in_grasp(grasp_pose, step * self.along)
            self.phase, self._tips = 'measure', []
        if self.phase == 'measure':
            self._tips.append(self.lowest_point(grasp_pose, tool_pose))
            if len(self._tips) < settings.estimates:
                return Move(0.0, 0.0)  # still, for one more estimate
            self.tip_in_grasp = np.mean(self._tips, axis=0)
            self.phase, self.descended = 'descend', 0.0
        if touching:
            self.contacts.append(grasp_pose[:3, :3] @ self.tip_in_grasp + position)
            if len(self.contacts) == settings.points:
                return None
            self.phase, self._lifted_from = 'lift', None
            return self._in_grasp(grasp_pose, MOVE_STEP_M * self.normal)
        if self.descended >= settings.max_descent:
            raise ProbeError(f'no contact {1e3 * settings.max_descent:.0f} mm below probe '
                             f'{len(self.contacts) + 1} (contact_force '
                             f'{settings.contact_force:g} N): is the surface there?')
        self.descended += settings.step
        return self._in_grasp(grasp_pose, -settings.step * self.normal)

    def _begin(self, grasp_pose):
        """Take the start: the grasp's place, and the probes' line along the surface."""
        along = np.cross(self.normal, grasp_pose[:3, 0])  # in the grasp plane and the surface
        if np.linalg.norm(along) < 1e-3:
            raise ProbeError("the grasp plane lies along the surface: the cell's actions "
                             'cannot lower the tool onto it')
        self.along = along / np.linalg.norm(along)
        self.start = grasp_pose[:3, 3].copy()


def write_surface(source, out, fit):
    """Write the calibration YAML `source` with `fit`'s surface (a `SurfaceFit`) to `out`.

    Everything but the `surface` section is copied; written whole or not at all (a
    temporary file replaced). Raises CalibrationError where `source` cannot be read.
    """
    document = read_document(source)
    document['surface'] = {'point': [round(float(v), 6) for v in fit.surface.point],
                           'normal': [round(float(v), 9) for v in fit.surface.normal]}
    temporary = f'{out}.tmp'
    with open(temporary, 'w') as stream:
        stream.write(f'# The surface measured by calibrate_surface: the {fit.observed} of '
                     f'{len(fit.contacts)} contacts, {1e3 * fit.rms:.2f} mm RMS off it.\n')
        yaml.safe_dump(document, stream, sort_keys=False)
    os.replace(temporary, out)
