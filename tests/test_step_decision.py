"""The step decision the controller node and the experiments share, and the episode store.

Pure cores, time passed in: no DDS (tests/test_step_path.py runs the same decision through
the node over DDS).
"""

import json
import math

from bubble_mppi.episode_store import EpisodeError, EpisodeStore
from bubble_mppi.step_decision import StepDecision, StepSettings
from bubble_msgs_py.pose import tool_angle
from bubble_msgs_py.se3 import axis_angle_to_matrix
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

FEW, ENOUGH = 5, 200  # imprint points: too few for a pose, and plenty


def pose(angle_deg):
    """Return T_grasp_tool (4, 4) at tool angle `angle_deg` in hand."""
    transform = np.eye(4)
    # about the grasp axis from the tool pointing up (the tool frame's z the grasp's)
    transform[:3, :3] = axis_angle_to_matrix(np.array([math.radians(angle_deg + 180), 0, 0]))
    return transform


def observed(decision, now, angle_deg=20.0, imprint=ENOUGH, estimate=True):
    """Feed one observation at `now` (s): state, tactile, imprint and (if any) its estimate."""
    for key in ('wrench', 'grasp_pose', 'width', 'tactile'):
        decision.received(key, now, np.zeros(6) if key == 'wrench' else 0.02)
    decision.imprint(now, imprint)
    if estimate:
        decision.received('tool_pose', now, pose(angle_deg))


def test_nothing_acts_before_every_input_has_arrived_and_the_stale_ones_are_named():
    decision = StepDecision('pivoting')
    decision.received('wrench', 0.0, np.zeros(6))
    result = decision.decide(0.1, 0.0)
    assert not result.act
    assert result.reason == 'stale input: grasp_pose, width, tool_pose, tactile'
    observed(decision, 0.2)
    assert decision.decide(0.3, math.radians(70)).act
    assert decision.decide(5.0, math.radians(70)).reason.startswith('stale input: wrench')


def test_a_model_that_reads_no_membranes_does_not_wait_for_the_tactile_signature():
    decision = StepDecision('pivoting', uses_tactile=False)
    for key in ('wrench', 'grasp_pose', 'width'):
        decision.received(key, 0.0, 0.0)
    decision.received('tool_pose', 0.0, pose(20))
    assert decision.decide(0.1, math.radians(70)).act


def test_blocking_waits_for_the_settled_cell_and_then_for_its_estimate():
    decision, goal = StepDecision('pivoting'), math.radians(70)
    observed(decision, 0.0)
    assert decision.decide(0.0, goal).act  # nothing commanded yet: acts on what there is
    decision.commanded(0.1)
    observed(decision, 0.2)  # during the motion
    assert decision.decide(0.2, goal).reason == '' and decision.waiting_to_settle
    decision.settled(0.3)
    assert not decision.waiting_to_settle and not decision.decide(0.3, goal).act
    observed(decision, 0.4, estimate=False)  # the signature, its estimate still to come
    assert not decision.decide(0.4, goal).act
    decision.received('tool_pose', 0.5, pose(25))
    result = decision.decide(0.5, goal)
    assert result.act and result.pose_current and tool_angle_deg(result.pose) == 25


def tool_angle_deg(transform):
    return round(math.degrees(tool_angle(transform)), 6)


def test_a_lost_imprint_acts_on_the_latest_estimate_not_current():
    decision, goal = StepDecision('pivoting'), math.radians(70)
    observed(decision, 0.0, angle_deg=30)
    decision.commanded(0.1)
    decision.settled(0.3)
    observed(decision, 0.4, imprint=FEW, estimate=False)
    result = decision.decide(0.4, goal)
    assert result.act and not result.pose_current and tool_angle_deg(result.pose) == 30
    # the estimate is not stale while the imprint is the reason none comes, as long as the
    # imprints keep coming
    decision.commanded(0.5)
    decision.settled(1.2)
    observed(decision, 1.3, imprint=FEW, estimate=False)
    assert decision.stale(1.3) == []
    assert not decision.decide(1.3, goal).pose_current
    assert decision.stale(2.5) == ['wrench', 'grasp_pose', 'width', 'tool_pose', 'tactile']


def test_an_imprint_back_waits_for_its_estimate_and_it_is_current_again():
    decision, goal = StepDecision('pivoting'), math.radians(70)
    observed(decision, 0.0)
    decision.imprint(0.1, FEW)
    decision.commanded(0.2)
    decision.settled(0.3)
    observed(decision, 0.4, estimate=False)  # a full imprint: its estimate is coming
    assert not decision.decide(0.4, goal).act
    decision.received('tool_pose', 0.5, pose(21))
    assert decision.decide(0.5, goal).pose_current


def test_without_the_cap_a_lost_imprint_passes_as_current():
    decision = StepDecision('pivoting', StepSettings(lost_imprint_cap=False))
    observed(decision, 0.0)
    decision.commanded(0.1)
    decision.settled(0.2)
    observed(decision, 0.3, imprint=FEW, estimate=False)
    result = decision.decide(0.3, math.radians(70))
    assert result.act and result.pose_current


def test_periodic_acts_on_the_latest_estimate_current_unless_a_newer_imprint_was_lost():
    decision = StepDecision('pivoting', StepSettings(mode='periodic'))
    observed(decision, 0.0)
    decision.commanded(0.1)
    assert decision.decide(0.1, 1.0).pose_current  # no settling in periodic mode
    decision.imprint(0.2, FEW)
    assert not decision.decide(0.2, 1.0).pose_current
    decision.received('tool_pose', 0.3, pose(22))
    assert decision.decide(0.3, 1.0).pose_current


def test_pivoting_holds_at_its_goal_and_drawing_never_does():
    pivoting, drawing = StepDecision('pivoting'), StepDecision('drawing')
    for decision in (pivoting, drawing):
        observed(decision, 0.0, angle_deg=68.0)
    held = pivoting.decide(0.0, math.radians(70))
    assert held.hold and not held.act and held.reason.startswith('holding, at goal')
    assert pivoting.holding is not None
    assert pivoting.decide(0.0, math.radians(80)).act and pivoting.holding is None
    assert drawing.decide(0.0, math.radians(70)).act


def test_a_reset_acts_on_the_inputs_as_they_are():
    decision = StepDecision('pivoting')
    observed(decision, 0.0)
    decision.commanded(0.1)
    assert decision.waiting_to_settle
    decision.reset()
    assert decision.decide(0.2, 1.5).act


events = st.lists(st.tuples(
    st.sampled_from(['state', 'imprint', 'small imprint', 'estimate', 'commanded', 'settled',
                     'decide']),
    st.floats(0.0, 0.5)), max_size=40)


@settings(max_examples=200, deadline=None)
@given(events)
def test_whatever_the_order_it_acts_only_on_fresh_inputs_and_never_while_the_cell_moves(seq):
    decision, now = StepDecision('pivoting'), 0.0
    for event, gap in seq:
        now += gap
        if event == 'state':
            for key in ('wrench', 'grasp_pose', 'width', 'tactile'):
                decision.received(key, now, 0.0)
        elif event in ('imprint', 'small imprint'):
            decision.imprint(now, FEW if event == 'small imprint' else ENOUGH)
        elif event == 'estimate':
            decision.received('tool_pose', now, pose(20))
        elif event == 'commanded':
            decision.commanded(now)
        elif event == 'settled':
            decision.settled(now)
        else:
            moving = decision.waiting_to_settle
            result = decision.decide(now, math.radians(90))
            if result.act:
                assert not moving
                for key in ('wrench', 'grasp_pose', 'width', 'tactile'):
                    assert now - decision.arrival[key] <= 1.0
                assert result.pose is decision.latest['tool_pose']


def test_the_episode_store_keeps_the_goal_and_anchor_across_a_restart(tmp_path):
    path = tmp_path / 'episode.json'
    store = EpisodeStore(str(path), (0.005, 0.04))
    assert store.load() is None and store.anchor(1.0) is None
    store.save(1.0, 0.021)
    restarted = EpisodeStore(str(path), (0.005, 0.04))
    assert restarted.load() == (1.0, 0.021)
    assert restarted.anchor(1.0) == 0.021 and restarted.anchor(0.5) is None
    assert not (tmp_path / 'episode.json.tmp').exists()


@pytest.mark.parametrize('text, says', [('{not json', 'episode.json'),
                                        (json.dumps({'goal_angle_rad': 1.0}), 'start_width_m'),
                                        (json.dumps({'goal_angle_rad': 1.0,
                                                     'start_width_m': 0.5}), 'outside')])
def test_a_bad_episode_file_is_one_clear_error(tmp_path, text, says):
    path = tmp_path / 'episode.json'
    path.write_text(text)
    store = EpisodeStore(str(path), (0.005, 0.04))
    with pytest.raises(EpisodeError, match=says):
        store.load()
    assert store.episode is None


def test_without_a_file_no_episode_is_kept(tmp_path):
    store = EpisodeStore('', (0.005, 0.04))
    store.save(1.0, 0.02)
    assert store.load() is None and store.anchor(1.0) is None
    unwritable = EpisodeStore(str(tmp_path / 'missing' / 'episode.json'), (0.005, 0.04))
    with pytest.raises(EpisodeError, match='missing'):
        unwritable.save(1.0, 0.02)
