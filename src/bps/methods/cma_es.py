"""CMA-ES (Hansen & Ostermeier, 2001) from pycma, on the policy's θ: a black-box baseline.

One iteration is one generation of pycma's ask/tell interface. `ask` samples λ candidates
x_k = m + σ y_k, y_k ~ N(0, C), each played for one learning episode; `tell` hands pycma
f_k = −J(x_k) (pycma minimizes), and pycma moves the mean m, adapts the step size σ
(cumulative step-size adaptation) and the covariance C. The center is the mean m, the policy
the distribution stands for; the runner re-evaluates it as the iteration's center and the λ
candidates as its queries, as it does ARS's θ and its ± perturbations.

Defaults (`bps.methods.registry`): σ₀ is the task's ARS exploration noise σ (ALGORITHM §8).
ARS plays θ + σ δ with δ ~ N(0, I), one episode each, and CMA-ES's first generation is
m₀ + σ₀ N(0, C₀) with C₀ = I, so with σ₀ = σ the first candidates are drawn as ARS draws its
perturbations: the distance from θ₀ = 0 at which each task's episodes tell policies apart, and
in every preset it equals the local-BO methods' σ as well. λ is pycma's default 4 + ⌊3 ln d⌋.
pycma's termination criteria are not consulted: the episode budget ends the run.

Seeds: pycma's N(0, 1) numbers come from a `RandomState` of the method's own, seeded with
`sampler_seed(run seed)`: the numbers pycma's `seed` option would draw from NumPy's global
generator, without touching it, so two runs in one process do not share a stream.

State without a pickle of pycma: the generations told so far, X (`g x λ x d`) and f (`g x λ`),
with the normalizer and the counters. Loading replays them into a fresh CMAEvolutionStrategy:
each replayed `ask` draws the same numbers and must return the recorded X, and `tell` then
makes the same update, so the strategy is the saved one, bit for bit (it is rebuilt when first
needed, so that unpickling only stores values).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from bps.config import Config
from bps.envs.make import EnvSpec
from bps.envs.rollout import Episode
from bps.errors import CheckpointError
from bps.methods.base import Method, Metrics, Request, mean_objective, visited_states
from bps.policies.linear import LinearPolicy

if TYPE_CHECKING:
    import cma

SAMPLER_STREAM = 11
"""The spawn key of pycma's seed, beside the method's generator (99) and ABS's critics (7)."""


def sampler_seed(seed: int) -> int:
    """The 32-bit seed of pycma's N(0, 1) numbers for the run seed `seed`; never 0, which
    pycma's `seed` option reads as "seed from the clock"."""
    sequence = np.random.SeedSequence(entropy=seed, spawn_key=(SAMPLER_STREAM,))
    return int(sequence.generate_state(1, dtype=np.uint32)[0]) or 1


class CMAES(Method):
    name = "cma-es"
    STATE_KEYS = ("x0", "told_x", "told_f")
    """The keys this class adds to the base class's state (the checkpoint's data format)."""

    def __init__(self, config: Config, spec: EnvSpec, seed: int) -> None:
        super().__init__(config, spec, seed)
        self.seed = seed
        self.x0 = self.theta.copy()
        """The initial mean m₀: θ₀, or the policy of a warm start."""
        self.told_x = np.zeros((0, self.popsize, self.shape.dim))
        """The candidates of every generation told so far, `g x λ x d`."""
        self.told_f = np.zeros((0, self.popsize))
        """What pycma was told they scored, f = −J (it minimizes), `g x λ`."""
        self._es: cma.CMAEvolutionStrategy | None = None
        self._asked: np.ndarray | None = None  # `λ x d`, the generation being played

    @property
    def popsize(self) -> int:
        """λ: `--cma.popsize`, or pycma's default for the dimension d."""
        d = self.shape.dim
        return self.config.cma.popsize or 4 + int(3 * np.log(d))

    # --- pycma -----------------------------------------------------------------------------
    def _strategy(self) -> cma.CMAEvolutionStrategy:
        """The CMAEvolutionStrategy, rebuilt from the told generations if it is not there."""
        if self._es is None:
            self._es = self._replayed()
        return self._es

    def _fresh(self) -> cma.CMAEvolutionStrategy:
        import cma  # imports matplotlib: only when a run needs it

        c = self.config.cma
        sampler = np.random.RandomState(sampler_seed(self.seed))
        options: dict[str, Any] = {"popsize": self.popsize, "randn": sampler.randn,
                                   "seed": np.nan, "verbose": -9, "verb_disp": 0, "verb_log": 0}
        return cma.CMAEvolutionStrategy(self.x0.copy(), c.sigma0, options)

    def _replayed(self) -> cma.CMAEvolutionStrategy:
        es = self._fresh()
        for g, (X, f) in enumerate(zip(self.told_x, self.told_f, strict=True)):
            if not np.array_equal(np.array(es.ask()), X):
                raise CheckpointError(
                    f"generation {g} of the saved CMA-ES history is not what pycma draws again "
                    "from the run's seed: the checkpoint was written by another configuration "
                    "or pycma version, or it is damaged. Resume it with the BPS and pycma that "
                    "wrote it, or start the run again.")
            es.tell(list(X), f.tolist())
        if not np.array_equal(es.mean, self.theta):
            raise CheckpointError("the saved CMA-ES history does not replay to the saved mean θ: "
                                  "the checkpoint is damaged. Start the run again.")
        return es

    def start_at(self, policy: LinearPolicy) -> None:
        """Start pycma's search at `policy` (its mean m₀) and with its normalizer."""
        super().start_at(policy)
        self.x0 = self.theta.copy()
        self._es = None

    # --- ask / tell ------------------------------------------------------------------------
    def upcoming_episodes(self) -> int:
        return self.popsize  # one episode per candidate

    def ask(self) -> Request:
        self._asked = np.array(self._strategy().ask())
        return Request([self.policy(x) for x in self._asked], 1, "population", True)

    def tell(self, episodes: list[list[Episode]]) -> Metrics:
        """Hand pycma f_k = −J(x_k) of each candidate's episode; it moves m and adapts σ and C."""
        assert self._asked is not None, "tell() before ask()"
        es = self._strategy()
        objectives = np.array([mean_objective(g) for g in episodes])
        f = -objectives
        es.tell(list(self._asked), f.tolist())
        self.told_x = np.concatenate([self.told_x, self._asked[None]])
        self.told_f = np.concatenate([self.told_f, f[None]])
        step = es.mean - self.theta
        self.theta = np.array(es.mean, dtype=np.float64)
        if self.config.env.normalize_observations and any(
                e.transitions is not None for g in episodes for e in g):
            self.normalizer = self.normalizer.update(visited_states(episodes))
        self.iteration += 1
        self._asked = None
        return {"cma/sigma": float(es.sigma), "cma/mean_objective": float(objectives.mean()),
                "cma/best_objective": float(objectives.max()),
                "step/norm": float(np.linalg.norm(step))}

    # --- state -----------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The base class's state (its generator is unused: pycma's numbers come from the run
        seed), the initial mean and the told generations."""
        return {**super().state_dict(), "x0": self.x0, "told_x": self.told_x,
                "told_f": self.told_f}

    def _restore(self, state: dict[str, Any]) -> None:
        """Take the told generations (pycma's strategy is replayed from them when first
        needed); CheckpointError, naming the part, if they do not fit this configuration."""
        super()._restore(state)
        if self.iteration < 0:
            raise CheckpointError(f"iteration is {self.iteration}, expected a whole number ≥ 0")
        d, lam = self.shape.dim, self.popsize
        self.x0 = _array(state["x0"], (d,), "x0")
        self.told_x = _array(state["told_x"], (self.iteration, lam, d), "told_x")
        self.told_f = _array(state["told_f"], (self.iteration, lam), "told_f")
        self._es, self._asked = None, None


def _array(value: Any, shape: tuple[int, ...], owner: str) -> np.ndarray:
    """`value`, checked to be a float64 array of `shape`."""
    if not isinstance(value, np.ndarray) or value.dtype != np.float64 or value.shape != shape:
        found = (f"a {value.dtype} array of shape {value.shape}" if isinstance(value, np.ndarray)
                 else f"a {type(value).__name__}")
        raise CheckpointError(f"{owner} is {found}, expected a float64 array of shape {shape}")
    return value
