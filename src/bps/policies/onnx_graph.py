"""The policy as one ONNX graph, built by torch's exporter and run by onnxruntime.

The graph maps observations `b x o` (float64, any batch size b) to actions `b x a`:
normalizer, linear map (or hidden layer and linear map), squash and rescale to the action box,
as `LinearPolicy.__call__` computes them. It needs the extra `export` (onnx, onnxruntime and
onnxscript, which torch's exporter uses).
"""

from __future__ import annotations

import json
import logging
import warnings
from typing import Any

import numpy as np
import torch

from bps.errors import BPSError
from bps.policies.linear import LinearPolicy
from bps.policies.plain import json_value
from bps.policies.torch_form import TORCH_SQUASH

INPUT, OUTPUT = "observation", "action"
"""The names of the graph's input and output."""
OPSET = 20


def require_onnx() -> None:
    """Raise a BPSError that says how to install the extra when an ONNX package is missing."""
    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
        import onnxscript  # noqa: F401  (torch's exporter writes the graph with it)
    except ImportError as e:
        raise BPSError(
            f"Exporting ONNX needs the onnx, onnxruntime and onnxscript packages ({e}). Install "
            "the extra with `pip install -e '.[export]'` (or `pip install bps[export]`), or "
            "export plain arrays, which need only NumPy: --format npz or --format json.") from e


class PolicyGraph(torch.nn.Module):
    """a = low + (high − low)/2 · (squash(W (s − μ)/σ) + 1) for observations `b x o`; with a
    hidden layer, squash(W₂ tanh(W₁ (s − μ)/σ + b₁)) in place of squash(W (s − μ)/σ)."""

    shift: torch.Tensor  # μ and σ as the normalizer applies them: `o`
    std: torch.Tensor
    W: torch.Tensor  # `a x o` (the linear policy)
    W1: torch.Tensor  # `H x o`, `H` and `a x H` (with a hidden layer)
    b1: torch.Tensor
    W2: torch.Tensor
    low: torch.Tensor  # `a`
    scale: torch.Tensor  # (high − low)/2: `a`

    def __init__(self, policy: LinearPolicy) -> None:
        super().__init__()
        n = policy.normalizer
        theta = np.asarray(policy.theta, np.float64)
        maps = (dict(zip(("W1", "b1", "W2"), policy.shape.layers(theta), strict=True))
                if policy.hidden else {"W": policy.W})
        for name, value in (("shift", n.shift), ("std", n.std), *maps.items(),
                            ("low", policy.action_low),
                            ("scale", (policy.action_high - policy.action_low) / 2.0)):
            self.register_buffer(name, torch.as_tensor(np.asarray(value, np.float64)))
        self.hidden = policy.hidden
        self.squash = TORCH_SQUASH[policy.squash]

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        s = (obs - self.shift) / self.std
        z = torch.tanh(s @ self.W1.T + self.b1) @ self.W2.T if self.hidden else s @ self.W.T
        return self.low + self.scale * (self.squash(z) + 1.0)


def policy_to_onnx(policy: LinearPolicy, metadata: dict[str, Any]) -> bytes:
    """The serialized ONNX model of `policy`, with `metadata` and the policy's action box and
    squash as its metadata properties (strings as they are, anything else as JSON text, as in
    a .json export)."""
    require_onnx()
    graph = PolicyGraph(policy).eval()
    example = (torch.zeros(2, policy.obs_dim, dtype=torch.float64),)
    exporter_log = logging.getLogger("torch.onnx")
    level = exporter_log.level
    exporter_log.setLevel(logging.ERROR)  # it warns about optional packages (torchvision)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # deprecations inside torch's own export stack
            program = torch.onnx.export(
                graph, example, dynamo=True, verbose=False, opset_version=OPSET,
                input_names=[INPUT], output_names=[OUTPUT],
                dynamic_shapes=({0: torch.export.Dim("batch")},))
    finally:
        exporter_log.setLevel(level)
    assert program is not None, "the dynamo exporter returns the program"
    model = program.model_proto
    inner = ("W2 tanh(W1 (obs - mean)/std + b1)" if policy.hidden else "W (obs - mean)/std")
    model.doc_string = (f"BPS {'MLP' if policy.hidden else 'linear'} policy: action = low + "
                        f"(high - low)/2 * (squash({inner}) + 1); input 'observation' float64 "
                        "[batch, obs], output 'action' float64 [batch, act].")
    box: dict[str, Any] = {"action_low": policy.action_low, "action_high": policy.action_high,
                           "squash": policy.squash}
    if policy.hidden:
        box["hidden"] = policy.hidden
    for key, value in {**metadata, **box}.items():
        entry = model.metadata_props.add()
        text = value if isinstance(value, str) else json.dumps(json_value(value), allow_nan=False)
        entry.key, entry.value = key, text
    import onnx

    onnx.checker.check_model(model)
    return bytes(model.SerializeToString())


def onnx_actions(model: bytes, states: np.ndarray) -> np.ndarray:
    """onnxruntime's actions of the serialized `model` for `states` (`b x o`)."""
    import onnxruntime

    runtime = onnxruntime.InferenceSession(model, providers=["CPUExecutionProvider"])
    return np.asarray(runtime.run([OUTPUT], {INPUT: np.asarray(states, np.float64)})[0])


def onnx_metadata(model: bytes) -> dict[str, str]:
    """The metadata properties of the serialized `model`."""
    import onnx

    return {p.key: p.value for p in onnx.load_from_string(model).metadata_props}
