"""LSTD-Q on the critics' last-layer features against their TD-trained heads (issue 14, item 2).

    python benchmarks/lstd_probe.py CHECKPOINT.zip ...    # run checkpoints (critic_quality.load)

For each checkpoint: every critic's window R² (each window policy predicted on its own states,
as ABS scores its critics) with the critics as trained, then with each network's tanh head
replaced by a linear head solved in closed form by LSTD-Q for the current center θ:
w = (Φᵀ(Φ − γ(1 − d)Φ′)/N + λI)⁻¹ Φᵀ(r/scale)/N, where Φ are the target network's last hidden
features (and a 1) at 50,000 replay transitions (s, a) and Φ′ at (s′, π_θ(s′)). Also the
correlation of each critic's predicted differences with the measured ones. A probe: the
critics' training is untouched and nothing of it is in the method.
"""

import sys
from pathlib import Path

import numpy as np
import torch

from bps.critics.validation import r_squared
from critic_quality import load, validated  # a checkpoint's ABS method; its center
from r2_ceiling import window_predictions


class LSTDCritics:
    """The ensemble's target features with LSTD-Q heads; `q_mean` as CriticEnsemble's."""

    def __init__(self, ens, m, lam, n):
        self.ens, self.critics, self.dtype = ens, ens.critics, ens.dtype
        center, pol = validated(m)  # the center the TD heads were validated for
        buf = m.buffer
        g = torch.Generator().manual_seed(0)
        idx = torch.randint(0, buf.size, (min(n, buf.size),), generator=g)
        b = buf.gather(idx, pol.normalizer, ens.dtype)
        theta = torch.as_tensor(center, dtype=ens.dtype)
        env = m.config.env
        with torch.no_grad():
            E = 2 * ens.critics
            x = torch.cat([b.obs, b.actions], -1).expand(E, -1, -1)
            xn = torch.cat([b.next_obs, pol.actions(theta, b.next_obs)], -1).expand(E, -1, -1)
            phi = ens.target.features(x).double()
            phin = ens.target.features(xn).double()
        ones = torch.ones(*phi.shape[:-1], 1, dtype=torch.float64)
        phi, phin = torch.cat([phi, ones], -1), torch.cat([phin, ones], -1)
        disc = (env.gamma * (1 - b.terminated.double()))[None, :, None]
        r = (b.rewards.double() / env.reward_scale)
        N = phi.shape[1]
        ridge = lam * torch.eye(phi.shape[-1], dtype=torch.float64)
        A = phi.transpose(1, 2) @ (phi - disc * phin) / N + ridge
        rhs = phi.transpose(1, 2) @ r[None, :, None] / N
        self.w = torch.linalg.solve(A, rhs)[..., 0]  # E x (h+1)

    def q_mean(self, obs, actions):
        return self.ens.q_mean(obs, actions, networks=self.heads)

    def heads(self, x):
        """The LSTD-Q heads on the target networks' features: `2K x n x in` to `2K x n`."""
        with torch.no_grad():
            phi = self.ens.target.features(x).double()
        return ((phi @ self.w[:, :-1, None])[..., 0] + self.w[:, -1:]).float()


def report(name: str, y: np.ndarray, predictions: np.ndarray) -> str:
    r2 = " ".join(f"{v:.2f}" for v in r_squared(y, predictions))
    corr = " ".join(f"{np.corrcoef(p, y)[0, 1]:.2f}" for p in predictions)
    return f"  {name}: R² {r2}; correlation {corr}"


def main() -> None:
    torch.set_num_threads(1)
    for path in map(Path, sys.argv[1:]):
        m = load(path)
        W = m.config.bo.window
        X, y = np.stack(m.X[-W:]), np.array(m.y[-W:])
        print(f"{path}: iteration {m.iteration}, {m.buffer.size} transitions")
        print(report("TD-trained heads", y, window_predictions(m, X, W, None)))
        for lam in (1e-2, 1e-1, 1.0):
            lstd = LSTDCritics(m.ensemble, m, lam, 50_000)
            predicted = window_predictions(m, X, W, None, ensemble=lstd)
            print(report(f"LSTD-Q heads, λ = {lam}", y, predicted), flush=True)


if __name__ == "__main__":
    main()
