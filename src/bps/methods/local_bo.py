"""The iteration of local Bayesian optimization shared by MPD, GIBO and ABS (ALGORITHM §7).

    iteration 0: evaluate θ₀ = 0 with E rollouts; evaluate n_max − 1 random policies
                 θ + σ·N(0, I) once each; fit the GP
    iteration i: evaluate the center with E rollouts; fit the GP
                 N times: z = argmax acquisition; evaluate z once; fit the GP
                 step the center on this GP; update the normalizer with this iteration's
                 query states (so the next center is played with it)

With --bo.take-back κ > 0 (not the paper) a center whose measured objective fell more than κ
standard errors below the last kept center's is not kept: the iteration goes on from the kept
center, with the fallen one's rollouts in the window as data. With --bo.take-back-recheck the
kept center is played E more times first, and the fallen one is judged against that fresh
measurement (under the current normalizer) instead of the kept center's old one.

Subclasses give the mean function, the acquisition and the step.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from typing import Any

import numpy as np

from bps.acquisition.gradient_information import GradientInformation
from bps.acquisition.optimize import maximize_in_box
from bps.config import Config
from bps.critics.validation import r_squared
from bps.envs.make import EnvSpec
from bps.envs.rollout import Episode
from bps.errors import CheckpointError
from bps.gp.fit import Hyperparameters
from bps.gp.means import MeanFunction
from bps.gp.model import FitOptions, GradientGP
from bps.methods.base import (
    CENTER,
    RECHECK,
    Method,
    Metrics,
    Request,
    mean_objective,
    visited_states,
)
from bps.optim import Pruning
from bps.state import State, array, instance, policy

PHASES = (CENTER, RECHECK, "design", "query")


class LocalBO(Method):
    STATE_KEYS: tuple[str, ...] = (
        "X", "y", "center_noise", "gp", "queries_done", "phase", "query_states", "metrics",
        "pending", "kept_center", "taken_back", "fallen", "predictions")

    def __init__(self, config: Config, spec: EnvSpec, seed: int) -> None:
        super().__init__(config, spec, seed)
        self.X: list[np.ndarray] = []
        self.y: list[float] = []
        self.center_noise: list[float | None] = []  # std of a center's E returns; None: query
        self.gp: GradientGP | None = None
        self.queries_done = 0
        self.phase = "center"  # center → design (iteration 0) | [recheck →] query × N
        self.query_states: list[list[Episode]] = []
        self.metrics: Metrics = {}
        self.pending: Request | None = None
        self.kept_center: tuple[np.ndarray, float] | None = None  # θ and objective (take_back)
        self.taken_back = 0  # take-backs in a row: the last centers that fell
        self.fallen: tuple[np.ndarray, float] | None = None  # θ, objective: waits for a recheck
        self.predictions: list[tuple[float, float, float | None]] = []
        """This iteration's queries: (objective, GP posterior mean, prior mean), predicted
        before their episodes entered the window (the test R²)."""

    # --- state -------------------------------------------------------------------------
    def state_dict(self) -> State:
        return {**super().state_dict(), "X": self.X, "y": self.y,
                "center_noise": self.center_noise,
                "gp": None if self.gp is None else self.gp.state_dict(),
                "queries_done": self.queries_done, "phase": self.phase,
                "query_states": self.query_states, "metrics": self.metrics,
                "pending": self.pending, "kept_center": self.kept_center,
                "taken_back": self.taken_back, "fallen": self.fallen,
                "predictions": self.predictions}

    def _restore(self, state: State) -> None:
        super()._restore(state)
        d, spec = self.spec.policy_dim, self.spec
        self.X = [array(x, (d,), f"X[{i}]") for i, x in enumerate(instance(state["X"], list, "X"))]
        self.y = [instance(v, float, f"y[{i}]") for i, v in enumerate(instance(state["y"], list, "y"))]
        self.center_noise = [v if v is None else instance(v, float, f"center_noise[{i}]")
                             for i, v in enumerate(instance(state["center_noise"], list,
                                                            "center_noise"))]
        self.gp = None if state["gp"] is None else GradientGP.from_state_dict(
            state["gp"], self.restored_gp_mean(), d)
        self.queries_done = instance(state["queries_done"], int, "queries_done")
        self.phase = state["phase"]
        if self.phase not in PHASES:
            raise CheckpointError(f"phase is {self.phase!r}, expected one of {PHASES}")
        groups = instance(state["query_states"], list, "query_states")
        self.query_states = [[instance(e, Episode, f"query_states[{i}]") for e in
                              instance(g, list, f"query_states[{i}]")] for i, g in enumerate(groups)]
        self.metrics = instance(state["metrics"], dict, "metrics")
        self.pending = state["pending"]
        if self.pending is not None:
            instance(self.pending, Request, "pending")
            for i, p in enumerate(instance(self.pending.policies, list, "pending.policies")):
                policy(p, spec.obs_dim, spec.act_dim, f"pending.policies[{i}]")
        self.kept_center = self._restored_center(state["kept_center"], "kept_center")
        self.taken_back = instance(state["taken_back"], int, "taken_back")
        self.fallen = self._restored_center(state["fallen"], "fallen")
        self.predictions = [_prediction(p, f"predictions[{i}]") for i, p in
                            enumerate(instance(state["predictions"], list, "predictions"))]

    def _restored_center(self, value: Any, owner: str) -> tuple[np.ndarray, float] | None:
        """A (θ, objective) pair of a state, or None."""
        if value is None:
            return None
        instance(value, tuple, owner)
        if len(value) != 2:
            raise CheckpointError(f"{owner} holds {len(value)} values, expected (θ, objective)")
        return array(value[0], (self.spec.policy_dim,), f"{owner}[0]"), \
            instance(value[1], float, f"{owner}[1]")

    def restored_gp_mean(self) -> MeanFunction:
        """The prior mean of a GP restored from a state: the method's own (stateless) one."""
        return self.mean_function()

    # --- what subclasses provide -------------------------------------------------------
    @abstractmethod
    def mean_function(self) -> MeanFunction: ...

    @abstractmethod
    def acquisition(self, gp: GradientGP, theta: np.ndarray) -> GradientInformation: ...

    @abstractmethod
    def step(self, gp: GradientGP, theta: np.ndarray) -> tuple[np.ndarray, Metrics]: ...

    def observe(self, role: str, policies: list[np.ndarray], episodes: list[list[Episode]]) -> None:
        """Hook: new learning data arrived (ABS trains its critics here)."""

    def prior_prediction(self, Z: np.ndarray) -> np.ndarray | None:
        """Hook: the prior mean's prediction at `Z` (`q x d`) when it is worth scoring (ABS's
        critics), else None."""
        return None

    @property
    def fits_on_mean_average(self) -> bool:
        """Fit hyperparameters as if the prior mean were its window average (released ABS, B1)."""
        return False

    # --- ask / tell ----------------------------------------------------------------------
    def shares_center_seeds(self, request: Request) -> bool:
        """--bo.common-random-numbers: the queries and the design replay the center's seeds."""
        return self.config.bo.common_random_numbers and request.role in ("query", "design")

    def ask(self) -> Request:
        self.pending = self._next_request()
        return self.pending

    def upcoming_episodes(self) -> int:
        bo = self.config.bo
        return {CENTER: bo.center_rollouts, RECHECK: bo.center_rollouts,
                "design": bo.window - 1}.get(self.phase, 1)  # a query: one episode

    def _next_request(self) -> Request:
        bo = self.config.bo
        if self.phase in (CENTER, RECHECK):  # a recheck plays the kept center, θ by then
            return Request([self.policy(self.theta)], bo.center_rollouts, self.phase, False)
        if self.phase == "design":
            noise = bo.sigma * self.rng.standard_normal((bo.window - 1, self.theta.shape[0]))
            return Request([self.policy(self.theta + u) for u in noise], 1, "design", True)
        assert self.gp is not None
        start = time.perf_counter()
        theta = self.theta
        pruning = (Pruning(bo.acquisition_prune_rounds, bo.acquisition_prune_keep)
                   if bo.acquisition_prune_rounds > 0 else None)
        z, value = maximize_in_box(self.acquisition(self.gp, theta), theta, bo.acquisition_box,
                                   bo.sigma, bo.acquisition_restarts, self.rng, pruning=pruning)
        self._add_time("time/acquisition", start)
        self.metrics["acquisition/last_value"] = value
        return Request([self.policy(z)], 1, "query", self.queries_done + 1 == bo.queries)

    def tell(self, episodes: list[list[Episode]]) -> Metrics:
        request_role = self.phase
        assert self.pending is not None, "tell() before ask()"
        thetas = [p.theta for p in self.pending.policies]
        if request_role == "query" and self.gp is not None:
            self._predict(np.stack(thetas), [mean_objective(g) for g in episodes])
        for theta, group in zip(thetas, episodes, strict=True):
            self.X.append(theta)
            self.y.append(mean_objective(group))
            self.center_noise.append(float(np.std([e.objective for e in group]))
                                     if request_role in (CENTER, RECHECK) else None)
        for history in (self.X, self.y, self.center_noise):
            del history[: -self.config.bo.window]
        if request_role == CENTER:
            self.judge_center(self.y[-1])
        elif request_role == RECHECK:
            self.judge_fallen(self.y[-1])
        self.observe(request_role, thetas, episodes)
        if request_role not in (CENTER, RECHECK):
            self.query_states.extend(episodes)
        if request_role == CENTER and self.iteration == 0:
            self.phase = "design"  # no GP on θ₀ alone: the design comes first
            return {}
        if request_role == CENTER and self.phase == RECHECK:  # judge_center: the kept one first
            return {}
        self.gp = self._fit_gp(after_query=request_role == "query")
        if request_role in (CENTER, RECHECK):
            self.phase = "query"
            return {}
        if request_role == "query":
            self.queries_done += 1
            if self.queries_done < self.config.bo.queries:
                return {}
        return self._end_iteration()

    def judge_center(self, objective: float) -> None:
        """--bo.take-back: keep the center just measured, or go back to the last kept one if it
        fell more than κ standard errors below it and fewer than `take_back_limit` centers in a
        row were given up (the window keeps the fallen center's data). With
        `take_back_recheck`, going back waits for a fresh measurement of the kept center
        (`judge_fallen`); until then the iteration stands at the kept center."""
        kappa, kept = self.config.bo.take_back, self.kept_center
        if kappa > 0 and kept is not None:
            fall = (kept[1] - objective) / self.fall_error()
            self.metrics["center/fall"] = float(fall)
            if fall > kappa and self.taken_back < self.config.bo.take_back_limit:
                if self.config.bo.take_back_recheck:
                    self.fallen, self.phase = (self.theta.copy(), objective), RECHECK
                self.theta = kept[0].copy()
                self.taken_back += 1
                self.metrics["center/taken_back"] = 1.0
                return
            self.metrics["center/taken_back"] = 0.0
        self._keep(objective)

    def judge_fallen(self, kept_again: float) -> None:
        """--bo.take-back-recheck: the kept center measured again (`kept_again`) is the bar the
        fallen center is judged against; it stays given up only if it fell more than κ standard
        errors below that too."""
        assert self.fallen is not None and self.kept_center is not None, "a recheck has a fall"
        (theta, objective), self.fallen = self.fallen, None
        self.kept_center = (self.kept_center[0], kept_again)
        fall = (kept_again - objective) / self.fall_error()
        self.metrics["center/fall_rechecked"] = float(fall)
        if not fall > self.config.bo.take_back:
            self.theta = theta
            self.metrics["center/taken_back"] = 0.0
            self._keep(objective)

    def fall_error(self) -> float:
        """The standard error of a fall between two centers' means of E rollouts, σ̂·√(2/E)."""
        return self.window_noise_std() * np.sqrt(2 / self.config.bo.center_rollouts)

    def _keep(self, objective: float) -> None:
        self.kept_center, self.taken_back = (self.theta.copy(), objective), 0

    @property
    def center_was_taken_back(self) -> bool:
        """The center just measured fell and the iteration goes on from the last kept one (a
        kept center resets the count of take-backs in a row); with a recheck pending, only
        provisionally, until `judge_fallen`."""
        return self.taken_back > 0

    # --- internals ---------------------------------------------------------------------
    def _fit_gp(self, after_query: bool) -> GradientGP:
        """Fit the GP on the window: from `gp_restarts` random starts (plus the previous optimum
        with `gp_warm_start`), or, after a query with `gp_query_fit = "warm"`, by one run from
        the previous optimum."""
        bo = self.config.bo
        start = time.perf_counter()
        multistart = self.gp is None or not after_query or bo.gp_query_fit == "multistart"
        warm = (self.gp.hypers if self.gp is not None and (bo.gp_warm_start or not multistart)
                else None)
        gp = self.fit_window(self.mean_function(), bo.gp_restarts if multistart else 0, warm,
                             self.rng)
        self._add_time("time/gp_fit", start)
        return gp

    def fit_window(self, mean: MeanFunction, restarts: int, warm: Hyperparameters | None,
                   rng: np.random.Generator) -> GradientGP:
        """The GP on the window with prior mean `mean`, its hyperparameters fitted from
        `restarts` random starts plus `warm` (ALGORITHM §3). Learning calls it with the
        method's own mean; a diagnosis can ask what another mean would have fitted."""
        bo = self.config.bo
        X = np.stack(self.X[-bo.window:])
        y = np.array(self.y[-bo.window:])
        return GradientGP.fit(X, y, mean,
                              FitOptions(bo.lengthscale_bounds, self.window_noise_std(), restarts,
                                         bo.noise_floor, self.fits_on_mean_average, warm),
                              rng)

    def window_noise_std(self) -> float:
        """σ̂: the mean spread of the window's center rollouts (the noise floor before any),
        which sets the box [σ̂/3, 3σ̂] the GP's noise is fitted in."""
        noises = [s for s in self.center_noise[-self.config.bo.window:] if s is not None]
        return float(np.mean(noises)) if noises else self.config.bo.noise_floor

    def _predict(self, Z: np.ndarray, objectives: list[float]) -> None:
        """Record the GP's and the prior's predictions of new queries `Z` (`q x d`), made
        before their `objectives` are known to either."""
        assert self.gp is not None
        prior = self.prior_prediction(Z)
        gp_mean, _ = self.gp.predict(Z, prior)
        for i, objective in enumerate(objectives):
            self.predictions.append((objective, float(gp_mean[i]),
                                     None if prior is None else float(prior[i])))

    def test_r2(self) -> Metrics:
        """R² of the iteration's out-of-sample predictions of its queries: the GP's posterior
        mean (gp/test_r2) and the prior mean's (critics/test_r2, where the hook gives one)."""
        if len(self.predictions) < 2:
            return {}
        y = np.array([p[0] for p in self.predictions])
        metrics = {"gp/test_r2": float(r_squared(y, np.array([[p[1] for p in self.predictions]]))[0])}
        if all(p[2] is not None for p in self.predictions):
            prior = np.array([[p[2] for p in self.predictions]], dtype=np.float64)
            metrics["critics/test_r2"] = float(r_squared(y, prior)[0])
        return metrics

    def _end_iteration(self) -> Metrics:
        assert self.gp is not None
        h = self.gp.hypers
        start = time.perf_counter()
        new_theta, step_metrics = self.step(self.gp, self.theta)
        self._add_time("time/step", start)
        metrics = {**self.metrics, **step_metrics,
                   "gp/lengthscale_mean": float(h.lengthscale.mean()),
                   "gp/lengthscale_min": float(h.lengthscale.min()),
                   "gp/lengthscale_max": float(h.lengthscale.max()),
                   "gp/outputscale": float(h.outputscale), "gp/noise": float(h.noise),
                   "gp/constant": float(h.constant), "gp/points": float(len(self.gp.y)),
                   "step/norm": float(np.linalg.norm(new_theta - self.theta)), **self.test_r2()}
        self.predictions = []
        self.theta = new_theta
        if self.config.env.normalize_observations and self.query_states:
            self.normalizer = self.normalizer.update(visited_states(self.query_states))
        self.query_states, self.metrics = [], {}
        self.queries_done, self.phase = 0, "center"
        self.iteration += 1
        return metrics

    def time_so_far(self) -> Metrics:
        return {k: v for k, v in self.metrics.items() if k.startswith("time/")}

    def _add_time(self, key: str, start: float) -> None:
        self.metrics[key] = self.metrics.get(key, 0.0) + time.perf_counter() - start


def _prediction(value: Any, owner: str) -> tuple[float, float, float | None]:
    """An (objective, GP mean, prior mean or None) triple of a state."""
    if not (isinstance(value, tuple) and len(value) == 3
            and all(isinstance(v, float) for v in value[:2])
            and (value[2] is None or isinstance(value[2], float))):
        raise CheckpointError(f"{owner} is {value!r}, expected (objective, GP mean, prior mean)")
    return value
