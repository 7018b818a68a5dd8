"""Policy-search methods as ask/tell objects, and their registry."""

from bps.methods.base import Method, Request
from bps.methods.registry import METHODS, get_method

__all__ = ["METHODS", "Method", "Request", "get_method"]
