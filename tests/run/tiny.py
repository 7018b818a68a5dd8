"""A tiny but complete configuration, so that runner tests take seconds."""

import dataclasses
import importlib.util

import pytest

from bps.configure import make_config


def tiny_config(method: str, out, seed: int = 0, episodes: int = 40, workers: int = 1,
                protocol: str = "bps", **abs_fields):
    """`abs_fields`: ABSConfig changes applied last."""
    config = make_config(method, "inverted-pendulum", protocol)
    return config.replace(
        env=dataclasses.replace(config.env, max_episode_steps=60),
        bo=dataclasses.replace(config.bo, queries=2, window=6, center_rollouts=2, gp_restarts=4,
                               acquisition_restarts=4),
        abs=dataclasses.replace(config.abs, hidden=16, td_steps_first=20, td_steps_center=20,
                                td_steps_query=min(config.abs.td_steps_query, 5), batch_size=32,
                                max_states=32, **abs_fields),
        deeprl=dataclasses.replace(config.deeprl, net_arch=(16, 16), batch_size=32,
                                   learning_starts=50, buffer_size=5000, iteration_episodes=5),
        run=dataclasses.replace(config.run, seed=seed, episodes=episodes, out=out, workers=workers,
                                eval_episodes=2, checkpoint_every=2))


def strip_times(rows):
    return [{k: v for k, v in r.items() if not k.startswith("time/")} for r in rows]


def stop_after(monkeypatch, method_cls, tells, action):
    """Call `action` (e.g. send SIGINT) right after the method's `tells`-th tell()."""
    original, count = method_cls.tell, [0]

    def tell(self, episodes):
        out = original(self, episodes)
        count[0] += 1
        if count[0] == tells:
            action()
        return out

    monkeypatch.setattr(method_cls, "tell", tell)



DEEPRL = pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                            reason="needs the deeprl extra (Stable-Baselines3)")
"""Marks a test of sac or td3: `make test` passes without their extra."""


def runnable(names):
    """`names` as pytest parameters, the reference methods (sac, td3) marked DEEPRL."""
    from bps.methods.registry import METHODS

    return [pytest.param(name, marks=DEEPRL) if METHODS[name].reference else name
            for name in names]


def with_hidden(config, hidden):
    """`config` with a policy of `hidden` tanh units (--policy.hidden)."""
    return config.replace(policy=dataclasses.replace(config.policy, hidden=hidden))
