"""ABS: augmented Bayesian policy search (Kallel et al., ICLR 2024), ALGORITHM §5–7.

MPD's acquisition on a GP whose prior mean is the advantage mean m_θ of a critic ensemble,
and one capped step Δ = lr·Σ′⁻¹μ′ per iteration. After every new datum the critics are trained
on all transitions so far, scored by R² on the window, and re-weighted; at each new center
their Adam states are reset and the worst one is re-initialized if its R² < 0.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from bps.acquisition.gradient_information import GradientInformation, MPDAcquisition
from bps.config import Config
from bps.critics.advantage_mean import AdvantageMean, CenterAdvantages
from bps.critics.ensemble import CriticEnsemble
from bps.critics.replay import ReplayBuffer
from bps.critics.state_sample import StateSample
from bps.critics.targets import CenterReturns, TDProblem
from bps.critics.validation import (
    aggregated,
    aggregation_weights,
    critic_scores,
    fitted_aggregate,
    held_out_r_squared,
    predict_advantages,
    r_squared,
)
from bps.envs.make import EnvSpec
from bps.envs.rollout import Episode
from bps.errors import CheckpointError
from bps.gp.means import MeanFunction, ZeroMean
from bps.gp.model import GradientGP
from bps.methods.abs_state import (
    AdvantageMeans,
    CenterData,
    advantage_means_state,
    center_data,
    critic_point,
    restored_advantage_means,
    stacked,
)
from bps.methods.base import CENTER, RECHECK, Metrics, Request
from bps.methods.critic_turn import critic_turn, flat_prior
from bps.methods.local_bo import LocalBO
from bps.methods.torch_threads import torch_threads
from bps.methods.window import CriticPoint, Point
from bps.policies.torch_form import PolicyForm
from bps.state import State, array, check_keys, instance, tensor


class ABS(LocalBO):
    name = "abs"
    STATE_KEYS: tuple[str, ...] = (
        "ensemble", "buffer", "r2", "scores", "weights", "offset",
        "center_advantages", "advantage_means", "mean", "gp_mean", "advantages", "next_serial",
        "deferred_steps", "computed_for", "window_advantages")

    def __init__(self, config: Config, spec: EnvSpec, seed: int) -> None:
        super().__init__(config, spec, seed)
        a = config.abs
        released = a.mode == "released"
        self.aggregation = "mean" if released else a.aggregation  # B4
        self.reset_worst = a.reset_worst and not released  # B2
        critic_seed = int(np.random.SeedSequence(entropy=seed, spawn_key=(7,)).generate_state(1)[0])
        self.ensemble = CriticEnsemble(a.critics, spec.obs_dim, spec.act_dim, a.hidden, a.dropout,
                                       a.critic_lr, critic_seed)
        self.buffer = ReplayBuffer(spec.obs_dim, spec.act_dim, a.replay_capacity)
        self.r2 = np.zeros(a.critics)  # each critic's R² on the window (the paper's)
        self.scores = np.zeros(a.critics)  # the same as critic_score measures it (reset rule)
        self.weights = aggregation_weights(self.r2, "mean" if self.aggregation == "stacked"
                                           else self.aggregation)  # before any datum
        self.offset = 0.0  # b of m_θ (mean_offset)
        self.mean: AdvantageMean | None = None
        # What the critics computed, kept while they, the center and the normalizer stay the
        # same (between an iteration's queries, with query_training = last-query):
        self.next_serial = 0  # the number of the next window point (CriticPoint.serial)
        self.deferred_steps = 0  # the queries' TD steps, waiting for the last query
        self.computed_for: tuple[int, int] | None = None  # (critics' version, iteration)
        self.window_advantages: dict[int, torch.Tensor] = {}  # point's serial → A_k on own states
        self.advantages: CenterAdvantages | None = None  # A_k(x) on the center's states

    # --- state -------------------------------------------------------------------------
    def state_dict(self) -> State:
        """The critics, the replay, the scores, and the advantage means (m_θ and the GP's:
        shared ones once, with the computed advantages they share); the window's points carry
        their states and the take-back its centers' data."""
        window = self.window_advantages
        return {
            **super().state_dict(),
            "ensemble": self.ensemble.state_dict(), "buffer": self.buffer.state_dict(),
            "r2": self.r2, "scores": self.scores, "weights": self.weights, "offset": self.offset,
            **advantage_means_state(AdvantageMeans(
                self.mean, None if self.gp is None else self.gp.mean, self.advantages)),
            "next_serial": self.next_serial,
            "deferred_steps": self.deferred_steps, "computed_for": self.computed_for,
            "window_advantages": {"serials": list(window),
                                  "values": stacked(list(window.values()), self.ensemble)},
        }

    def _restore(self, state: State) -> None:
        critics = self.config.abs.critics
        self.ensemble.load_state_dict(state["ensemble"])
        self.buffer.load_state_dict(state["buffer"])
        shared = restored_advantage_means(state, self.ensemble, self.shape.dim)
        self.mean, self.advantages = shared.mean, shared.advantages
        super()._restore(state)
        if self.gp is not None:
            if shared.gp_mean is None:
                raise CheckpointError("gp_mean is None, but the state holds a GP")
            self.gp.mean = shared.gp_mean
        for name in ("r2", "scores", "weights"):
            setattr(self, name, array(state[name], (critics,), name))
        self.offset = instance(state["offset"], float, "offset")
        self.next_serial = instance(state["next_serial"], int, "next_serial")
        self.deferred_steps = instance(state["deferred_steps"], int, "deferred_steps")
        computed = state["computed_for"]
        if computed is not None and not (isinstance(computed, tuple) and len(computed) == 2
                                         and all(isinstance(v, int) for v in computed)):
            raise CheckpointError(f"computed_for is {computed!r}, expected (version, iteration)")
        self.computed_for = computed
        window = check_keys(state["window_advantages"], ("serials", "values"), "window_advantages")
        serials = instance(window["serials"], list, "window_advantages.serials")
        values = tensor(window["values"], (len(serials), critics), "window_advantages.values",
                        self.ensemble.dtype)
        self.window_advantages = dict(zip(serials, values, strict=True))

    def restored_point(self, value: Any, owner: str) -> Point:
        return critic_point(value, self.shape.dim, self.spec.obs_dim,
                            self.config.abs.validation_states > 0, owner)

    def restored_center_extra(self, value: Any, owner: str) -> CenterData:
        return center_data(value, self.spec.obs_dim, owner)

    def restored_gp_mean(self) -> MeanFunction:
        """A stand-in: `_restore` gives a restored GP its advantage mean afterwards."""
        return ZeroMean()

    def ask(self) -> Request:
        with torch_threads(self.config.abs.threads):
            return super().ask()

    def tell(self, episodes: list[list[Episode]]) -> Metrics:
        with torch_threads(self.config.abs.threads):
            return super().tell(episodes)

    @property
    def fits_on_mean_average(self) -> bool:
        return self.config.abs.mode == "released"  # B1

    def mean_function(self) -> MeanFunction:
        assert self.mean is not None, "the center is observed before the first GP fit"
        return self.mean

    def acquisition(self, gp: GradientGP, theta: np.ndarray) -> GradientInformation:
        """MPD's acquisition on the GP, or on its flat-prior twin (acquisition_mean=flat)."""
        if self.config.abs.acquisition_mean == "flat":
            gp = flat_prior(gp, theta)
        return MPDAcquisition(gp, theta)

    def step(self, gp: GradientGP, theta: np.ndarray) -> tuple[np.ndarray, Metrics]:
        """Δ = lr·Σ′⁻¹μ′; if mean_j |Δ_j| > c·b (b the upper lengthscale bound, c the step cap,
        the paper: 1), rescale it to c·b; after k take-backs in a row, to c·b/2ᵏ."""
        posterior = gp.gradient_posterior(theta)
        ascent = gp.ascent(theta, posterior)
        delta = self.config.abs.step_lr * ascent.direction
        # halved for each take-back in a row (--bo.take-back), the paper's cap otherwise
        b = (self.config.abs.step_cap * self.config.bo.lengthscale_bounds[1]
             / 2**self.take_back.in_a_row)
        size = float(np.mean(np.abs(delta)))
        if size > b:
            delta *= b / size
        return theta + delta, {"ascent/probability": ascent.probability,
                               "step/capped": float(size > b), "step/mean_abs_uncapped": size,
                               **critic_turn(gp, theta, posterior, ascent.direction)}

    def datum(self, theta: np.ndarray, episodes: list[Episode], role: str) -> CriticPoint:
        """The window's point with its own states (at most max_states, drawn ∝ γ^t), a
        sub-sample of validation_states for R², the normalizer it was played under and its
        transitions."""
        a, point = self.config.abs, super().datum(theta, episodes, role)
        sample = StateSample.from_episodes(episodes, a.max_states, self.rng)
        validation = (StateSample.from_episodes(episodes, a.validation_states, self.rng)
                      if a.validation_states > 0 else None)
        self.next_serial += 1
        return CriticPoint(point.theta, point.objective, point.noise, self.next_serial - 1,
                           sample, validation, self.normalizer, sum(e.length for e in episodes))

    def center_extra(self, point: Point, episodes: list[Episode]) -> CenterData:
        """A center measurement's own states (its point's), its mean objective Ĵ and, with
        center_return_fraction, its rollouts' returns for the TD targets: what m_θ is built on
        while the iteration goes on from it (the take-back's kept center)."""
        assert isinstance(point, CriticPoint), "ABS's window holds critic points"
        returns = None
        if self.config.abs.center_return_fraction > 0:
            env = self.config.env
            returns = CenterReturns.from_episodes(episodes, self.spec.action_low,
                                                  self.spec.action_high, env.gamma,
                                                  env.reward_scale, self.policy_form())
        return CenterData(point.sample, point.objective, returns)

    @property
    def center_data(self) -> CenterData:
        """The center data m_θ is built on, so that m_θ(θ) = Ĵ(θ) at the center the iteration
        goes on from: the kept center's (--bo.take-back; with κ = 0 every center is kept), with
        a recheck pending its old measurement until it is played again."""
        kept = self.take_back.kept
        assert kept is not None, "the center is observed before the critics are"
        return kept.extra

    def critic_points(self) -> list[CriticPoint]:
        """The window's points, oldest first."""
        points = [p for p in self.window if isinstance(p, CriticPoint)]
        assert len(points) == len(self.window), "ABS's window holds critic points"
        return points

    def observe(self, role: str, policies: list[np.ndarray], episodes: list[list[Episode]]) -> None:
        a = self.config.abs
        for group in episodes:
            for e in group:
                assert e.transitions is not None
                self.buffer.add(e.transitions, self.spec.action_low, self.spec.action_high)
        if role == RECHECK:
            self.computed_for = None  # the center may have changed within the iteration
        if role == CENTER and self.iteration > 0:
            self._reset()
        steps = self._steps_bought(role)
        if role == "query" and a.query_training == "last-query":  # all after the last query
            assert self.pending is not None, "observe() answers the pending request"
            self.deferred_steps += steps
            if self.pending.ends_iteration:
                steps, self.deferred_steps = self.deferred_steps, 0
            else:
                steps = 0
        self._train(steps)
        self._validate()

    def _steps_bought(self, role: str) -> int:
        """The TD steps a datum buys: the first fit's, else the fixed steps of its role."""
        a = self.config.abs
        if role == CENTER and self.iteration == 0:
            return a.td_steps_first
        return a.td_steps_query if role == "query" else a.td_steps_center

    def policy_form(self) -> PolicyForm:
        """The policies' squashed action as the critics see it, under the current normalizer."""
        return PolicyForm(self.spec.act_dim, self.spec.obs_dim, self.normalizer,
                          self.config.policy.squash, self.ensemble.dtype, self.shape.hidden)

    def _reset(self) -> None:
        """Primacy bias (§6): fresh Adam states for all; re-initialize the worst if R² < 0 (R² as
        critic_score measures it; with reset_count = c, the c worst that are)."""
        self.ensemble.reset_optimizer()
        if not self.reset_worst:
            return
        for worst in np.argsort(self.scores, kind="stable")[: self.config.abs.reset_count]:
            if not self.scores[worst] < 0:
                break
            self.ensemble.reinitialize(int(worst))
            self.metrics["critics/reinitialized"] = self.metrics.get("critics/reinitialized", 0) + 1

    def _train(self, steps: int) -> None:
        if steps <= 0:  # e.g. after a query whose steps wait for the last one
            return
        env = self.config.env
        start = time.perf_counter()
        problem = TDProblem(self.theta, self.policy_form(), env.gamma, env.reward_scale)
        loss = self.ensemble.train(steps, self.buffer, problem, self.config.abs, self.rng,
                                   self.center_data.returns, self.recent_transitions())
        self.metrics["critics/loss"] = loss
        self.metrics["critics/td_steps"] = self.metrics.get("critics/td_steps", 0) + steps
        self._add_time("time/critic_training", start)

    def recent_transitions(self) -> int:
        """How many of the newest transitions count as recent: the window's own with
        recent_rows=window (all of its data's episodes), else recent_transitions."""
        a = self.config.abs
        if a.recent_rows == "window":
            return sum(p.transitions for p in self.critic_points())
        return a.recent_transitions

    def window_scores(self) -> tuple[np.ndarray, np.ndarray]:
        """The window's scores `y` (`n`) and each critic's predictions of them, Ĵ(θ) + A_k(x_i)
        on x_i's own states (`e x n`), from the advantages the last validation kept."""
        predictions = self.center_data.objective + torch.stack(
            [self.window_advantages[p.serial] for p in self.critic_points()], 1).double().numpy()
        return self.window.y, predictions

    @property
    def gates(self) -> bool:
        """The weight gate is on (`--abs.weight-gate held-out`; the flat rule has nothing to gate)."""
        return self.config.abs.weight_gate == "held-out" and self.aggregation != "flat"

    def gate_closes(self, held_out_r2: float) -> bool:
        """The critics must pass: the gate closes unless the held-out R² is above `gate_r2`, so
        a window too small to hold a point out (NaN) fails."""
        return not held_out_r2 > self.config.abs.gate_r2

    def _validate(self) -> None:
        """R² of every critic on the window (each policy on its own states), then the weights
        and the advantage mean for the current center."""
        start = time.perf_counter()
        points, center = self.critic_points(), self.center_data
        X, serials = self.window.X, [p.serial for p in points]
        policy = self.policy_form()
        if self.computed_for != (self.ensemble.version, self.iteration):
            self.computed_for = (self.ensemble.version, self.iteration)
            self.window_advantages = {}
            self.advantages = CenterAdvantages(self.ensemble, self.theta, center.sample, policy)
        new = [i for i, serial in enumerate(serials) if serial not in self.window_advantages]
        if new:
            normalizers = None
            if self.config.abs.window_normalizer == "measured":
                normalizers = [points[i].normalizer for i in new]
            adv = predict_advantages(self.ensemble, X[new], [points[i].scored_states for i in new],
                                     self.theta, policy, normalizers)
            self.window_advantages.update(zip([serials[i] for i in new], adv.T, strict=True))
        self.window_advantages = {s: self.window_advantages[s] for s in serials}
        y, predictions = self.window_scores()
        a = self.config.abs
        self.r2 = r_squared(y, predictions)
        self.scores = critic_scores(y, predictions, a.critic_score)
        fit_offset = a.mean_offset == "fitted"
        weights, offset = fitted_aggregate(y, predictions, center.objective, self.aggregation,
                                           fit_offset, a.critic_score)
        self.weights, self.offset = weights, offset
        if self.gates or self.aggregation == "stacked" or fit_offset:  # fitted: held out
            self.metrics["critics/r2_aggregate_held_out"] = held_out_r_squared(
                y, predictions, center.objective, self.aggregation, fit_offset, a.critic_score)
        if self.gates:
            gated = self.gate_closes(self.metrics["critics/r2_aggregate_held_out"])
            if gated:  # the flat rule's fit: m_θ = Ĵ(θ), plus the mean residual with an offset
                # unless --abs.gated-offset none keeps a closed gate's mean at Ĵ(θ)
                self.weights, self.offset = fitted_aggregate(
                    y, predictions, center.objective, "flat",
                    fit_offset and a.gated_offset == "fitted")
            self.metrics["critics/gated"] = float(gated)
        self.mean = AdvantageMean(self.ensemble, self.weights, self.theta, center.objective,
                                  center.sample, policy, advantages=self.advantages,
                                  offset=self.offset)
        for k, (r2, w) in enumerate(zip(self.r2, self.weights, strict=True)):
            self.metrics[f"critics/r2_{k}"] = float(r2)
            self.metrics[f"critics/weight_{k}"] = float(w)
            if a.critic_score != "anchored":
                self.metrics[f"critics/score_{k}"] = float(self.scores[k])
        self.metrics["critics/r2_median"] = float(np.median(self.r2))
        # The paper's "validation R²" (Fig. 2, and its "median above 0.5"): the released code
        # logs max_k R²_k, the best single critic's, not the aggregate's (run_mpd.py, R2_validation)
        self.metrics["critics/r2_best"] = float(np.max(self.r2))
        # the critics' aggregate, gated or not (critics/gated says whether m_θ used it)
        fitted = aggregated(weights, predictions, center.objective, self.aggregation, offset)
        if fit_offset:  # the b that m_θ uses (gated or not), like the weights above
            self.metrics["critics/offset"] = self.offset
        self.metrics["critics/r2_aggregate"] = float(r_squared(y, fitted[None])[0])
        self._add_time("time/critic_validation", start)

    def prior_prediction(self, Z: np.ndarray) -> np.ndarray | None:
        """m_θ at new queries `Z` (`q x d`), before their episodes train the critics: the test
        R² (the paper's Fig. 2), out of sample."""
        return None if self.mean is None else self.mean.predict(Z)
