"""K independent twin critics (2K networks) trained by TD against the current center policy.

TD target (ALGORITHM §6): y = r/scale + γ (1 − terminated) min_{twin} Q_targ(s', π_θ(s')),
with π_θ the current center; Adam, Polyak averaging of the targets every `target_every` steps.
Each critic k draws its own minibatch (its twin heads share it), so the members are trained
independently, in one batched computation.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
from torch import Tensor

from bps.config import TwinTarget
from bps.critics.networks import EnsembleMLP
from bps.critics.replay import ReplayBuffer


class CriticEnsemble:
    def __init__(self, critics: int, obs_dim: int, act_dim: int, hidden: int, dropout: float,
                 lr: float, seed: int, dtype: torch.dtype = torch.float32) -> None:
        self.critics, self.obs_dim, self.act_dim, self.lr = critics, obs_dim, act_dim, lr
        self.generator = torch.Generator().manual_seed(seed)
        self.online = EnsembleMLP(2 * critics, obs_dim + act_dim, hidden, dropout, self.generator,
                                  dtype)
        self.target = copy.deepcopy(self.online).eval()
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=lr, fused=True)
        self.dtype = dtype
        self.steps = 0

    # --- state that pickles (torch generators do not) ---------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["generator"] = self.generator.get_state()
        state["optimizer"] = self.optimizer.state_dict()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        generator = torch.Generator()
        generator.set_state(state["generator"])
        optimizer_state = state["optimizer"]
        self.__dict__.update(state)
        self.generator = generator
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=self.lr, fused=True)
        self.optimizer.load_state_dict(optimizer_state)

    # --- evaluation ------------------------------------------------------------------------------
    def q_mean(self, obs: Tensor, actions: Tensor) -> Tensor:
        """Q̄_k: each critic's target networks averaged over its twin heads.

        `obs` (`b x o`, normalized) is shared; `actions` is `b x a` or `q x b x a`.
        Returns `K x b` or `K x q x b`.
        """
        if actions.dim() == 3:
            obs = obs.expand(actions.shape[0], *obs.shape)
        x = torch.cat([obs, actions], -1)
        flat = x.reshape(1, -1, x.shape[-1]).expand(2 * self.critics, -1, -1)
        q = self.target(flat).reshape(self.critics, 2, *x.shape[:-1])
        return q.mean(1)

    # --- training --------------------------------------------------------------------------------
    def train(self, steps: int, buffer: ReplayBuffer, center_W: np.ndarray, shift: np.ndarray,
              scale: np.ndarray, reward_scale: float, gamma: float, batch_size: int, tau: float,
              target_every: int, rng: np.random.Generator, twin: TwinTarget = "min") -> float:
        """`steps` TD steps on minibatches from `buffer`; returns the mean TD loss per critic.

        `center_W` (`a x o`) is the center policy (u = tanh(W ŝ)); `shift`/`scale` normalize s.
        `twin` combines the twin target networks at (s', π_θ(s')): their minimum (the paper)
        or their mean.
        """
        if steps <= 0 or buffer.size == 0:
            return float("nan")
        self.online.train()
        W = torch.as_tensor(center_W, dtype=self.dtype)
        mu, sd = torch.as_tensor(shift, dtype=self.dtype), torch.as_tensor(scale, dtype=self.dtype)
        K, total = self.critics, 0.0
        for _ in range(steps):
            b = buffer.sample(rng, (K, batch_size))
            obs = (torch.as_tensor(b.obs, dtype=self.dtype) - mu) / sd
            next_obs = (torch.as_tensor(b.next_obs, dtype=self.dtype) - mu) / sd
            y = self.td_targets(next_obs, torch.as_tensor(b.rewards, dtype=self.dtype),
                                torch.as_tensor(b.terminated, dtype=self.dtype), W, reward_scale,
                                gamma, twin)
            x = torch.cat([obs, torch.as_tensor(b.actions, dtype=self.dtype)], -1)
            q = self.online(x.repeat_interleave(2, 0), self.generator).reshape(K, 2, batch_size)
            loss = ((q - y.unsqueeze(1)) ** 2).mean(-1).sum()  # a sum: members stay independent
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            self.steps += 1
            if self.steps % target_every == 0:
                self._polyak(tau)
            total += float(loss.detach())
        self.online.eval()
        return total / steps / (2 * K)

    def td_targets(self, next_obs: Tensor, rewards: Tensor, terminated: Tensor, center_W: Tensor,
                   reward_scale: float, gamma: float, twin: TwinTarget = "min") -> Tensor:
        """y = r/scale + γ (1 − terminated) · twin(Q_targ(s', π_θ(s'))) per critic: `K x b`,
        from normalized `next_obs` (`K x b x o`)."""
        with torch.no_grad():
            x_next = torch.cat([next_obs, torch.tanh(next_obs @ center_W.T)], -1)
            q = self.target(x_next.repeat_interleave(2, 0)).reshape(self.critics, 2, -1)
            q_next = q.min(1).values if twin == "min" else q.mean(1)
            return rewards / reward_scale + gamma * (1.0 - terminated) * q_next

    def _polyak(self, tau: float) -> None:
        with torch.no_grad():
            for p_t, p in zip(self.target.parameters(), self.online.parameters(), strict=True):
                p_t.lerp_(p, tau)

    # --- resets ----------------------------------------------------------------------------------
    def reset_optimizer(self) -> None:
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=self.lr, fused=True)

    def reinitialize(self, critic: int) -> None:
        """Fresh online and target weights for both twin heads of critic `critic`."""
        for head in (2 * critic, 2 * critic + 1):
            self.online.reinitialize(head, self.generator)
        with torch.no_grad():
            for p_t, p in zip(self.target.parameters(), self.online.parameters(), strict=True):
                p_t[2 * critic : 2 * critic + 2].copy_(p[2 * critic : 2 * critic + 2])
