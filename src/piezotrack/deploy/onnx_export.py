"""ONNX export of one model step, with the recurrent state as explicit tensors.

The graph is the network's single step at the model rate, normalisation and
correction form included:

* inputs ``features`` (1, n_inputs) float32 — the raw feature vector in the
  order of :func:`piezotrack.learn.features.window_features` (positions µm,
  then velocities µm/s, then accelerations µm/s²) — and the state: ``h0``,
  ``c0``, ``h1``, ``c1`` … (1, hidden) per layer for an LSTM, ``h0``, ``h1`` …
  for a GRU, none for NARX;
* outputs ``correction`` (1,) µm — c_m(j), already converted from a
  ``"reference"`` target — and the next state ``h0_next``, ``c0_next`` ….

The input filter (the FIR taps in the metadata's ``features.input_filter``),
the feature computation, the interpolation to the loop rate, clamping and
slew limiting stay with the caller (:mod:`piezotrack.deploy.streaming` shows
them; the generated C includes them). The spec needed for that is stored in
the model's metadata (``metadata_props["piezotrack"]``, JSON).

Exporter: the torch.export-based ("dynamo") exporter of torch ≥ 2.9, with
``external_data=False`` so the weights are embedded in the one file, and
distinct example tensors for every state input. The legacy TorchScript
exporter also works for these networks but is deprecated. ONNX Runtime has
no float64 LSTM/GRU kernel, so only float32 is exported for those.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import logging
import os
import warnings

import numpy as np
import torch
from torch import nn

from piezotrack import __version__
from piezotrack.deploy.streaming import accepted_range, check_streamable, preview_samples
from piezotrack.errors import ConfigError
from piezotrack.io.atomic import atomic_write_bytes
from piezotrack.learn.model import InverseModel

log = logging.getLogger(__name__)

OPSET = 18


def state_names(model: InverseModel) -> list[str]:
    """Names of the state inputs, in order (outputs add ``_next``)."""
    net = model.network
    if net.kind == "lstm":
        return [f"{p}{i}" for i in range(net.layers) for p in ("h", "c")]
    if net.kind == "gru":
        return [f"h{i}" for i in range(net.layers)]
    return []


class StepGraph(nn.Module):
    """One model step of an inverse network, state per layer, correction out.

    ``forward(features (B, n_inputs), *state) -> (correction (B,), *next_state)``,
    the state as listed by :func:`state_names`, each (B, hidden).
    """

    def __init__(self, model: InverseModel) -> None:
        super().__init__()
        self.net = copy.deepcopy(model.network).eval()
        self.kind = self.net.kind
        self.reference_target = model.spec.target == "reference"
        self.centre = model.spec.past

    def forward(self, features: torch.Tensor, *state: torch.Tensor):
        if self.kind == "lstm":
            packed = (torch.stack(state[0::2]), torch.stack(state[1::2]))
        elif self.kind == "gru":
            packed = (torch.stack(state),)
        else:
            packed = ()
        out, new = self.net.step(features, packed)
        if self.reference_target:
            out = out - features[:, self.centre]
        if self.kind == "lstm":
            h, c = new
            flat = [t for i in range(h.shape[0]) for t in (h[i], c[i])]
        elif self.kind == "gru":
            flat = [new[0][i] for i in range(new[0].shape[0])]
        else:
            flat = []
        return (out, *flat)


def example_inputs(model: InverseModel, *, seed: int = 0) -> tuple[torch.Tensor, ...]:
    """Distinct random tensors for ``features`` and every state input."""
    g = torch.Generator().manual_seed(seed)
    net = model.network
    hidden = getattr(net, "hidden", 0)
    x = torch.randn(1, net.n_inputs, generator=g)
    return (x, *[torch.randn(1, hidden, generator=g) for _ in state_names(model)])


def metadata(model: InverseModel) -> dict:
    """What a caller needs beside the graph to reproduce the streaming algorithm."""
    return {
        "package_version": __version__,
        "network": model.network.kind,
        "features": dataclasses.asdict(model.spec),
        "n_inputs": model.spec.n_inputs,
        "feature_order": "positions y(j-past..j+future) µm, then velocities µm/s, "
        "then accelerations µm/s^2 (central differences)",
        "loop_rate_hz": 1.0 / model.loop_dt,
        "model_rate_hz": 1.0 / model.model_dt,
        "preview_samples": preview_samples(model.spec),
        "input_filter": "features.input_filter: FIR taps at the loop rate applied to each accepted desired "
        "sample before anything else (u(t) = sum_i taps[i] * yd(t - 2H + i), yd before the "
        "first taken as the first); the positions, the features and the desired the "
        "correction is added to are u (as piezotrack.deploy.streaming)",
        "stroke_um": list(model.stroke_um),
        "accepted_desired_um": list(accepted_range(model.stroke_um)),
        "fault_rule": "refuse a desired sample that is not finite or outside "
        "accepted_desired_um: use the last accepted one instead, count it; "
        "clamp NaN to a bound; hold the previous correction if the output "
        "is not finite (as piezotrack.deploy.streaming)",
        "rate_limit_um_s": model.rate_limit_um_s,
        "state_inputs": state_names(model),
        "output": "correction c_m(j), µm",
    }


def to_onnx_bytes(model: InverseModel, *, dtype: str = "float32") -> bytes:
    """The serialised ONNX model (weights embedded) of one model step."""
    if dtype != "float32":
        raise ConfigError(
            f"ONNX export supports dtype float32 only (got {dtype!r}): ONNX Runtime has no "
            "float64 LSTM/GRU kernel. For double precision generate C code instead: "
            "export_c(model, ..., dtype='float64')",
            suggest={"format": "c", "dtype": "float64"},
        )
    import onnx  # the 'export' extra

    check_streamable(model)
    graph = StepGraph(model).eval()
    args = example_inputs(model)
    names = state_names(model)
    with warnings.catch_warnings():
        # nn.LSTM/GRU re-assign _flat_weights during tracing; harmless here
        warnings.filterwarnings("ignore", message=".*_flat_weights.*")
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", category=FutureWarning)
        program = torch.onnx.export(
            graph,
            args,
            None,
            dynamo=True,
            external_data=False,
            verbose=False,
            opset_version=OPSET,
            input_names=["features", *names],
            output_names=["correction", *[f"{n}_next" for n in names]],
        )
    proto = program.model_proto
    onnx.helper.set_model_props(proto, {"piezotrack": json.dumps(metadata(model))})
    proto.doc_string = (
        f"piezotrack {model.network.kind} inverse model, one step at "
        f"{1 / model.model_dt:g} Hz; see metadata_props['piezotrack']"
    )
    onnx.checker.check_model(proto)
    return proto.SerializeToString()


def export_onnx(model: InverseModel, path: str | os.PathLike, *, dtype: str = "float32") -> None:
    """Write the one-step ONNX model to ``path`` atomically (a single file).

    Parameters
    ----------
    model : InverseModel
    path : path-like
        Destination ``.onnx`` file; its folder is created if needed.
    dtype : {"float32"}
    """
    data = to_onnx_bytes(model, dtype=dtype)
    atomic_write_bytes(path, data)
    log.info("wrote %s (%d bytes)", os.fspath(path), len(data))


def onnx_session(path_or_bytes: str | os.PathLike | bytes, *, threads: int = 1):
    """An ONNX Runtime CPU session with ``threads`` intra-op threads, sequential."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    source = path_or_bytes if isinstance(path_or_bytes, bytes) else os.fspath(path_or_bytes)
    return ort.InferenceSession(source, sess_options=opts, providers=["CPUExecutionProvider"])


def compare_onnx(model: InverseModel, path_or_bytes, *, steps: int = 10_000, seed: int = 0) -> tuple[float, float]:
    """Largest |ONNX − PyTorch| over ``steps`` model steps, each side feeding back its state.

    Both start from the same random state (a distinct tensor per layer and
    for h and c) and see the same random features, drawn around the
    normalisation means. PyTorch runs the network over the whole sequence;
    ONNX Runtime runs it one step at a time.

    Returns
    -------
    (float, float)
        Worst correction difference (µm) and worst state difference.
    """
    session = onnx_session(path_or_bytes)
    rng = np.random.default_rng(seed)
    net = model.network
    x = (
        net.in_mean.detach().cpu().numpy()
        + net.in_std.detach().cpu().numpy() * rng.standard_normal((steps, net.n_inputs))
    ).astype(np.float32)
    names = state_names(model)
    hidden = getattr(net, "hidden", 0)
    state = [rng.standard_normal((1, hidden)).astype(np.float32) for _ in names]
    if net.kind == "lstm":
        packed = (torch.from_numpy(np.stack(state[0::2])), torch.from_numpy(np.stack(state[1::2])))
    elif net.kind == "gru":
        packed = (torch.from_numpy(np.stack(state)),)
    else:
        packed = ()
    with torch.inference_mode():
        ref, final = net(torch.from_numpy(x)[None], packed)
    ref = ref[0].double().numpy()
    if model.spec.target == "reference":
        ref = ref - x[:, model.spec.past]
    worst = 0.0
    for t in range(steps):
        out = session.run(None, {"features": x[t : t + 1], **dict(zip(names, state, strict=True))})
        worst = max(worst, abs(float(out[0][0]) - float(ref[t])))
        state = out[1:]
    if net.kind == "lstm":
        final_flat = [t[i].numpy() for i in range(net.layers) for t in final]
    elif net.kind == "gru":
        final_flat = [final[0][i].numpy() for i in range(net.layers)]
    else:
        final_flat = []
    state_err = max((float(np.abs(a - b).max()) for a, b in zip(state, final_flat, strict=True)), default=0.0)
    return worst, state_err
