"""The MPPI core: its update rule, and the pendulum swing-up against `pytorch-mppi`."""

import math

from bubble_mppi.mppi import MPPI
import pytest
import torch

DT, G, MASS, LENGTH = 0.05, 10.0, 1.0, 1.0
STEPS = 80


def pendulum(state, action):
    """Gym's Pendulum-v1, batched: state (N, 2) = (theta, theta dot), action (N, 1) N m."""
    theta, speed = state[:, 0], state[:, 1]
    torque = action[:, 0].clamp(-2.0, 2.0)
    speed = speed + (3 * G / (2 * LENGTH) * torch.sin(theta)
                     + 3.0 / (MASS * LENGTH ** 2) * torque) * DT
    speed = speed.clamp(-8.0, 8.0)
    return torch.stack([theta + speed * DT, speed], 1)


def pendulum_cost(state, action=None, t=None):
    angle = (state[:, 0] + math.pi) % (2 * math.pi) - math.pi
    return angle ** 2 + 0.1 * state[:, 1] ** 2


def episode(command, seed_state):
    state, total = seed_state.clone(), 0.0
    for _ in range(STEPS):
        action = command(state)
        state = pendulum(state[None], action.reshape(1, 1))[0]
        total += float(pendulum_cost(state[None])[0])
    return total


SETTINGS = {'samples': 500, 'horizon': 15, 'lambda': 1.0, 'sigma': 1.0}


def ours(seed):
    controller = MPPI(pendulum, pendulum_cost, [-2.0], [2.0], [SETTINGS['sigma']],
                      SETTINGS['samples'], SETTINGS['horizon'], SETTINGS['lambda'], seed=seed)
    return lambda state: controller.command(state)


def theirs(seed):
    from pytorch_mppi import MPPI as ReferenceMPPI
    torch.manual_seed(seed)
    controller = ReferenceMPPI(
        lambda s, a: pendulum(s, a), lambda s, a: pendulum_cost(s), 2,
        torch.tensor([[SETTINGS['sigma'] ** 2]]), num_samples=SETTINGS['samples'],
        horizon=SETTINGS['horizon'], lambda_=SETTINGS['lambda'], u_min=torch.tensor([-2.0]),
        u_max=torch.tensor([2.0]), u_init=torch.tensor([0.0]))
    return lambda state: controller.command(state)


def test_mppi_moves_the_nominal_sequence_to_the_cheapest_samples_and_shifts():
    # one dimension, cost = (a - 0.3)^2 at every step: U goes to 0.3, clamped into [-1, 1]
    controller = MPPI(lambda s, a: s, lambda s, a, t: (a[:, 0] - 0.3) ** 2 * 100, [-1.0], [1.0],
                      [0.5], num_samples=2000, horizon=3, lambda_=0.1, seed=1)
    action = controller.command(torch.zeros(1))
    assert action.shape == (1,) and abs(float(action[0]) - 0.3) < 0.05
    assert torch.equal(controller.U[-1], controller.u_init)  # shifted in at the mean
    assert abs(float(controller.U[0, 0]) - 0.3) < 0.05  # step 2 of the old plan
    again = MPPI(lambda s, a: s, lambda s, a, t: (a[:, 0] - 0.3) ** 2 * 100, [-1.0], [1.0],
                 [0.5], num_samples=2000, horizon=3, lambda_=0.1, seed=1)
    assert torch.equal(again.command(torch.zeros(1)), action)  # same seed, same action


def test_more_iterations_reach_a_target_beyond_one_round_of_noise():
    # the target 0.8 lies 8 sigma from the nominal 0: one round of samples falls short of
    # it, each further round resamples around the moved nominal and gets closer
    def reached(iterations):
        controller = MPPI(lambda s, a: s, lambda s, a, t: (a[:, 0] - 0.8) ** 2 * 100,
                          [-1.0], [1.0], [0.1], num_samples=200, horizon=1, lambda_=0.01,
                          seed=3, iterations=iterations)
        return float(controller.command(torch.zeros(1))[0])
    once, thrice, many = reached(1), reached(3), reached(20)
    assert once < 0.5 and abs(thrice - 0.8) < 0.1 and abs(many - 0.8) < 0.02
    with pytest.raises(ValueError, match='at least one iteration'):
        MPPI(lambda s, a: s, lambda s, a, t: a[:, 0], [-1.0], [1.0], [0.1], iterations=0)


def test_mppi_survives_rollouts_that_fail():
    cost = lambda s, a, t: torch.where(a[:, 0] > 0, torch.nan, a[:, 0] ** 2)  # noqa: E731
    controller = MPPI(lambda s, a: s, cost, [-1.0], [1.0], [0.5], 100, 2, 0.01, seed=0)
    action = controller.command(torch.zeros(1))
    assert torch.isfinite(action).all() and float(action[0]) <= 0.0
    nothing = MPPI(lambda s, a: s, lambda s, a, t: torch.full((len(a),), torch.nan),
                   [-1.0], [1.0], [0.5], 100, 2, 0.01)
    assert torch.equal(nothing.command(torch.zeros(1)), nothing.u_init)


def test_pendulum_swing_up_costs_within_ten_percent_of_pytorch_mppi():
    down = torch.tensor([math.pi, 0.0])
    seeds = range(3)
    our_cost = sum(episode(ours(seed), down) for seed in seeds)
    their_cost = sum(episode(theirs(seed), down) for seed in seeds)
    assert abs(our_cost - their_cost) <= 0.1 * their_cost, (our_cost, their_cost)
