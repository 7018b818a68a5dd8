"""Deterministic policies (the searched one, linear or with a tanh hidden layer, and the deep-RL
references' MLP actor), θ's layout, and the observation normalizer that searched policies
carry."""

from bps.policies.linear import LinearPolicy
from bps.policies.mlp import MLPPolicy
from bps.policies.normalizer import Normalizer
from bps.policies.saved import Policy, load_policy

__all__ = ["LinearPolicy", "MLPPolicy", "Normalizer", "Policy", "load_policy"]
