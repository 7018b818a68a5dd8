"""Every kind of policy a run produces, and reading a saved one back whatever its kind.

Local BO, ARS and CMA-ES search `LinearPolicy`'s θ (a linear policy, or one with a tanh hidden
layer); the deep-RL references train an MLP actor (`MLPPolicy`). Both are deterministic maps
from the raw observation to an action in the box, with `actor()` for the step loop and `save`
to a `.npz` of plain arrays; a file says which kind it holds by its `kind` entry (the searched
policy's files have none).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from bps.archives import READ_ERRORS, unreadable_policy
from bps.errors import CheckpointError
from bps.policies.linear import LinearPolicy
from bps.policies.mlp import KIND as MLP_KIND
from bps.policies.mlp import MLPPolicy

Policy = LinearPolicy | MLPPolicy


def load_policy(path: str | Path, data: bytes | None = None) -> tuple[Policy, dict[str, str]]:
    """The policy saved in `path` (either kind) with its metadata, read from `data` (the file's
    bytes) where the caller has read them. Pickles are refused."""
    try:
        with np.load(path if data is None else io.BytesIO(data), allow_pickle=False) as f:
            kind = str(f["kind"]) if "kind" in f.files else "linear"
    except READ_ERRORS as e:
        raise unreadable_policy(path, data, e, "a .npz written by BPS (a run folder's "
                                "final_policy.npz or best_policy.npz)") from e
    if kind == MLP_KIND:
        return MLPPolicy.load(path, data)
    if kind != "linear":
        raise CheckpointError(f"{path} holds a policy of kind {kind!r}; this BPS reads linear "
                              f"and {MLP_KIND!r} policies. Read it with the BPS that wrote it.")
    return LinearPolicy.load(path, data)
