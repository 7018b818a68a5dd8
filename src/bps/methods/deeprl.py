"""SAC and TD3 from Stable-Baselines3 as reference methods: deep RL under BPS's protocol.

They are not policy search with deterministic exploration: they explore with a stochastic policy
(SAC) or action noise (TD3), learn from every step, and train networks of tens of thousands of
weights. They run here so that their curves sit on the same axes as the other methods'.

- **Budget.** Learning episodes, as for every method: the learner plays its own episodes
  (`SELF_PLAYED`), and training stops after the episode that reaches the budget (that step's
  transition stored and its gradient steps taken, as `learn` would). The loop is
  Stable-Baselines3's `OffPolicyAlgorithm.learn` loop (collect one step, then train), run
  episode by episode; a callback that stops `learn` at an episode's end would drop that last
  step's transition and gradient steps.
- **Iteration.** `--deeprl.iteration-episodes` learning episodes (10; fewer where the budget
  ends). After each, the deterministic actor (SAC's mean action, TD3's actor, no noise) is the
  iteration's center: the runner measures it on `--eval-episodes` fresh episodes, as it measures
  every method's centers, for the best-so-far curve (`best_return`, `best_objective`) and
  `center_return`. Candidates are the centers only.
- **Learning signal.** The raw reward with the learner's own γ (`--deeprl.gamma`), as rl-zoo
  trains them; the task's `--env.gamma`, reward scale and survival bonus only score the
  episodes (`best_objective`). Observations are not normalized.
- **Episodes.** The k-th learning episode starts from the seed of learning episode k
  (`bps.envs.self_played`), whatever seed the learner asks for.
- **Hyperparameters.** rl-zoo's tuned ones where it has them (`bps.methods.zoo`: rl-baselines3-zoo
  v2.8.0, hyperparams/sac.yml and td3.yml), else Stable-Baselines3's defaults.
- **State.** `state_dict` is plain values and arrays (`bps.methods.sb3_state`): the networks,
  optimizers and entropy coefficient, the filled part of the replay buffer, the counters, and
  the generators the learner draws from, which are the method's own. A checkpoint falls
  between iterations, where an episode has just ended and the next has been reset with its own
  seed, so rebuilding the learner from the configuration, loading the state and resetting the
  environment with the next episode's seed continues exactly (same torch threads, same
  machine). What SB3 logs to its own logger and its episode-statistics buffer are not kept
  (BPS reads neither).
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from bps.config import Config
from bps.envs.make import EnvSpec, make_env
from bps.envs.rollout import Episode
from bps.envs.seeds import LEARN_ONLINE, episode_seed
from bps.envs.self_played import SelfPlayedEpisodes
from bps.errors import CheckpointError, ConfigError
from bps.methods.base import SELF_PLAYED, Method, Metrics, Played, Request, mean_objective
from bps.methods.sb3_state import GlobalRandomness, algorithm_state, load_algorithm_state
from bps.methods.torch_threads import torch_threads
from bps.policies.linear import LinearPolicy
from bps.policies.mlp import MLPPolicy
from bps.state import State, instance, load_rng_state, rng_state

TOTAL_STEPS = 2**62
"""The horizon SB3's `_setup_learn` is given: the budget is counted in episodes, not steps (it
only enters SB3's learning-rate schedules, which BPS does not use)."""

def require_stable_baselines3(method: str) -> None:
    try:
        import stable_baselines3  # noqa: F401
    except ImportError as e:
        raise ConfigError(
            f"{method} runs Stable-Baselines3, which is not installed: install the extra with "
            "`pip install -e '.[deeprl]'` (or `pip install stable-baselines3==2.9.2`).") from e


class DeepRL(Method):
    """The adapter of an off-policy Stable-Baselines3 learner; subclasses build it."""

    name = "deeprl"
    uses: ClassVar[tuple[str, ...]] = ()
    """The DeepRLConfig fields that only this algorithm reads (`--help` hides the others')."""

    def __init__(self, config: Config, spec: EnvSpec, seed: int) -> None:
        super().__init__(config, spec, seed)
        require_stable_baselines3(self.name)
        from stable_baselines3.common.vec_env import DummyVecEnv

        self.seed = seed
        self.episodes = 0
        """Learning episodes played so far."""
        self.env = SelfPlayedEpisodes(make_env(config.env), self._episode_seed, config.env)
        self.randomness = GlobalRandomness()
        learner_seed = int(np.random.SeedSequence(entropy=seed, spawn_key=(98,))
                           .generate_state(1, dtype=np.uint32)[0])
        with self.randomness.scope(), torch_threads(config.deeprl.threads):
            self.model = self._build(DummyVecEnv([lambda: self.env]), learner_seed)
        self._callback: Any = None  # SB3's, once `_setup_learn` ran in this process
        self._times: Metrics = {}

    def _episode_seed(self, k: int) -> int:
        return episode_seed(self.seed, LEARN_ONLINE, k, 0, 0)

    def _build(self, env: Any, seed: int) -> Any:
        """The SB3 learner on `env` (a one-environment VecEnv), seeded by `seed`."""
        raise NotImplementedError

    def _actor_layers(self) -> list[Any]:
        """The deterministic actor's `torch.nn.Linear` layers, in order (ReLU between, tanh
        after the last)."""
        raise NotImplementedError

    def _common_kwargs(self, seed: int) -> dict[str, Any]:
        c = self.config.deeprl
        return {"learning_rate": c.learning_rate, "buffer_size": c.buffer_size,
                "learning_starts": c.learning_starts, "batch_size": c.batch_size, "tau": c.tau,
                "gamma": c.gamma, "train_freq": 1, "gradient_steps": c.gradient_steps,
                "policy_kwargs": {"net_arch": list(c.net_arch)}, "seed": seed, "device": "cpu",
                "verbose": 0}

    @property
    def center(self) -> MLPPolicy:
        """The deterministic actor now (copies of its weights)."""
        layers = self._actor_layers()
        return MLPPolicy(tuple(layer.weight.detach().numpy().copy() for layer in layers),
                         tuple(layer.bias.detach().numpy().copy() for layer in layers),
                         self.spec.action_low, self.spec.action_high)

    # --- the runner's side ------------------------------------------------------------------
    def upcoming_episodes(self) -> int:
        """1: a SELF_PLAYED request plays up to the budget, so the next iteration fits as long
        as one episode is left."""
        return 1

    def ask(self) -> Request:
        return Request([], self.config.deeprl.iteration_episodes, SELF_PLAYED, True)

    def play(self, episodes: int) -> Played:
        """Collect one step and take the gradient steps after it, as SB3's `learn` does, until
        `episodes` more episodes have ended."""
        m, train = self.model, 0.0
        played: list[Episode] = []
        simulation = self.env.simulation
        with self.randomness.scope(), torch_threads(self.config.deeprl.threads):
            if self._callback is None:  # resets the environment: the next episode's seed
                _, self._callback = m._setup_learn(TOTAL_STEPS, None, reset_num_timesteps=False)
            for table in (m.logger.name_to_value, m.logger.name_to_count,
                          m.logger.name_to_excluded):
                table.clear()  # this iteration's losses only
            while len(played) < episodes:
                m.collect_rollouts(m.env, callback=self._callback, train_freq=m.train_freq,
                                   replay_buffer=m.replay_buffer, action_noise=m.action_noise,
                                   learning_starts=m.learning_starts, log_interval=None)
                played += self.env.take_finished()
                if m.num_timesteps > m.learning_starts:
                    start = time.perf_counter()
                    m.train(gradient_steps=m.gradient_steps, batch_size=m.batch_size)
                    train += time.perf_counter() - start
        assert len(played) == episodes, "one step ends at most one episode"
        self.episodes += episodes
        self._times = {"time/training": train}
        return Played(played, self.env.simulation - simulation)

    def tell(self, episodes: list[list[Episode]]) -> Metrics:
        (group,) = episodes
        self.iteration += 1
        logged = self.model.logger.name_to_value
        losses = {f"{self.name}/{key.removeprefix('train/')}": float(value)
                  for key, value in logged.items()
                  if key in ("train/actor_loss", "train/critic_loss", "train/ent_coef")}
        return {"learning/return": float(np.mean([e.ret for e in group])),
                "learning/objective": mean_objective(group),
                "deeprl/gradient_steps": float(self.model._n_updates), **losses, **self._times}

    def start_at(self, policy: LinearPolicy) -> None:
        raise ConfigError(f"{self.name} trains an MLP actor from its own initial weights: "
                          "--init-policy (a policy of θ that BPS searches) cannot start it. Leave "
                          "it out.")

    # --- state --------------------------------------------------------------------------------
    STATE_KEYS = ("rng", "iteration", "episodes", "model", "randomness")
    """The keys of `state_dict` (θ and the normalizer of the base class are not used)."""

    def state_keys(self) -> list[str]:
        return list(DeepRL.STATE_KEYS)

    def state_dict(self) -> State:
        """Plain values and arrays (the replay buffer's are views, not copies)."""
        return {"rng": rng_state(self.rng), "iteration": self.iteration,
                "episodes": self.episodes, "model": algorithm_state(self.model),
                "randomness": self.randomness.state}

    def _restore(self, state: State) -> None:
        """The learner rebuilt from the configuration takes the state; the environment is reset
        with the next episode's seed when learning goes on."""
        owner = f"the method {self.name}"
        for key in ("iteration", "episodes"):
            if instance(state[key], int, key) < 0:
                raise CheckpointError(f"{key} of {owner} is {state[key]!r}, expected a count")
        instance(state["randomness"], dict, "randomness")
        load_rng_state(self.rng, state["rng"], "rng")
        load_algorithm_state(self.model, state["model"], owner)
        self.iteration, self.episodes = state["iteration"], state["episodes"]
        self.randomness.state = state["randomness"]
        self.env.next_episode = self.episodes
        self.model._last_obs = None  # `play` resets the environment before it steps
        self._callback = None


class SAC(DeepRL):
    """Soft actor-critic (Haarnoja et al., 2018) as Stable-Baselines3 2.9 implements it."""

    name = "sac"
    uses = ("ent_coef",)

    def _build(self, env: Any, seed: int) -> Any:
        from stable_baselines3 import SAC as SB3SAC

        c = self.config.deeprl
        ent_coef: str | float = c.ent_coef if c.ent_coef.startswith("auto") else float(c.ent_coef)
        return SB3SAC("MlpPolicy", env, ent_coef=ent_coef, **self._common_kwargs(seed))

    def _actor_layers(self) -> list[Any]:
        import torch

        actor = self.model.actor  # a = tanh(mu(latent_pi(s))) without sampling
        return [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)] + [actor.mu]


class TD3(DeepRL):
    """Twin delayed DDPG (Fujimoto et al., 2018) as Stable-Baselines3 2.9 implements it."""

    name = "td3"
    uses = ("action_noise", "policy_delay", "target_policy_noise", "target_noise_clip")

    def _build(self, env: Any, seed: int) -> Any:
        from stable_baselines3 import TD3 as SB3TD3
        from stable_baselines3.common.noise import NormalActionNoise

        c, act = self.config.deeprl, self.spec.act_dim
        noise = (NormalActionNoise(np.zeros(act), c.action_noise * np.ones(act))
                 if c.action_noise > 0 else None)
        return SB3TD3("MlpPolicy", env, action_noise=noise, policy_delay=c.policy_delay,
                      target_policy_noise=c.target_policy_noise,
                      target_noise_clip=c.target_noise_clip, **self._common_kwargs(seed))

    def _actor_layers(self) -> list[Any]:
        import torch

        return [m for m in self.model.actor.mu if isinstance(m, torch.nn.Linear)]
