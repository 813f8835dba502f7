"""bubble_dynamics' core: poses, the models' shapes and semantics, policies, checkpoints."""

import math

from bubble_dynamics.checkpoint import (CheckpointError, load_checkpoint, read_checkpoint,
                                        save_checkpoint)
from bubble_dynamics.collection import (DrawingLine, jacobian_drawing_action, PivotingPolicy,
                                        SettleDetector)
from bubble_dynamics.dataset import Transitions
from bubble_dynamics.models import (axis_difference, LinearDynamics, make_model, MembraneDynamics,
                                    MODEL_KINDS, Normalization, PointNet, TactileAutoencoder)
from bubble_dynamics.poses import pose_error, robot_action, tool_angles, transform_error
from bubble_dynamics.training import (DynamicsModule, evaluate_turns, predicts_turns,
                                      readout_losses, ReadoutModule, TrainConfig)
from bubble_msgs_py.action import action_to_delta_matrix
from bubble_msgs_py.action_space import pivoting_space
from bubble_msgs_py.markers import marker, parse_marker
from bubble_perception.se3_torch import matrix_to_pose6, pose6_to_matrix
import numpy as np
import pytest
import torch


def random_states(batch=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(batch, 2, 20, 25, generator=g) * 0.004,
            torch.randn(batch, 6, generator=g),
            torch.randn(batch, 6, generator=g) * 0.2,
            torch.randn(batch, 6, generator=g) * 0.3,
            torch.rand(batch, 4, generator=g) * 0.02)


def test_pose6_round_trip_and_robot_action_match_the_contract():
    pose = torch.tensor([[0.1, -0.2, 0.3, 0.4, -0.5, 0.6], [0.0, 0.0, 0.0, 3.0, 0.0, 0.0]],
                        dtype=torch.float64)
    torch.testing.assert_close(matrix_to_pose6(pose6_to_matrix(pose)), pose)
    action = np.array([0.02, 0.01, -0.005, 0.3])
    expected = pose6_to_matrix(pose[0]).numpy() @ action_to_delta_matrix(action)
    moved = pose6_to_matrix(robot_action(pose[0], torch.tensor(action)))
    np.testing.assert_allclose(moved.numpy(), expected, atol=1e-12)


def test_equation_1_is_the_squared_offset_of_a_translation():
    points = torch.randn(50, 3) * 0.05
    pose = torch.zeros(1, 6)
    shifted = pose.clone()
    shifted[0, 1] = 0.003
    assert pose_error(pose, pose, points).item() == 0.0
    assert pose_error(shifted, pose, points).item() == pytest.approx(0.003 ** 2)


@pytest.mark.parametrize('points_shape', [(300, 3), (4, 300, 3)])
def test_equation_1_from_the_points_moments_is_its_mean_over_the_points(points_shape):
    generator = torch.Generator().manual_seed(7)
    points = (torch.randn(*points_shape, generator=generator, dtype=torch.float64) * 0.05
              + torch.tensor([0.0, 0.01, 0.08], dtype=torch.float64))
    poses = [pose6_to_matrix(torch.randn(4, 6, generator=generator, dtype=torch.float64)
                             * 0.3) for _ in range(2)]
    difference = poses[0] - poses[1]
    moved = points @ difference[..., :3, :3].transpose(-1, -2) + difference[..., None, :3, 3]
    direct = moved.square().sum(-1).mean(-1)
    np.testing.assert_allclose(transform_error(*poses, points).numpy(), direct.numpy(),
                               rtol=1e-10)


def test_the_papers_shapes():
    autoencoder = TactileAutoencoder()
    tactile = random_states()[0]
    assert autoencoder.encode(tactile).shape == (5, 15)
    assert autoencoder.decode(autoencoder.encode(tactile)).shape == (5, 2, 20, 25)
    convolutions = [m for m in autoencoder.encoder.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(convolutions) == 3 and all(c.kernel_size == (5, 5) for c in convolutions)
    assert PointNet()(torch.randn(3, 128, 3) * 0.05).shape == (3, 10)
    widths = [(m.in_features, m.out_features) for m in MembraneDynamics().net
              if isinstance(m, torch.nn.Linear)]
    assert widths == [(41, 200), (200, 200), (200, 27)]
    linear = LinearDynamics().net
    assert linear.weight.shape == (21, 41) and linear.bias is None


@pytest.mark.parametrize('kind', MODEL_KINDS)
def test_every_model_rolls_forward_through_one_interface(kind):
    tactile, wrench, grasp, tool, action = random_states()
    model = make_model(kind, TactileAutoencoder()).eval()
    state = model.observe(tactile, wrench, grasp, tool)
    z = model.embed_objects(torch.randn(1, 64, 3) * 0.05)
    z = z.expand(5, -1) if z is not None else None
    for _ in range(2):  # the controller's horizon
        state = model.step(state, z, action)
    assert state.wrench.shape == (5, 6) and state.grasp_pose.shape == (5, 6)
    if kind in ('membrane', 'linear', 'fixed'):
        assert model.decode(state).shape == (5, 2, 20, 25)
    else:
        assert state.tool_pose.shape == (5, 6)
    assert all(torch.isfinite(v).all() for v in (state.wrench, state.grasp_pose))


def test_fixed_keeps_the_membranes_and_jacobian_keeps_the_tool_in_the_world():
    tactile, wrench, grasp, tool, action = random_states()
    fixed = make_model('fixed', TactileAutoencoder())
    after = fixed.step(fixed.observe(tactile, wrench, grasp), None, action)
    assert torch.equal(fixed.decode(after), tactile) and torch.equal(after.wrench, wrench)
    jacobian = make_model('jacobian')
    after = jacobian.step(jacobian.observe(None, wrench, grasp, tool), None, action)
    before_world = pose6_to_matrix(grasp) @ pose6_to_matrix(tool)
    after_world = pose6_to_matrix(after.grasp_pose) @ pose6_to_matrix(after.tool_pose)
    torch.testing.assert_close(after_world, before_world, atol=1e-5, rtol=0)


def test_normalization_ignores_missing_tool_poses():
    tool = torch.randn(10, 6)
    tool[3] = float('nan')
    norm = Normalization.fit({'tool_pose': tool, 'wrench': torch.randn(10, 6)})
    assert torch.isfinite(norm.tool_pose_mean).all() and torch.isfinite(norm.tool_pose_std).all()


@pytest.mark.parametrize('kind', ['membrane', 'object_pose'])
def test_the_grasp_correction_is_applied_only_where_it_was_trained(kind, tmp_path):
    tactile, wrench, grasp, tool, action = random_states()
    untrained = make_model(kind, TactileAutoencoder()).eval()
    with torch.no_grad():
        z = untrained.embed_objects(torch.randn(1, 64, 3) * 0.05).expand(5, -1)
        state = untrained.observe(tactile, wrench, grasp, tool)
        assert torch.equal(untrained.step(state, z, action).grasp_pose,
                           robot_action(grasp, action))
        corrected = make_model(kind, TactileAutoencoder(), grasp_correction=True).eval()
        corrected.load_state_dict(untrained.state_dict())
        assert not torch.allclose(corrected.step(state, z, action).grasp_pose,
                                  robot_action(grasp, action))
    for model in (untrained, corrected):
        path = save_checkpoint(tmp_path / f'{kind}.pt', model, 'pivoting')
        assert load_checkpoint(path)[0].grasp_correction == model.grasp_correction
    content = read_checkpoint(path)
    del content['grasp_correction']  # checkpoints written before the flag: never trained
    torch.save(content, tmp_path / 'older.pt')
    assert not load_checkpoint(tmp_path / 'older.pt')[0].grasp_correction
    assert not make_model('linear', grasp_correction=True).grasp_correction


@pytest.mark.parametrize('pose_weight', [0.0, 1e-3])
def test_the_grasp_pose_term_trains_the_correction_only_when_weighted(pose_weight):
    tactile, wrench, grasp, tool, action = random_states()
    next_grasp = robot_action(grasp, action) + 0.01
    data = {'tactile': tactile, 'wrench': wrench, 'grasp_pose': grasp, 'tool_pose': tool,
            'action': action, 'next_tactile': tactile, 'next_wrench': wrench,
            'next_grasp_pose': next_grasp, 'next_tool_pose': tool,
            'tool': torch.zeros(5, dtype=torch.long)}
    module = DynamicsModule('membrane', Normalization(), torch.randn(1, 64, 3) * 0.05,
                            TactileAutoencoder(), TrainConfig(pose_weight=pose_weight))
    assert module.model.grasp_correction == (pose_weight > 0)
    terms = module.losses(data)
    assert terms['grasp_position'] > 0 and terms['grasp_rotation'] > 0
    terms['loss'].backward()
    last = module.model.net[-1].weight.grad  # rows: embedding, wrench, grasp correction
    assert last[:-6].abs().sum() > 0
    assert (last[-6:].abs().sum() > 0) == (pose_weight > 0)


def test_the_pose_readout_is_kept_only_where_trained(tmp_path):
    tactile, wrench, grasp, tool, action = random_states()
    with_readout = make_model('membrane', TactileAutoencoder(), pose_readout=True).eval()
    path = save_checkpoint(tmp_path / 'readout.pt', with_readout, 'pivoting')
    loaded = load_checkpoint(path)[0]
    with torch.no_grad():
        z = with_readout.embed_objects(torch.randn(1, 64, 3) * 0.05).expand(5, -1)
        angles = [m.read_angle(m.observe(tactile, wrench), z) for m in (with_readout, loaded)]
    assert angles[0].shape == (5,) and torch.equal(*angles)
    content = read_checkpoint(path)
    del content['pose_readout']  # checkpoints written before the flag: none trained
    content['state_dict'] = {k: v for k, v in content['state_dict'].items()
                             if not k.startswith('readout.')}
    torch.save(content, tmp_path / 'older.pt')
    older = load_checkpoint(tmp_path / 'older.pt')[0]
    assert older.readout is None
    with pytest.raises(ValueError, match='no trained pose readout'):
        older.read_angle(older.observe(tactile, wrench), z)
    assert make_model('object_pose', pose_readout=True).readout is None
    content = read_checkpoint(path)
    content['pose_readout'] = True  # a readout of the angle, not of the axis: refit
    torch.save(content, tmp_path / 'angle.pt')
    with pytest.raises(CheckpointError, match="reads the tool's axis; refit it"):
        load_checkpoint(tmp_path / 'angle.pt')


def test_a_readout_turn_is_taken_within_a_quarter_turn_either_way():
    axes = torch.tensor([0.1, 1.5, -1.5, 3.0])  # 3.0 rad is the axis of 3.0 - pi
    turn = axis_difference(axes[1:] - axes[0])
    assert torch.allclose(turn, torch.tensor([1.4, math.pi - 1.6, 2.9 - math.pi]))
    tactile, wrench, *_ = random_states()
    model = make_model('membrane', TactileAutoencoder(), pose_readout=True).eval()
    with torch.no_grad():
        z = model.embed_objects(torch.randn(1, 64, 3) * 0.05)
        states = model.observe(tactile, wrench)
        now = model.observe(tactile[:1], wrench[:1])
        turns = model.read_turn(now, z, states, z.expand(len(tactile), -1))
        angles = model.read_angle(states, z.expand(len(tactile), -1))
    assert bool(((turns >= -math.pi / 2) & (turns < math.pi / 2)).all())
    assert abs(float(turns[0])) < 1e-5
    # the axis angle: the tool's angle modulo half a turn
    assert bool(((angles >= -math.pi / 2) & (angles < math.pi / 2)).all())
    assert float(torch.sin(angles - angles[0] - turns).abs().max()) < 1e-5  # k pi apart


def test_the_readout_learns_tool_angles_with_the_dynamics_frozen():
    torch.manual_seed(0)
    count = 128
    tactile, wrench, grasp, tool, action = random_states(count)
    angle = torch.atan2(wrench[:, 1], wrench[:, 0])  # a tool angle the wrench tells
    tool_pose = torch.zeros(count, 6)
    tool_pose[:, 3] = angle + math.pi  # about x: tool_angles' convention is off by pi
    assert torch.allclose(torch.cos(tool_angles(pose6_to_matrix(tool_pose)) - angle),
                          torch.ones(count), atol=1e-6)
    tool_pose[:8] = float('nan')  # states without a recorded pose do not count
    data = {'tactile': tactile, 'wrench': wrench, 'tool_pose': tool_pose,
            'next_tactile': tactile, 'next_wrench': wrench, 'next_tool_pose': tool_pose,
            'tool': torch.zeros(count, dtype=torch.long)}
    model = make_model('membrane', TactileAutoencoder()).eval()
    frozen = {k: v.clone() for k, v in model.state_dict().items()}
    module = ReadoutModule(model, torch.randn(1, 64, 3) * 0.05)
    optimizer = module.configure_optimizers()

    def rms_deg():
        error = readout_losses(model, module.models, data)['angle_error']
        return math.degrees(float(error.pow(2).mean().sqrt()))
    before = rms_deg()
    for _ in range(200):
        optimizer.zero_grad()
        readout_losses(model, module.models, data)['readout'].backward()
        optimizer.step()
    after = rms_deg()
    assert before > 45.0 and after < 10.0, (before, after)
    assert all(torch.equal(frozen[k], v) for k, v in model.state_dict().items() if k in frozen)


def test_turns_are_scored_against_the_recorded_ones_by_error_and_slope():
    count = 64
    g = torch.Generator().manual_seed(1)
    action = torch.zeros(count, 4)
    action[:, 0] = 0.02
    action[:, 3] = (torch.rand(count, generator=g) - 0.5) * 0.6  # dphi
    tool_pose = torch.zeros(count, 6)
    tool_pose[:, 3] = math.pi + 0.3  # 0.3 rad in hand
    tool_pose[:8] = float('nan')  # no recorded pose: not scored
    model = make_model('jacobian')
    assert predicts_turns(model) and not predicts_turns(make_model('fixed'))
    predicted = model.step(model.observe(None, torch.zeros(count, 6), torch.zeros(count, 6),
                                         tool_pose), None, action).tool_pose

    def scored(next_tool_pose):
        transitions = Transitions(
            torch.zeros(count, 2, 20, 25), torch.zeros(count, 6), torch.zeros(count, 6),
            tool_pose, action, torch.zeros(count, 2, 20, 25), torch.zeros(count, 6),
            torch.zeros(count, 6), next_tool_pose, torch.zeros(count, dtype=torch.long),
            torch.zeros(1, 8, 3), ['tool'])
        return evaluate_turns(model, transitions.models, transitions)
    exact = scored(predicted)
    assert exact['turn_rms_deg'] == pytest.approx(0.0, abs=1e-3)
    assert exact['turn_slope'] == pytest.approx(1.0, abs=1e-4)
    # the tool turned twice as far as the Jacobian model says: its turns are half-size
    doubled = predicted.clone()
    doubled[:, 3] = tool_pose[:, 3] + 2 * (predicted[:, 3] - tool_pose[:, 3])
    assert scored(doubled)['turn_slope'] == pytest.approx(0.5, abs=1e-3)


def test_checkpoint_round_trip_gives_identical_outputs_and_clear_errors(tmp_path):
    tactile, wrench, grasp, tool, action = random_states()
    model = make_model('membrane', TactileAutoencoder()).eval()
    path = save_checkpoint(tmp_path / 'm.pt', model, 'pivoting', {'lr': 1e-3}, {'x': 1.0})
    loaded, content = load_checkpoint(path, kind='membrane', task='pivoting')
    assert content['config'] == {'lr': 1e-3}
    with torch.no_grad():
        z = model.embed_objects(torch.randn(1, 64, 3) * 0.05).expand(5, -1)
        a = model.step(model.observe(tactile, wrench, grasp), z, action)
        b = loaded.step(loaded.observe(tactile, wrench, grasp), z, action)
    assert torch.equal(model.decode(a), loaded.decode(b)) and torch.equal(a.wrench, b.wrench)
    with pytest.raises(CheckpointError, match='expected kind'):
        load_checkpoint(path, kind='linear')
    with pytest.raises(CheckpointError, match='no such checkpoint'):
        load_checkpoint(tmp_path / 'missing.pt')
    (tmp_path / 'bad.pt').write_bytes(b'not a checkpoint at all')
    with pytest.raises(CheckpointError, match='bad.pt: not a loadable checkpoint'):
        read_checkpoint(tmp_path / 'bad.pt')
    content['version'] = 99
    torch.save(content, tmp_path / 'old.pt')
    with pytest.raises(CheckpointError, match='version 99'):
        read_checkpoint(tmp_path / 'old.pt')
    content['version'] = 1
    content['state_dict'] = {k: v for k, v in content['state_dict'].items() if 'net' not in k}
    torch.save(content, tmp_path / 'partial.pt')
    with pytest.raises(CheckpointError, match='weights do not fit'):
        load_checkpoint(tmp_path / 'partial.pt')


def test_jacobian_drawing_action_makes_a_rigid_marker_upright_on_the_line():
    # a marker 12 cm long, its tip at tool z = -0.1, tilted 20 degrees in the grasp
    model = np.stack([np.zeros(60), np.zeros(60), np.linspace(-0.10, 0.02, 60)], 1)
    tilt = math.radians(20)
    tool = np.eye(4)
    tool[1:3, 1:3] = [[math.cos(tilt), -math.sin(tilt)], [math.sin(tilt), math.cos(tilt)]]
    grasp = np.eye(4)
    grasp[:3, 3] = [0.0, -0.1, 0.12]
    line = DrawingLine(press=0.002, step=0.015)
    action = jacobian_drawing_action(grasp, tool, model, 0.015, line)
    moved = grasp @ action_to_delta_matrix(action) @ tool
    points = model @ moved[:3, :3].T + moved[:3, 3]
    tip = points[np.argmin(points[:, 2])]
    before = (grasp @ tool)[:3, :3] @ model[0] + (grasp @ tool)[:3, 3]
    np.testing.assert_allclose(moved[:3, 2], [0, 0, 1], atol=1e-9)  # upright, tip down
    assert tip[2] == pytest.approx(-0.002) and tip[1] - before[1] == pytest.approx(0.015)


def test_pivoting_policy_keeps_the_width_band_and_the_space():
    space = pivoting_space()
    policy = PivotingPolicy(space, np.random.default_rng(0))
    policy.start_sequence(0.010)
    actions = np.array([policy.act()[0] for _ in range(200)])
    assert np.all(actions[:, 0] >= 0.008 - 1e-12) and np.all(actions[:, 0] <= 0.013 + 1e-12)
    assert all(space.contains(a) for a in actions)
    assert actions[:, 1].std() > 0.01  # dy spans the space
    assert actions[:, 2].max() > 0.015  # and dz, lifts included


def test_a_pressed_pivoting_policy_lifts_no_more_than_its_max_lift():
    space = pivoting_space()
    policy = PivotingPolicy(space, np.random.default_rng(0), max_lift=0.002)
    policy.start_sequence(0.010)
    actions = np.array([policy.act()[0] for _ in range(200)])
    assert actions[:, 2].max() <= 0.002 and actions[:, 2].min() < -0.012
    assert all(space.contains(a) for a in actions)
    below = PivotingPolicy(space, np.random.default_rng(0), max_lift=-1.0)  # below the box
    below.start_sequence(0.010)
    assert below.act()[0][2] == pytest.approx(space.low[2])


def test_settle_detector_waits_for_the_motion_to_stop():
    detector = SettleDetector(window_s=0.3)
    rng = np.random.default_rng(0)
    pose = np.eye(4)
    for i in range(40):  # moving 1 mm per 10 ms
        pose[1, 3] = 0.001 * i
        detector.add(i * 10_000_000, pose.copy(), 0.01, rng.normal(0, 0.03, 6))
    assert not detector.settled_since(0)
    for i in range(40, 80):  # holding still, noisy wrench
        detector.add(i * 10_000_000, pose.copy(), 0.01, rng.normal(0, 0.03, 6))
    assert detector.settled_since(0)
    assert not detector.settled_since(75 * 10_000_000)  # not a whole window since then


def test_settle_detector_takes_inputs_as_they_arrive_and_samples_at_each_wrench():
    detector = SettleDetector(window_s=0.3)
    detector.received('wrench', 0, np.zeros(6))  # no pose or width yet: no sample
    detector.received('tool_pose', 0, np.eye(4))  # not a state input: ignored
    assert not detector.samples
    pose = np.eye(4)
    detector.received('grasp_pose', 1, pose)
    detector.received('width', None, 0.02)
    for i in range(2, 40):
        detector.received('wrench', i * 10_000_000, np.zeros(6))
    assert len(detector.samples) == 38 and detector.settled_since(0)
    pose = pose.copy()
    pose[1, 3] = 0.01  # a move: the next samples take it
    detector.received('grasp_pose', 41, pose)
    for i in range(40, 50):
        detector.received('wrench', i * 10_000_000, np.zeros(6))
    assert not detector.settled_since(0)


def test_markers_round_trip_and_reject_other_text():
    assert parse_marker(marker('action', step=1, action=[0.1]))['action'] == [0.1]
    with pytest.raises(ValueError, match='not JSON'):
        parse_marker('{oops')
    with pytest.raises(ValueError, match='not a collection marker'):
        parse_marker('{"event": "party"}')
