"""Loading checkpoints without running code: an unpickler with an explicit allow-list.

A pickle may name any importable callable and call it with any arguments (`os.system`,
`builtins.eval`, ...), so `pickle.load` on a run folder received from someone else runs their
code. `SafeUnpickler` resolves only the exact (module, name) pairs below: the classes a BPS
checkpoint is made of and the NumPy and torch functions that rebuild arrays and tensors. Whole
modules are never admitted, because a module also holds functions that are unsafe to call.

The list was read off real checkpoints of every registered method, at its start, mid-iteration
and at its end (tests/run/test_checkpoint.py keeps it complete).
"""

from __future__ import annotations

import io
import pickle
import warnings
from typing import IO, Any

from bps.errors import UnsafeCheckpointError

BPS_CLASSES: frozenset[tuple[str, str]] = frozenset({
    ("bps.config", "Config"), ("bps.config", "EnvConfig"), ("bps.config", "PolicyConfig"),
    ("bps.config", "BOConfig"), ("bps.config", "ARSConfig"), ("bps.config", "ABSConfig"),
    ("bps.config", "CMAESConfig"), ("bps.config", "RunConfig"),
    ("bps.critics.advantage_mean", "AdvantageMean"),
    ("bps.critics.advantage_mean", "CenterAdvantages"),
    ("bps.critics.ensemble", "CriticEnsemble"),
    ("bps.critics.networks", "EnsembleMLP"),
    ("bps.critics.replay", "Batch"), ("bps.critics.replay", "ReplayBuffer"),
    ("bps.critics.state_sample", "StateSample"), ("bps.critics.targets", "CenterReturns"),
    ("bps.envs.make", "EnvSpec"), ("bps.envs.rollout", "Episode"),
    ("bps.envs.rollout", "Transitions"),
    ("bps.gp.fit", "Hyperparameters"),
    ("bps.gp.means", "ConstantMean"),
    ("bps.gp.model", "GradientGP"),
    ("bps.methods.abs", "ABS"), ("bps.methods.ars", "ARS"), ("bps.methods.gibo", "GIBO"),
    ("bps.methods.mpd", "MPD"), ("bps.methods.cma_es", "CMAES"), ("bps.methods.base", "Request"),
    ("bps.policies.linear", "LinearPolicy"),
    ("bps.policies.normalizer", "Normalizer"), ("bps.policies.torch_form", "PolicyForm"),
    ("bps.run.reevaluation", "Estimate"), ("bps.run.runner", "RunState"),
    ("bps.run.runner", "Closing"), ("bps.envs.evaluator", "EvalJob"),
    ("bps.methods.base", "NoScores"), ("bps.methods.abs", "TestR2"),
})
"""Every BPS class found in a checkpoint. Their constructors and __setstate__ only store
values, so building one from hostile input gives a wrong object at worst, never a call."""

LIBRARY_GLOBALS: frozenset[tuple[str, str]] = frozenset({
    ("collections", "OrderedDict"),  # module state dicts (parameters, buffers, hooks)
    ("pathlib", "PosixPath"),  # run.out
    # arrays and scalars: constructors that only copy bytes into a dtype and shape
    ("numpy", "dtype"), ("numpy", "ndarray"),
    ("numpy._core.numeric", "_frombuffer"),
    ("numpy._core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "scalar"),
    # the methods' random generators (their constructors take a bit generator or its name)
    ("numpy.random._pickle", "__generator_ctor"), ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random._pcg64", "PCG64"),
    ("numpy.random.bit_generator", "SeedSequence"),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    # tensors and parameters: the same rebuild functions torch.load(weights_only=True) admits
    ("torch", "float32"), ("torch", "float64"),
    ("torch._utils", "_rebuild_tensor_v2"), ("torch._utils", "_rebuild_parameter"),
})

ALLOWED: frozenset[tuple[str, str]] = BPS_CLASSES | LIBRARY_GLOBALS


def _storage_from_bytes(data: bytes) -> Any:
    """torch.storage._load_from_bytes, whose nested torch.load admits any code, with torch's own
    weights-only rules instead (storages serialize as a nested legacy torch.save)."""
    import torch

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # TypedStorage deprecation
            return torch.load(io.BytesIO(data), weights_only=True)
    except pickle.UnpicklingError as e:
        reason = next((line for line in str(e).splitlines() if "GLOBAL" in line), str(e)[:200])
        raise UnsafeCheckpointError(
            f"A tensor in the checkpoint holds a nested pickle that torch's weights-only loader "
            f"refused ({reason.strip()}); loading it could run arbitrary code, so BPS refused "
            "it and ran nothing. Do not trust this run folder: rerun the run. If you wrote it "
            "yourself, --trust-checkpoint loads it with plain pickle.") from e


SUBSTITUTES: dict[tuple[str, str], Any] = {("torch.storage", "_load_from_bytes"): _storage_from_bytes}
"""Globals whose original would load code; they resolve to a checked equivalent."""


class SafeUnpickler(pickle.Unpickler):
    """Resolves only `ALLOWED` globals (and `SUBSTITUTES`); anything else is refused before it
    is imported, so a refused pickle runs nothing."""

    def __init__(self, file: IO[bytes], source: str) -> None:
        super().__init__(file)
        self.source = source

    def find_class(self, module: str, name: str) -> Any:
        key = (module, name)
        if key in SUBSTITUTES:
            return SUBSTITUTES[key]
        if key not in ALLOWED:
            raise UnsafeCheckpointError(
                f"{self.source} names the Python global `{module}.{name}`, which is not among "
                "the classes and functions a BPS checkpoint is made of; loading it could run "
                "arbitrary code, so BPS refused it and ran nothing. If the run folder came from "
                "someone else, do not trust it: rerun the run from its config.json settings. If "
                "you wrote it yourself with another BPS version, `bps resume RUN_DIR "
                "--trust-checkpoint` loads it once with plain pickle.")
        return super().find_class(module, name)

    def persistent_load(self, pid: Any) -> Any:
        raise UnsafeCheckpointError(
            f"{self.source} uses pickle persistent ids, which BPS checkpoints never contain; "
            "it was refused unread. Rerun the run, or load the file only if you trust it.")


def safe_load(file: IO[bytes], source: str) -> Any:
    """pickle.load that admits only the allow-listed globals; `source` names the file in errors."""
    return SafeUnpickler(file, source).load()
