"""Model Predictive Path Integral control (appendix A.4, table 3), batched in torch.

Each step: sample N action sequences of horizon T around the nominal sequence U (Gaussian
noise, sigma per action dimension), clamp them into the action space, roll every sample
forward through the dynamics at once (one batch of N states per time step, no loop over
samples), sum the running costs, weight each sample by exp(-(cost - min cost) / lambda),
move U to the weighted mean of the samples, send U's first action, and shift U by one step
(the new last action is the action-space mean, where U starts). With `iterations` above 1
(ours; the paper samples once per step), the sampling and the update are repeated around
the updated U before its first action is sent: the step may then move further from the
nominal than one round of noise reaches.

Names as in the paper: lambda (the temperature), horizon T, num_samples N, noise_sigma.
The paper's action cost is R = 0, so the update uses the sampled sequences' costs only.
"""

from bubble_perception.device import resolve_device
import torch


class MPPI:
    """MPPI over a batched model.

    Args:
        dynamics: f(state, action (N, 4)) -> next state, batched over N samples; the state
            is whatever the model uses (a tensor or an object that `repeat_state` expands).
        running_cost: c(state, action (N, A), t) -> (N,) cost of the state reached.
        action_low, action_high: (A,) the action space; samples are clamped into it.
        noise_sigma: (A,) standard deviation of the sampling noise per action dimension.
        num_samples, horizon, lambda_: N, T and the temperature.
        repeat_state: g(state, N) -> the state repeated for N samples (default: expand a
            (1, ...) or (...) tensor).
        seed: seeds the sampling noise (same seed, same actions).
        iterations: rounds of sampling and update per command (1: the paper's).
        trajectory_cost: h(state, actions (N, T, A)) -> (N,) total costs, instead of
            stepping `dynamics` and summing `running_cost` (for a model that evaluates
            all N x T states in one batch); dynamics and running_cost are then unused.
    """

    def __init__(self, dynamics, running_cost, action_low, action_high, noise_sigma,
                 num_samples=100, horizon=2, lambda_=0.01, repeat_state=None, seed=0,
                 device='cpu', dtype=torch.float32, trajectory_cost=None, iterations=1):
        self.dynamics, self.running_cost = dynamics, running_cost
        self.trajectory_cost = trajectory_cost or self._stepped_cost
        self.device, self.dtype = resolve_device(device), dtype
        as_tensor = lambda v: torch.as_tensor(v, dtype=dtype, device=self.device)  # noqa
        self.low, self.high = as_tensor(action_low), as_tensor(action_high)
        self.sigma = as_tensor(noise_sigma)
        self.N, self.T, self.lambda_ = int(num_samples), int(horizon), float(lambda_)
        if int(iterations) < 1:
            raise ValueError(f'MPPI needs at least one iteration per command, got {iterations}')
        self.iterations = int(iterations)
        self.repeat_state = repeat_state or _repeat_tensor
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        self.u_init = (self.low + self.high) / 2  # the action-space mean (appendix A.4)
        self.reset()
        self.last = {}

    def set_bounds(self, dimension, low, high, nominal, sigma):
        """Bound action `dimension` to [low, high] with noise `sigma` around `nominal`.

        `nominal` is where the sequence starts (`u_init`), and the current nominal sequence
        moves there too: kept from before, it would lie where the old bounds put it.
        """
        self.low[dimension], self.high[dimension] = low, high
        self.u_init[dimension], self.sigma[dimension] = nominal, sigma
        self.U[:, dimension] = nominal

    def reset(self):
        """Start again from the nominal sequence at `u_init` (the action-space mean unless set)."""
        self.U = self.u_init.expand(self.T, -1).clone()

    def sample(self):
        """Return N clamped action sequences (N, T, A) around U."""
        noise = torch.randn((self.N, self.T, len(self.sigma)), generator=self.generator,
                            device=self.device, dtype=self.dtype) * self.sigma
        return torch.maximum(torch.minimum(self.U + noise, self.high), self.low)

    def _stepped_cost(self, state, actions):
        """Return the total cost (N,) of action sequences (N, T, A) from a state."""
        state = self.repeat_state(state, len(actions))
        cost = torch.zeros(len(actions), device=self.device, dtype=self.dtype)
        for t in range(actions.shape[1]):  # the horizon: T steps, each one batch of N
            state = self.dynamics(state, actions[:, t])
            cost = cost + self.running_cost(state, actions[:, t], t)
        return cost

    def command(self, state):
        """Return the action (A,) to send from `state`, and update and shift U."""
        for _ in range(self.iterations):
            self._update(state)
        action = self.U[0].clone()
        self.U = torch.cat([self.U[1:], self.u_init[None]])
        return action

    def _update(self, state):
        """Sample around U, and move U to the samples' cost-weighted mean."""
        actions = self.sample()
        cost = self.trajectory_cost(state, actions)
        cost = torch.nan_to_num(cost, nan=float('inf'))  # a failed rollout gets no weight
        finite = torch.isfinite(cost)
        # both cases as tensors, no Python `if` on a value: on CUDA that would wait for
        # the rollouts. Where every rollout failed, the nominal sequence is kept.
        any_finite = finite.any()
        best = torch.where(finite, cost, torch.inf).min()
        weights = torch.where(finite, torch.exp(-(cost - best) / self.lambda_),
                              torch.zeros_like(cost))
        # the best sample weighs 1, so the sum is at least 1 where any rollout is finite
        weights = torch.where(any_finite, weights / weights.sum().clamp(min=1.0),
                              torch.full_like(cost, 1.0 / len(cost)))
        actions = torch.where(any_finite, actions, self.U.expand_as(actions))
        self.U = (weights[:, None, None] * actions).sum(0)
        self.last = {'cost': cost, 'weights': weights, 'min_cost': cost.min()}


def _repeat_tensor(state, count):
    state = torch.as_tensor(state)
    if state.dim() == 1:
        state = state[None]
    return state.expand(count, *state.shape[1:])
