"""ARS: augmented random search (Mania et al., NeurIPS 2018), variants V1, V2, V1-t, V2-t."""

from __future__ import annotations

import numpy as np

from bps.config import Config
from bps.envs.make import EnvSpec
from bps.envs.rollout import Episode
from bps.methods.base import Method, Metrics, Request, mean_objective, visited_states
from bps.state import State, array


class ARS(Method):
    name = "ars"
    STATE_KEYS = ("deltas",)

    def __init__(self, config: Config, spec: EnvSpec, seed: int) -> None:
        super().__init__(config, spec, seed)
        self.deltas: np.ndarray | None = None

    def state_dict(self) -> State:
        return {**super().state_dict(), "deltas": self.deltas}

    def _restore(self, state: State) -> None:
        super()._restore(state)
        deltas = state["deltas"]
        self.deltas = None if deltas is None else array(
            deltas, (self.config.ars.directions, self.shape.dim), "deltas")

    def upcoming_episodes(self) -> int:
        return 2 * self.config.ars.directions  # ± each direction, once

    def ask(self) -> Request:
        a = self.config.ars
        self.deltas = self.rng.standard_normal((a.directions, self.theta.shape[0]))
        policies = [self.policy(self.theta + sign * a.noise * delta)
                    for delta in self.deltas for sign in (1.0, -1.0)]
        return Request(policies, 1, "directions", True)

    def tell(self, episodes: list[list[Episode]]) -> Metrics:
        """θ ← θ + α/(b σ_R) Σ_{top b} (r⁺ − r⁻) δ."""
        a = self.config.ars
        assert self.deltas is not None, "tell() before ask()"
        r = np.array([mean_objective(g) for g in episodes]).reshape(a.directions, 2)
        r_plus, r_minus = r[:, 0], r[:, 1]
        b = a.top_b if a.variant.endswith("-t") else a.directions
        top = np.argsort(-np.maximum(r_plus, r_minus), kind="stable")[:b]
        sigma_R = float(np.std(np.concatenate([r_plus[top], r_minus[top]])))
        update = ((r_plus[top] - r_minus[top])[:, None] * self.deltas[top]).sum(0)
        step = a.step_size / (b * max(sigma_R, 1e-12)) * update
        self.theta = self.theta + step
        if a.variant.startswith("v2"):
            self.normalizer = self.normalizer.update(visited_states(episodes))
        self.iteration += 1
        self.deltas = None
        return {"ars/return_std": sigma_R, "step/norm": float(np.linalg.norm(step)),
                "ars/mean_objective": float(r.mean())}
