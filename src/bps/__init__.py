"""BPS: Bayesian policy search with deterministic policies (ABS, MPD, GIBO, ARS).

    import bps

    if __name__ == "__main__":  # worker processes import a script again
        config = bps.make_config("mpd", "inverted-pendulum", seed=0)
        folder = bps.run(config)
        run = bps.load_run(folder)  # its best policy, and run.make_env() for its environment
"""

from importlib import metadata

from bps.config import Config
from bps.configure import make_config
from bps.errors import BPSError, ConfigError
from bps.run.load import LoadedRun, load_run
from bps.run.runner import run

__all__ = ["BPSError", "Config", "ConfigError", "LoadedRun", "load_run", "make_config", "run"]
try:
    __version__ = metadata.version("bps")  # pyproject.toml's, the one place it is set
except metadata.PackageNotFoundError:  # run from a source tree that was not installed
    __version__ = "unknown"
