"""The surface probe's core: the protocol against a rigid tool and table, and the plane fit.

The stand-in is geometry only: a tool tip fixed in the grasp frame, a table plane of known
height and tilt in a base frame turned about z, and a force that grows with the tip's
depth below the table. In contact its pose estimate is moved onto the calibration's
surface, as the pose estimator's contact projection moves it. No simulator:
tests/test_calibrate_surface.py probes the simulated cell through the bridges.
"""

import math

from bubble_bringup.surface_probe import (fit_surface, ProbeError, ProbeSettings,
                                          SurfaceProbe)
from bubble_msgs_py.cell_limits import Surface
from bubble_msgs_py.se3 import axis_angle_to_matrix, make_transform, rotation_x
import numpy as np
import pytest

TIP = np.array([0.0, 0.0, -0.12])  # the tool's lowest point in the grasp frame (m)
IN_HAND = make_transform(np.eye(3), TIP)  # T_grasp_tool: the tool frame at its tip
MODEL = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1]])  # the tip and a point up the tool
STIFFNESS = 2000.0  # N/m of the table under the tip
NOISE_DEG = 1.0  # the estimate's turn about the grasp axis, standard deviation
PRIOR = Surface(np.zeros(3), np.array([0.0, 0.0, 1.0]))  # the calibration's: z 0, level


def table(height=0.05, yaw_deg=30.0, tilt_deg=2.0):
    """Return a table `Surface` in a base frame turned `yaw_deg`, tilted about the base x."""
    normal = axis_angle_to_matrix([math.radians(tilt_deg), 0.0, 0.0]) @ [0.0, 0.0, 1.0]
    return Surface(np.array([0.3, 0.1, height]), normal)


def start_grasp(surface, yaw_deg=30.0, clearance=0.003):
    """Return T_base_grasp over the table, the grasp plane vertical, turned `yaw_deg`."""
    rotation = axis_angle_to_matrix([0.0, 0.0, math.radians(yaw_deg)]) @ rotation_x(0.3)
    grasp = make_transform(rotation, [0.3, 0.1, 0.0])
    tip = grasp[:3, :3] @ TIP + grasp[:3, 3]
    grasp[:3, 3] += (clearance - surface.height(tip)) * np.array([0.0, 0.0, 1.0]) / \
        surface.normal[2]
    return grasp


def observation(grasp, surface, rng):
    """Return (wrench at the grasp frame, T_grasp_tool estimate) of the rigid stand-in.

    The estimate turns about the grasp axis by a noise of `NOISE_DEG`, as ICP's does.
    Wherever the tip touches, the estimate is moved along the grasp's z until its tip is on
    `PRIOR`, as the pose estimator projects it onto the calibrated surface (from its own
    contact threshold, which need not be the probe's).
    """
    tip = grasp[:3, :3] @ TIP + grasp[:3, 3]
    depth = max(0.0, -surface.height(tip))
    force_base = STIFFNESS * depth * surface.normal
    estimate = make_transform(rotation_x(math.radians(rng.normal(0.0, NOISE_DEG))),
                              [0.0, 0.0, 0.0]) @ IN_HAND
    if depth > 0.0:
        estimate[2, 3] -= PRIOR.height(tip) / (grasp[:3, 2] @ PRIOR.normal)
    return np.concatenate([grasp[:3, :3].T @ force_base, np.zeros(3)]), estimate


def run_probe(probe, surface, grasp, limit=2000):
    rng = np.random.default_rng(0)
    for _ in range(limit):
        wrench, estimate = observation(grasp, surface, rng)
        move = probe.observe(grasp, wrench, estimate)
        if move is None:
            return probe.contacts
        grasp = grasp @ make_transform(np.eye(3), [0.0, move.dy, move.dz])
    raise AssertionError('the probe did not finish')


@pytest.mark.parametrize('start_clearance', [0.003, -0.002])  # above, and pressed in
def test_the_probe_finds_the_table_height_and_its_tilt_along_the_probes(start_clearance):
    truth, prior = table(), PRIOR
    probe = SurfaceProbe(MODEL, prior, ProbeSettings(points=4, spacing=0.02, step=0.0005))
    contacts = run_probe(probe, truth, start_grasp(truth, clearance=start_clearance))
    assert len(contacts) == 4
    # each contact on the table within the step, the contact force's depth and the mean
    # estimate's error: not where the projected estimate had it, on the prior
    for contact in contacts:
        assert abs(truth.height(contact)) < 0.0005 + 1.5 / STIFFNESS + 0.002
    fit = fit_surface(contacts, prior)
    assert fit.observed == 'line'  # one grasp plane: the contacts on a line
    assert abs(truth.height(fit.surface.point)) < 0.0015
    # the tilt along the probes is measured; across them, the prior's is kept
    line = contacts[-1] - contacts[0]
    line /= np.linalg.norm(line)
    assert abs(fit.surface.normal @ line) < 0.01
    assert fit.surface.normal @ truth.normal > math.cos(math.radians(3.0))
    assert abs(np.linalg.norm(fit.surface.normal) - 1.0) < 1e-12


def test_contacts_off_one_line_fit_the_whole_plane():
    truth = table(tilt_deg=5.0)
    rng = np.random.default_rng(0)
    flat = rng.uniform(-0.05, 0.05, (6, 2))
    u = np.cross(truth.normal, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(truth.normal, u)
    contacts = truth.point + flat[:, :1] * u + flat[:, 1:] * v
    fit = fit_surface(contacts, Surface(np.zeros(3), np.array([0.0, 0.0, 1.0])))
    assert fit.observed == 'plane' and fit.rms < 1e-12
    assert fit.surface.normal @ truth.normal == pytest.approx(1.0)


def test_no_surface_below_is_one_clear_error():
    truth = table(height=-0.5)  # far below anything the probe reaches
    probe = SurfaceProbe(MODEL, PRIOR, ProbeSettings(max_descent=0.02))
    with pytest.raises(ProbeError, match='no contact 20 mm below probe 1'):
        run_probe(probe, truth, start_grasp(table()))


def test_a_grasp_plane_along_the_surface_cannot_probe_it():
    level = make_transform(axis_angle_to_matrix([0.0, math.pi / 2, 0.0]), [0.3, 0.0, 0.2])
    with pytest.raises(ProbeError, match='grasp plane lies along the surface'):
        SurfaceProbe(MODEL, PRIOR).observe(level, np.zeros(6), IN_HAND)


def test_fewer_than_three_contacts_fit_nothing():
    with pytest.raises(ProbeError, match='3 or more'):
        fit_surface(np.zeros((2, 3)), Surface(np.zeros(3), np.array([0.0, 0.0, 1.0])))
