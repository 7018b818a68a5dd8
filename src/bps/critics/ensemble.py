"""K independent twin critics (2K networks) trained by TD against the current center policy.

TD target (ALGORITHM §6): y = r/scale + γ (1 − terminated) min_{twin} Q_targ(s', π_θ(s')),
with π_θ the current center; Adam, Polyak averaging of the targets every `target_every` steps.
Options (ABSConfig) change the twin rule, the target schedule (τ = 1: hard syncs), how the
minibatch is drawn, and mix in Monte-Carlo targets from the center's own rollouts.
Each critic k draws its own minibatch (its twin heads share it), so the members are trained
independently, in one batched computation.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from bps.config import ABSConfig, TwinTarget
from bps.critics.networks import EnsembleMLP
from bps.critics.replay import ReplayBuffer
from bps.critics.targets import CenterReturns, TDBatch, TDProblem
from bps.policies.torch_form import PolicyForm
from bps.state import (
    State,
    check_keys,
    instance,
    load_module_state,
    load_optimizer_state,
    load_torch_generator_state,
    module_state,
    optimizer_state,
    torch_generator_state,
)

EVAL_ROWS = 256
"""`q_mean` runs its rows through the networks in blocks of this many: each block's hidden
layers (2K x 256 x h) stay in the CPU's cache, which made the evaluation 2–3× faster than one
pass over all rows (docs/findings.md, "Critic evaluation in blocks"). A row's value does not depend
on the block it is in, so the numbers are the same."""
MIN_BLOCK_ROWS = 64
"""No block is smaller than this (unless all the rows are): torch multiplies very small matrices
(m·k·n < 400) with its own loop instead of BLAS, which rounds differently, so a short last
block (e.g. 1 row into the 64 → 1 output layer) would change the values."""


def block_bounds(n: int) -> list[tuple[int, int]]:
    """[start, end) of `q_mean`'s blocks of `n` rows: EVAL_ROWS each, the last one taking a
    remainder shorter than MIN_BLOCK_ROWS."""
    starts = list(range(0, n, EVAL_ROWS))
    if len(starts) > 1 and n - starts[-1] < MIN_BLOCK_ROWS:
        starts.pop()
    return list(zip(starts, [*starts[1:], n], strict=True)) if n else []


class CriticEnsemble:
    def __init__(self, critics: int, obs_dim: int, act_dim: int, hidden: int, dropout: float,
                 lr: float, seed: int, dtype: torch.dtype = torch.float32) -> None:
        self.critics, self.obs_dim, self.act_dim, self.lr = critics, obs_dim, act_dim, lr
        self.generator = torch.Generator().manual_seed(seed)
        self.sampler = torch.Generator().manual_seed(seed + 1)  # minibatch indices (torch path)
        self.online = EnsembleMLP(2 * critics, obs_dim + act_dim, hidden, dropout, self.generator,
                                  dtype)
        self.target = copy.deepcopy(self.online).eval()
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=lr, fused=True)
        self.dtype = dtype
        self.steps = 0
        self.version = 0
        """Counts the changes to the critics' values (training, re-initialization): what was
        computed from them is valid while it stays the same."""

    # --- state ---------------------------------------------------------------------------------
    STATE_KEYS = ("online", "target", "online_training", "optimizer", "generator", "sampler",
                  "steps", "version")

    def state_dict(self) -> State:
        """The networks, Adam's state, both generators and the counters (the sizes, learning
        rate and dtype are the constructor's)."""
        return {"online": module_state(self.online), "target": module_state(self.target),
                "online_training": self.online.training,
                "optimizer": optimizer_state(self.optimizer),
                "generator": torch_generator_state(self.generator),
                "sampler": torch_generator_state(self.sampler),
                "steps": self.steps, "version": self.version}

    def load_state_dict(self, state: State) -> None:
        s = check_keys(state, self.STATE_KEYS, "the critic ensemble")
        load_module_state(self.online, s["online"], "critics.online")
        load_module_state(self.target, s["target"], "critics.target")
        self.online.train(instance(s["online_training"], bool, "critics.online_training"))
        load_optimizer_state(self.optimizer, s["optimizer"], "critics.optimizer")
        load_torch_generator_state(self.generator, s["generator"], "critics.generator")
        load_torch_generator_state(self.sampler, s["sampler"], "critics.sampler")
        self.steps = instance(s["steps"], int, "critics.steps")
        self.version = instance(s["version"], int, "critics.version")

    # --- evaluation ------------------------------------------------------------------------------
    def q_mean(self, obs: Tensor, actions: Tensor,
               networks: Callable[[Tensor], Tensor] | None = None) -> Tensor:
        """Q̄_k: each critic's target networks averaged over its twin heads.

        `obs` (`b x o`, normalized) is shared; `actions` is `b x a` or `q x b x a`.
        Returns `K x b` or `K x q x b`. `networks` replaces the target networks (a map from
        `2K x n x (o + a)` inputs to `2K x n` values), for probes of other heads.
        """
        networks = self.target if networks is None else networks
        if actions.dim() == 3:
            obs = obs.expand(actions.shape[0], *obs.shape)
        x = torch.cat([obs, actions], -1)
        rows = x.reshape(-1, x.shape[-1])
        blocks = [networks(rows[i:j].expand(2 * self.critics, -1, -1))
                  for i, j in block_bounds(len(rows))]
        q = (torch.cat(blocks, -1) if blocks else rows.new_zeros(2 * self.critics, 0))
        return q.reshape(self.critics, 2, *x.shape[:-1]).mean(1)

    # --- training --------------------------------------------------------------------------------
    def train(self, steps: int, buffer: ReplayBuffer, problem: TDProblem, settings: ABSConfig,
              rng: np.random.Generator, center_returns: CenterReturns | None = None,
              recent: int | None = None) -> float:
        """`steps` TD steps on minibatches from `buffer`; returns the mean TD loss per network.

        `problem` says whose Q is estimated (the center θ, its policy form and the MDP's γ and
        reward scale); `settings` how (batch, targets, twin rule, sampling; ABSConfig's fields).
        With `settings.center_return_fraction` > 0, that share of each minibatch comes from
        `center_returns` (the center's own rollouts) with Monte-Carlo targets. `recent` (default
        `settings.recent_transitions`) is how many of the newest rows `recent_fraction` draws from.
        """
        recent = settings.recent_transitions if recent is None else recent
        if steps <= 0 or buffer.size == 0:
            return float("nan")
        self.version += 1
        self.online.train()
        K, B, total = self.critics, settings.batch_size, 0.0
        theta = torch.as_tensor(problem.theta, dtype=self.dtype)
        m = 0
        if (center_returns is not None and settings.center_return_fraction > 0
                and settings.minibatch_indices == "torch"):  # the numpy path keeps old numbers
            m = int(round(settings.center_return_fraction * B))
        for _ in range(steps):
            if settings.minibatch_indices == "numpy":
                index = buffer.sample(rng, (K, B))
            else:
                index = buffer.sample_torch(self.sampler, (K, B - m), settings.recent_fraction,
                                            recent)
            b = buffer.gather(index, problem.policy.normalizer, self.dtype)
            step = TDBatch(b.obs, b.actions, b.rewards / problem.reward_scale,
                           problem.gamma * (1.0 - b.terminated), b.next_obs)
            if m > 0:
                assert center_returns is not None
                step = TDBatch(*[torch.cat(pair, 1) for pair in zip(
                    step, center_returns.sample(self.sampler, (K, m)), strict=True)])
            total += self.td_step(step, theta, problem.policy, settings)
        self.online.eval()
        return total / steps / (2 * K)

    def td_step(self, batch: TDBatch, theta: Tensor, policy: PolicyForm,
                settings: ABSConfig) -> float:
        """One Adam step on Σ_k mean_b (Q_k(s, a) − y)², y = base + discount · twin(Q_targ(s′,
        π_θ(s′))), for the `K x b` minibatch `batch`; then the target schedule. Returns the loss."""
        y = self.td_targets(batch, theta, policy, settings.twin_target)
        return self.regress(batch.obs, batch.actions, y, settings.tau, settings.target_every)

    def regress(self, obs: Tensor, actions: Tensor, y: Tensor, tau: float,
                target_every: int) -> float:
        """One Adam step on Σ_k mean_b (Q_k(s, a) − y_k)² for targets `y` (`K x b`; both
        networks of critic k regress onto y_k), then the target schedule (Polyak τ every
        `target_every` steps). Returns the loss."""
        K, B = self.critics, obs.shape[1]
        x = torch.cat([obs, actions], -1)
        q = self.online(x.repeat_interleave(2, 0), self.generator).reshape(K, 2, B)
        loss = ((q - y.unsqueeze(1)) ** 2).mean(-1).sum()  # a sum: members stay independent
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.steps += 1
        if self.steps % target_every == 0:
            self._polyak(tau)
        return float(loss.detach())

    def td_targets(self, batch: TDBatch, theta: Tensor, policy: PolicyForm,
                   twin: TwinTarget = "min") -> Tensor:
        """y = base + discount · twin(Q_targ(s′, π_θ(s′))) per critic: `K x b`, from the
        normalized bootstrap states `batch.next_obs` (`K x b x o`). One-step TD has base r/scale
        and discount γ(1 − terminated); `twin` is the minimum (the paper) or the mean."""
        with torch.no_grad():
            x_next = torch.cat([batch.next_obs, policy.actions(theta, batch.next_obs)], -1)
            q = self.target(x_next.repeat_interleave(2, 0)).reshape(self.critics, 2, -1)
            q_next = q.min(1).values if twin == "min" else q.mean(1)
            return batch.base + batch.discount * q_next

    def _polyak(self, tau: float) -> None:
        """θ_targ ← θ_targ + τ (θ − θ_targ); τ = 1 is a hard copy (a fitted-Q round ends)."""
        with torch.no_grad():
            for p_t, p in zip(self.target.parameters(), self.online.parameters(), strict=True):
                if tau == 1.0:
                    p_t.copy_(p)
                else:
                    p_t.lerp_(p, tau)

    # --- resets ----------------------------------------------------------------------------------
    def reset_optimizer(self) -> None:
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=self.lr, fused=True)

    def reinitialize(self, critic: int) -> None:
        """Fresh online and target weights for both twin heads of critic `critic`."""
        self.version += 1
        for head in (2 * critic, 2 * critic + 1):
            self.online.reinitialize(head, self.generator)
        with torch.no_grad():
            for p_t, p in zip(self.target.parameters(), self.online.parameters(), strict=True):
                p_t[2 * critic : 2 * critic + 2].copy_(p[2 * critic : 2 * critic + 2])
