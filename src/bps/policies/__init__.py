"""Deterministic policies and the observation normalizer they carry."""

from bps.policies.linear import LinearPolicy
from bps.policies.normalizer import Normalizer

__all__ = ["LinearPolicy", "Normalizer"]
