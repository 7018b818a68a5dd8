"""ABS: augmented Bayesian policy search (Kallel et al., ICLR 2024), ALGORITHM §5–7.

MPD's acquisition on a GP whose prior mean is the advantage mean m_θ of a critic ensemble,
and one capped step Δ = lr·Σ′⁻¹μ′ per iteration. After every new datum the critics are trained
on all transitions so far, scored by R² on the window, and re-weighted; at each new center
their Adam states are reset and the worst one is re-initialized if its R² < 0.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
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
from bps.gp.model import GradientGP, GradientPosterior
from bps.methods.base import CENTER, RECHECK, Metrics, Request, mean_objective
from bps.methods.local_bo import LocalBO
from bps.policies.normalizer import Normalizer
from bps.policies.torch_form import PolicyForm
from bps.state import State, array, check_keys, instance, normalizer, tensor


def td_steps_for(episodes: list[list[Episode]], samples_per_transition: float,
                 batch_size: int) -> int:
    """TD steps that sample `samples_per_transition` transitions (in minibatches of
    `batch_size`) for each transition the episodes added: --abs.td-samples-per-transition."""
    transitions = sum(e.length for group in episodes for e in group)
    return math.ceil(samples_per_transition * transitions / batch_size)


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Torch's intra-op threads for the critic work of one call (0: leave torch's setting)."""
    previous = torch.get_num_threads()
    if threads > 0:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def flat_prior(gp: GradientGP, theta: np.ndarray) -> GradientGP:
    """The same GP (data, hyperparameters) with its prior mean frozen at m(θ): a flat mean as in
    MPD, so ∇m = 0."""
    flat_level = gp.hypers.constant + float(gp.mean(theta[None])[0])
    return GradientGP(gp.X, gp.y, ZeroMean(), gp.hypers._replace(constant=flat_level))


def critic_turn(gp: GradientGP, theta: np.ndarray, posterior: GradientPosterior,
                direction: np.ndarray) -> Metrics:
    """How the prior mean steers the step at θ: |∇m(θ)| against the data's part |∂K·α| of
    μ′ = ∇m(θ) + ∂K·α (`posterior`), and the cosine between the step direction v* = Σ′⁻¹μ′ and
    the one the same GP (data, hyperparameters) gives with its prior mean frozen at m(θ), a
    flat mean as in MPD. A cosine near 1: the critics barely turned the step; below 0: they
    reversed it."""
    flat_direction = flat_prior(gp, theta).ascent(theta).direction
    data = gp.grad_cross(theta) @ gp.alpha
    prior = posterior.mean - data  # ∇m(θ), without differentiating the critics again
    norms = float(np.linalg.norm(direction)) * float(np.linalg.norm(flat_direction))
    return {"step/prior_gradient_norm": float(np.linalg.norm(prior)),
            "step/data_gradient_norm": float(np.linalg.norm(data)),
            "step/cosine_with_flat_prior": float(direction @ flat_direction) / max(norms, 1e-300)}


CenterData = tuple[StateSample, float, CenterReturns | None]
"""A center measurement as m_θ uses it: its states, its Ĵ and its rollouts' returns (or None)."""

NEVER_RESET = 1 << 40
"""The age of a critic that was never re-initialized (larger than any grace)."""


class ABS(LocalBO):
    name = "abs"
    STATE_KEYS: tuple[str, ...] = (
        "ensemble", "buffer", "samples", "validation_samples", "measured_normalizers",
        "transitions", "center_returns", "reset_age", "center_sample", "center_return",
        "kept_center_data", "fallen_center_data", "r2", "scores", "weights", "offset",
        "center_advantages", "advantage_means", "mean", "gp_mean", "advantages", "serials",
        "next_serial", "deferred_steps", "computed_for", "window_advantages")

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
        self.samples: list[StateSample] = []  # aligned with self.X: each point's own states
        self.validation_samples: list[StateSample] = []  # the same, for R² (validation_states)
        self.measured_normalizers: list[Normalizer] = []  # aligned: each was played under
        self.transitions: list[int] = []  # aligned: each datum's transitions (recent_rows)
        self.center_returns: CenterReturns | None = None
        self.reset_age = np.full(a.critics, NEVER_RESET)  # centers since each was re-initialized
        self.center_sample: StateSample | None = None
        self.center_return = 0.0
        # the kept center's sample, return and returns, for a take-back (--bo.take-back), and
        # the fallen center's while the kept one is played again (--bo.take-back-recheck)
        self.kept_center_data: CenterData | None = None
        self.fallen_center_data: CenterData | None = None
        self.r2 = np.zeros(a.critics)  # each critic's R² on the window (the paper's)
        self.scores = np.zeros(a.critics)  # the same as critic_score measures it (reset rule)
        self.weights = aggregation_weights(self.r2, "mean" if self.aggregation == "stacked"
                                           else self.aggregation)  # before any datum
        self.offset = 0.0  # b of m_θ (mean_offset)
        self.mean: AdvantageMean | None = None
        # What the critics computed, kept while they, the center and the normalizer stay the
        # same (between an iteration's queries, with query_training = last-query):
        self.serials: list[int] = []  # aligned with self.samples: each datum's number
        self.next_serial = 0
        self.deferred_steps = 0  # the queries' TD steps, waiting for the last query
        self.computed_for: tuple[int, int] | None = None  # (critics' version, iteration)
        self.window_advantages: dict[int, torch.Tensor] = {}  # datum number → A_k on own states
        self.advantages: CenterAdvantages | None = None  # A_k(x) on the center's states

    # --- state -------------------------------------------------------------------------
    def state_dict(self) -> State:
        """The critics, the replay, the window's samples and scores, and the advantage means
        (m_θ and the GP's: shared ones once, with the computed advantages they share)."""
        means = _distinct([self.mean, None if self.gp is None else self.gp.mean])
        tables = _distinct([self.advantages, *[m.advantages for m in means]])
        window = self.window_advantages
        return {
            **super().state_dict(),
            "ensemble": self.ensemble.state_dict(), "buffer": self.buffer.state_dict(),
            "samples": self.samples, "validation_samples": self.validation_samples,
            "measured_normalizers": self.measured_normalizers, "transitions": self.transitions,
            "center_returns": self.center_returns, "reset_age": self.reset_age,
            "center_sample": self.center_sample, "center_return": self.center_return,
            "kept_center_data": self.kept_center_data,
            "fallen_center_data": self.fallen_center_data,
            "r2": self.r2, "scores": self.scores, "weights": self.weights, "offset": self.offset,
            "center_advantages": [t.state_dict() for t in tables],
            "advantage_means": [{**m.state_dict(), "advantages": _index(tables, m.advantages)}
                                for m in means],
            "mean": _index(means, self.mean),
            "gp_mean": None if self.gp is None else _index(means, self.gp.mean),
            "advantages": _index(tables, self.advantages),
            "serials": self.serials, "next_serial": self.next_serial,
            "deferred_steps": self.deferred_steps, "computed_for": self.computed_for,
            "window_advantages": {"serials": list(window),
                                  "values": _stacked(list(window.values()), self.ensemble)},
        }

    def _restore(self, state: State) -> None:
        critics, obs = self.config.abs.critics, self.spec.obs_dim
        self.ensemble.load_state_dict(state["ensemble"])
        self.buffer.load_state_dict(state["buffer"])
        tables = [CenterAdvantages.from_state_dict(t, self.ensemble, self.spec.policy_dim)
                  for t in instance(state["center_advantages"], list, "center_advantages")]
        means = []
        for i, m in enumerate(instance(state["advantage_means"], list, "advantage_means")):
            m = check_keys(m, ("w", "center_return", "offset", "advantages"),
                           f"advantage_means[{i}]")
            shared = _entry(tables, m["advantages"], f"advantage_means[{i}].advantages")
            means.append(AdvantageMean.from_state_dict(
                {k: v for k, v in m.items() if k != "advantages"}, shared))
        self.mean = _entry(means, state["mean"], "mean")
        self.advantages = _entry(tables, state["advantages"], "advantages")
        super()._restore(state)
        if self.gp is not None:
            gp_mean = _entry(means, state["gp_mean"], "gp_mean")
            if gp_mean is None:
                raise CheckpointError("gp_mean is None, but the state holds a GP")
            self.gp.mean = gp_mean
        self.samples = _samples(state["samples"], obs, "samples")
        self.validation_samples = _samples(state["validation_samples"], obs, "validation_samples")
        self.measured_normalizers = [
            normalizer(n, obs, f"measured_normalizers[{i}]") for i, n in
            enumerate(instance(state["measured_normalizers"], list, "measured_normalizers"))]
        transitions = state["transitions"]
        if transitions is not None:
            transitions = [instance(t, int, "transitions")
                           for t in instance(transitions, list, "transitions")]
        self.transitions = transitions
        self.center_returns = _center_returns(state["center_returns"], obs, "center_returns")
        self.reset_age = array(state["reset_age"], (critics,), "reset_age", np.int64)
        self.center_sample = (None if state["center_sample"] is None else
                              _samples([state["center_sample"]], obs, "center_sample")[0])
        self.center_return = instance(state["center_return"], float, "center_return")
        self.kept_center_data = _center_data(state["kept_center_data"], obs, "kept_center_data")
        self.fallen_center_data = _center_data(state["fallen_center_data"], obs,
                                               "fallen_center_data")
        for name in ("r2", "scores", "weights"):
            setattr(self, name, array(state[name], (critics,), name))
        self.offset = instance(state["offset"], float, "offset")
        self.serials = [instance(v, int, "serials") for v in instance(state["serials"], list,
                                                                      "serials")]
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
        b = self.config.abs.step_cap * self.config.bo.lengthscale_bounds[1] / 2**self.taken_back
        size = float(np.mean(np.abs(delta)))
        if size > b:
            delta *= b / size
        return theta + delta, {"ascent/probability": ascent.probability,
                               "step/capped": float(size > b), "step/mean_abs_uncapped": size,
                               **critic_turn(gp, theta, posterior, ascent.direction)}

    def observe(self, role: str, policies: list[np.ndarray], episodes: list[list[Episode]]) -> None:
        a = self.config.abs
        for group in episodes:
            for e in group:
                assert e.transitions is not None
                self.buffer.add(e.transitions, self.spec.action_low, self.spec.action_high)
            self.samples.append(StateSample.from_episodes(group, a.max_states, self.rng))
            if a.validation_states > 0:
                self.validation_samples.append(
                    StateSample.from_episodes(group, a.validation_states, self.rng))
            self.serials.append(self.next_serial)
            self.measured_normalizers.append(self.normalizer)
            if self.transitions is not None:
                self.transitions.append(sum(e.length for e in group))
            self.next_serial += 1
        for history in (self.samples, self.validation_samples, self.serials,
                        self.measured_normalizers, self.transitions or []):
            del history[: -self.config.bo.window]
        if role in (CENTER, RECHECK):
            self._observe_center(role, self._center_data(episodes[0]))
        if role == CENTER and self.iteration > 0:
            self._reset()
        steps = self._steps_bought(role, episodes)
        if role == "query" and a.query_training == "last-query":  # all after the last query
            assert self.pending is not None, "observe() answers the pending request"
            self.deferred_steps += steps
            if self.pending.ends_iteration:
                steps, self.deferred_steps = self.deferred_steps, 0
            else:
                steps = 0
        self._train(steps)
        self._validate()

    def _center_data(self, group: list[Episode]) -> CenterData:
        """A center measurement's own states (the newest sample), mean objective Ĵ and, with
        center_return_fraction, its rollouts' returns for the TD targets."""
        returns = None
        if self.config.abs.center_return_fraction > 0:
            env = self.config.env
            returns = CenterReturns.from_episodes(group, self.spec.action_low,
                                                  self.spec.action_high, env.gamma,
                                                  env.reward_scale, self.policy_form())
        return self.samples[-1], mean_objective(group), returns

    def _observe_center(self, role: str, measured: CenterData) -> None:
        """The center data m_θ is built on, so that m_θ(θ) = Ĵ(θ) at the center the iteration
        goes on from: this measurement's, or the kept center's after a take-back
        (--bo.take-back); with a recheck pending, the kept one's old measurement until it is
        played again, then that new one, or the fallen center's if it is kept after all."""
        if role == CENTER and self.center_was_taken_back:
            assert self.kept_center_data is not None, "a kept center comes before a take-back"
            if self.fallen is not None:  # judged again after the recheck
                self.fallen_center_data = measured
            measured = self.kept_center_data
        elif role == RECHECK and not self.center_was_taken_back:
            assert self.fallen_center_data is not None, "a recheck follows a fallen center"
            measured = self.fallen_center_data
        if role == RECHECK:
            self.fallen_center_data = None
            self.computed_for = None  # the center may have changed within the iteration
        self.center_sample, self.center_return, self.center_returns = measured
        self.kept_center_data = measured

    def _steps_bought(self, role: str, episodes: list[list[Episode]]) -> int:
        """The TD steps a datum buys: the first fit's, else, with td_samples_per_transition, in
        proportion to its transitions, else the fixed steps of its role."""
        a = self.config.abs
        if role == CENTER and self.iteration == 0:
            return a.td_steps_first
        if a.td_samples_per_transition > 0:
            return td_steps_for(episodes, a.td_samples_per_transition, a.batch_size)
        return a.td_steps_query if role == "query" else a.td_steps_center

    def policy_form(self) -> PolicyForm:
        """The policies' squashed action as the critics see it, under the current normalizer."""
        return PolicyForm(self.spec.act_dim, self.spec.obs_dim, self.normalizer,
                          self.config.policy.squash, self.ensemble.dtype)

    def _reset(self) -> None:
        """Primacy bias (§6): fresh Adam states for all; re-initialize the worst if R² < 0 (R² as
        critic_score measures it; with reset_count = c, the c worst that are). With
        reset_grace = g, a critic re-initialized in the last g centers is not judged."""
        self.ensemble.reset_optimizer()
        self.reset_age = np.minimum(self.reset_age + 1, NEVER_RESET)
        if not self.reset_worst:
            return
        judged = self.reset_age > self.config.abs.reset_grace
        scores = np.where(judged, self.scores, np.inf)
        for worst in np.argsort(scores, kind="stable")[: self.config.abs.reset_count]:
            if not scores[worst] < 0:
                break
            self.ensemble.reinitialize(int(worst))
            self.reset_age[worst] = 0
            self.metrics["critics/reinitialized"] = self.metrics.get("critics/reinitialized", 0) + 1

    def _train(self, steps: int) -> None:
        if steps <= 0:  # e.g. after a query whose steps wait for the last one
            return
        env = self.config.env
        start = time.perf_counter()
        problem = TDProblem(self.theta, self.policy_form(), env.gamma, env.reward_scale)
        loss = self.ensemble.train(steps, self.buffer, problem, self.config.abs, self.rng,
                                   self.center_returns, self.recent_transitions())
        self.metrics["critics/loss"] = loss
        self.metrics["critics/td_steps"] = self.metrics.get("critics/td_steps", 0) + steps
        self._add_time("time/critic_training", start)

    def recent_transitions(self) -> int:
        """How many of the newest transitions count as recent: the window's own with
        recent_rows=window (all of its data's episodes), else recent_transitions."""
        a = self.config.abs
        if a.recent_rows == "window" and self.transitions is not None:
            return sum(self.transitions[-self.config.bo.window:])
        return a.recent_transitions

    def window_scores(self) -> tuple[np.ndarray, np.ndarray]:
        """The window's scores `y` (`n`) and each critic's predictions of them, Ĵ(θ) + A_k(x_i)
        on x_i's own states (`K x n`), from the advantages the last validation kept."""
        window = self.config.bo.window
        predictions = self.center_return + torch.stack(
            [self.window_advantages[s] for s in self.serials[-window:]], 1).double().numpy()
        return np.array(self.y[-window:]), predictions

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
        window = self.config.bo.window
        X = np.stack(self.X[-window:])
        samples = self.validation_samples if self.config.abs.validation_states > 0 else self.samples
        samples, serials = samples[-window:], self.serials[-window:]
        policy = self.policy_form()
        assert self.center_sample is not None
        if self.computed_for != (self.ensemble.version, self.iteration):
            self.computed_for = (self.ensemble.version, self.iteration)
            self.window_advantages = {}
            self.advantages = CenterAdvantages(self.ensemble, self.theta, self.center_sample,
                                               policy)
        new = [i for i, serial in enumerate(serials) if serial not in self.window_advantages]
        if new:
            normalizers = None
            if self.config.abs.window_normalizer == "measured":
                measured = self.measured_normalizers[-window:]
                normalizers = [measured[i] for i in new]
            adv = predict_advantages(self.ensemble, X[new], [samples[i] for i in new],
                                     self.theta, policy, normalizers)
            self.window_advantages.update(zip([serials[i] for i in new], adv.T, strict=True))
        self.window_advantages = {s: self.window_advantages[s] for s in serials}
        y, predictions = self.window_scores()
        a = self.config.abs
        self.r2 = r_squared(y, predictions)
        self.scores = critic_scores(y, predictions, a.critic_score)
        fit_offset = a.mean_offset == "fitted"
        weights, offset = fitted_aggregate(y, predictions, self.center_return, self.aggregation,
                                           fit_offset, a.critic_score)
        self.weights, self.offset = weights, offset
        if self.gates or self.aggregation == "stacked" or fit_offset:  # fitted: held out
            self.metrics["critics/r2_aggregate_held_out"] = held_out_r_squared(
                y, predictions, self.center_return, self.aggregation, fit_offset, a.critic_score)
        if self.gates:
            gated = self.gate_closes(self.metrics["critics/r2_aggregate_held_out"])
            if gated:  # the flat rule's fit: m_θ = Ĵ(θ), plus the mean residual with an offset
                # unless --abs.gated-offset none keeps a closed gate's mean at Ĵ(θ)
                self.weights, self.offset = fitted_aggregate(
                    y, predictions, self.center_return, "flat",
                    fit_offset and a.gated_offset == "fitted")
            self.metrics["critics/gated"] = float(gated)
        self.mean = AdvantageMean(self.ensemble, self.weights, self.theta, self.center_return,
                                  self.center_sample, policy, advantages=self.advantages,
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
        fitted = aggregated(weights, predictions, self.center_return, self.aggregation, offset)
        if fit_offset:  # the b that m_θ uses (gated or not), like the weights above
            self.metrics["critics/offset"] = self.offset
        self.metrics["critics/r2_aggregate"] = float(r_squared(y, fitted[None])[0])
        self._add_time("time/critic_validation", start)

    def prior_prediction(self, Z: np.ndarray) -> np.ndarray | None:
        """m_θ at new queries `Z` (`q x d`), before their episodes train the critics: the test
        R² (the paper's Fig. 2), out of sample."""
        return None if self.mean is None else self.mean.predict(Z)


def _distinct(items: list[Any]) -> list[Any]:
    """The objects among `items` (None left out), each once, in order."""
    out: list[Any] = []
    for item in items:
        if item is not None and not any(item is o for o in out):
            out.append(item)
    return out


def _index(items: list[Any], item: Any) -> int | None:
    return None if item is None else next(i for i, o in enumerate(items) if o is item)


def _entry(items: list[Any], index: Any, owner: str) -> Any:
    """The entry a state's `index` names (None: none)."""
    if index is None:
        return None
    if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
        raise CheckpointError(f"{owner} is {index!r}, expected an index below {len(items)}")
    return items[index]


def _stacked(rows: list[torch.Tensor], ensemble: CriticEnsemble) -> torch.Tensor:
    """`rows` (each `K`) as one `n x K` tensor."""
    if not rows:
        return torch.zeros(0, ensemble.critics, dtype=ensemble.dtype)
    return torch.stack(rows)


def _samples(value: Any, obs_dim: int, owner: str) -> list[StateSample]:
    samples = instance(value, list, owner)
    for i, sample in enumerate(samples):
        instance(sample, StateSample, f"{owner}[{i}]")
        m = array(sample.states, (None, obs_dim), f"{owner}[{i}].states", None).shape[0]
        array(sample.weights, (m,), f"{owner}[{i}].weights")
    return samples


def _center_returns(value: Any, obs_dim: int, owner: str) -> CenterReturns | None:
    if value is None:
        return None
    instance(value, CenterReturns, owner)
    n = tensor(value.obs, (None, obs_dim), f"{owner}.obs").shape[0]
    tensor(value.boot_obs, (n, obs_dim), f"{owner}.boot_obs")
    tensor(value.actions, (n, None), f"{owner}.actions")
    for name in ("base", "discount"):
        tensor(getattr(value, name), (n,), f"{owner}.{name}")
    return value


def _center_data(value: Any, obs_dim: int, owner: str) -> CenterData | None:
    """A center measurement (states, Ĵ, returns) of a state, or None."""
    if value is None:
        return None
    if not isinstance(value, tuple) or len(value) != 3:
        raise CheckpointError(f"{owner} is not a (states, return, returns) triple")
    (sample,) = _samples([value[0]], obs_dim, owner)
    return (sample, instance(value[1], float, f"{owner}[1]"),
            _center_returns(value[2], obs_dim, f"{owner}[2]"))

