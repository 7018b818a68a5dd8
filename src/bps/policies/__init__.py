"""Deterministic policies (linear, and the deep-RL references' MLP actor) and the observation
normalizer that linear policies carry."""

from bps.policies.linear import LinearPolicy
from bps.policies.mlp import MLPPolicy
from bps.policies.normalizer import Normalizer
from bps.policies.saved import Policy, load_policy

__all__ = ["LinearPolicy", "MLPPolicy", "Normalizer", "Policy", "load_policy"]
