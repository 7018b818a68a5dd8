"""BPS: Bayesian policy search with deterministic policies (ABS, MPD, GIBO, ARS).

    import bps
    config = bps.make_config("mpd", "inverted-pendulum", seed=0)
    folder = bps.run(config)
"""

from bps.config import Config
from bps.configure import make_config
from bps.errors import BPSError, ConfigError
from bps.run.runner import run

__all__ = ["BPSError", "Config", "ConfigError", "make_config", "run"]
__version__ = "0.1.0"
