"""The iteration of local Bayesian optimization shared by MPD, GIBO and ABS (ALGORITHM §7).

    iteration 0: evaluate θ₀ (0, or with a hidden layer `bps.policies.shape`'s start) with E
                 rollouts; evaluate n_max − 1 random policies θ + σ·N(0, I) once each; fit the GP
    iteration i: evaluate the center with E rollouts; fit the GP
                 N times: z = argmax acquisition; evaluate z once; fit the GP
                 step the center on this GP; update the normalizer with this iteration's
                 query states (so the next center is played with it)

The GP is fitted on the window of the last n points (`bps.methods.window`). With
--bo.take-back κ > 0 (not the paper) a center whose measured objective fell more than κ
standard errors below the last kept center's is not kept (`bps.methods.take_back`): the
iteration goes on from the kept center, with the fallen one's rollouts in the window as data.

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
from bps.methods.take_back import Center, TakeBack
from bps.methods.window import Point, Window, checked_point
from bps.optim import Pruning
from bps.state import State, instance, policy

PHASES = (CENTER, RECHECK, "design", "query")


class LocalBO(Method):
    STATE_KEYS: tuple[str, ...] = (
        "window", "gp", "queries_done", "phase", "query_states", "metrics", "pending",
        "take_back", "predictions")

    def __init__(self, config: Config, spec: EnvSpec, seed: int) -> None:
        super().__init__(config, spec, seed)
        bo = config.bo
        self.window = Window(bo.window)
        self.take_back = TakeBack(bo.take_back, bo.take_back_recheck, bo.take_back_limit)
        self.gp: GradientGP | None = None
        self.queries_done = 0
        self.phase = "center"  # center → design (iteration 0) | [recheck →] query × N
        self.query_states: list[list[Episode]] = []
        self.metrics: Metrics = {}
        self.pending: Request | None = None
        self.predictions: list[tuple[float, float, float | None]] = []
        """This iteration's queries: (objective, GP posterior mean, prior mean), predicted
        before their episodes entered the window (the test R²)."""

    # --- state -------------------------------------------------------------------------
    def state_dict(self) -> State:
        return {**super().state_dict(), "window": self.window.points,
                "gp": None if self.gp is None else self.gp.state_dict(),
                "queries_done": self.queries_done, "phase": self.phase,
                "query_states": self.query_states, "metrics": self.metrics,
                "pending": self.pending, "take_back": self.take_back.state_dict(),
                "predictions": self.predictions}

    def _restore(self, state: State) -> None:
        super()._restore(state)
        d = self.shape.dim
        points = instance(state["window"], list, "window")
        if len(points) > self.window.size:
            raise CheckpointError(f"window holds {len(points)} points, expected at most "
                                  f"{self.window.size} (bo.window)")
        self.window.replace([self.restored_point(p, f"window[{i}]") for i, p in enumerate(points)])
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
                policy(p, self.shape, f"pending.policies[{i}]")
        self.take_back.load_state_dict(state["take_back"], d, self.restored_center_extra)
        self.predictions = [_prediction(p, f"predictions[{i}]") for i, p in
                            enumerate(instance(state["predictions"], list, "predictions"))]

    def restored_point(self, value: Any, owner: str) -> Point:
        """A window point of a state, checked (ABS checks its critics' extras too)."""
        return checked_point(value, Point, self.shape.dim, owner)

    def restored_center_extra(self, value: Any, owner: str) -> Any:
        """What a restored center keeps besides θ and its objective: nothing (ABS: its center
        data)."""
        if value is not None:
            raise CheckpointError(f"{owner} is a {type(value).__name__}, expected None")
        return None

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

    def datum(self, theta: np.ndarray, episodes: list[Episode], role: str) -> Point:
        """Hook: the window's point for θ played `episodes` in a request of `role` (ABS adds
        what its critics score it on)."""
        noise = (float(np.std([e.objective for e in episodes])) if role in (CENTER, RECHECK)
                 else None)
        return Point(theta, mean_objective(episodes), noise)

    def center_extra(self, point: Point, episodes: list[Episode]) -> Any:
        """Hook: what the take-back keeps with a center measured as `point` (ABS: the center
        data its prior mean is built on); None by default."""
        return None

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
            self.window.add(self.datum(theta, group, request_role))
        if request_role in (CENTER, RECHECK):
            self._judge(request_role, episodes[0])
        self.observe(request_role, thetas, episodes)
        if request_role not in (CENTER, RECHECK):
            self.query_states.extend(episodes)
        if request_role == CENTER and self.iteration == 0:
            self.phase = "design"  # no GP on θ₀ alone: the design comes first
            return {}
        if request_role == CENTER and self.phase == RECHECK:  # the kept center is played first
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

    def _judge(self, role: str, episodes: list[Episode]) -> None:
        """The take-back's verdict on the center just measured (the newest point): a center
        (`judge_center`) or the kept one played again (`judge_fallen`)."""
        point = self.window.last
        center = Center(self.theta, point.objective, self.center_extra(point, episodes))
        verdict = (self.take_back.judge_center if role == CENTER
                   else self.take_back.judge_fallen)(center, self.fall_error())
        if verdict.recheck:
            self.phase = RECHECK
        if verdict.theta is not None:
            self.theta = verdict.theta
        self.metrics.update(verdict.metrics)

    def fall_error(self) -> float:
        """The standard error of a fall between two centers' means of E rollouts, σ̂·√(2/E)."""
        return self.window_noise_std() * np.sqrt(2 / self.config.bo.center_rollouts)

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
        return GradientGP.fit(self.window.X, self.window.y, mean,
                              FitOptions(bo.lengthscale_bounds, self.window_noise_std(), restarts,
                                         bo.noise_floor, self.fits_on_mean_average, warm),
                              rng)

    def window_noise_std(self) -> float:
        """σ̂: the mean spread of the window's center rollouts (the noise floor before any),
        which sets the box [σ̂/3, 3σ̂] the GP's noise is fitted in."""
        return self.window.noise_std(self.config.bo.noise_floor)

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
