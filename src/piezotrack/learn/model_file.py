"""Saving and loading :class:`~piezotrack.learn.model.InverseModel` files.

A model file is an uncompressed NumPy ``.npz`` archive (a zip) holding

* ``model.json`` — the description: format name and version, network kind
  and hyper-parameters, feature spec, loop sample time, stroke, rate limit,
  training envelope, normalisation, package version, training metadata and
  a SHA-256 of the weights;
* one array per tensor of the network's ``state_dict`` (``w/<name>``).

No pickled objects: it loads with ``allow_pickle=False``. Loading checks
the format, version, digest, names and shapes and refuses anything else
with a :class:`~piezotrack.errors.ModelFileError`. Writing is atomic.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import zipfile

import numpy as np
import torch

from piezotrack import __version__
from piezotrack.errors import ConfigError, ModelFileError
from piezotrack.io.atomic import atomic_write_bytes
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.networks import build_network

FORMAT = "piezotrack-inverse-model"
FORMAT_VERSION = 1


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def describe(model: InverseModel) -> dict:
    """The JSON description of a model (without the weights)."""
    net = model.network
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "package_version": __version__,
        "network": {"kind": net.kind, "n_inputs": net.n_inputs, "hyper": network_hyper(net)},
        "features": dataclasses.asdict(model.spec),
        "loop_rate_hz": 1.0 / model.loop_dt,
        "model_rate_hz": 1.0 / model.model_dt,
        "stroke_um": list(model.stroke_um),
        "rate_limit_um_s": model.rate_limit_um_s,
        "envelope": dataclasses.asdict(model.envelope),
        "normalisation": {
            "in_mean": net.in_mean.tolist(),
            "in_std": net.in_std.tolist(),
            "out_mean": float(net.out_mean),
            "out_std": float(net.out_std),
        },
        "meta": model.meta,
    }


def network_hyper(net) -> dict:
    if net.kind == "narx":
        return {"hidden_sizes": list(net.hidden_sizes)}
    return {"hidden": net.hidden, "layers": net.layers, "dropout": float(net.drop.p), "skip": net.skip is not None}


def save_model(path: str | os.PathLike, model: InverseModel) -> None:
    """Write ``model`` to ``path`` atomically."""
    arrays = {f"w/{k}": v.detach().cpu().numpy() for k, v in model.network.state_dict().items()}
    desc = describe(model)
    desc["weights_sha256"] = _digest(arrays)
    buffer = io.BytesIO()
    np.savez(buffer, **{"model.json": np.frombuffer(json.dumps(desc, indent=1).encode(), dtype=np.uint8)}, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def load_model(path: str | os.PathLike, *, device: str = "cpu") -> InverseModel:
    """Read and check a model file; see the module docstring for what is checked."""
    where = f"model file {os.fspath(path)}"
    if not os.path.exists(path):
        raise ModelFileError(f"{where} does not exist")
    try:
        with np.load(path, allow_pickle=False) as archive:
            contents = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise ModelFileError(
            f"{where} is not a piezotrack model (unreadable archive: {exc}); "
            "was it truncated or written by another program?"
        ) from None
    if "model.json" not in contents:
        raise ModelFileError(f"{where} has no model.json description; it is not a piezotrack model")
    try:
        desc = json.loads(contents.pop("model.json").tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{where}: its model.json is corrupt ({exc})") from None
    if desc.get("format") != FORMAT:
        raise ModelFileError(f"{where} has format {desc.get('format')!r}, expected {FORMAT!r}")
    if desc.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(
            f"{where} is format version {desc.get('format_version')}, this piezotrack "
            f"({__version__}) reads version {FORMAT_VERSION}; re-train or use a matching piezotrack"
        )
    if _digest(contents) != desc.get("weights_sha256"):
        raise ModelFileError(f"{where}: the weights do not match their recorded digest (corrupt file)")
    try:
        spec = FeatureSpec(**desc["features"]).validate()
        net_desc = desc["network"]
        net = build_network(net_desc["kind"], int(net_desc["n_inputs"]), **net_desc["hyper"])
        if net.n_inputs != spec.n_inputs:
            raise ModelFileError(f"{where}: network takes {net.n_inputs} inputs, features give {spec.n_inputs}")
        state = {k[2:]: torch.from_numpy(np.array(v)) for k, v in contents.items() if k.startswith("w/")}
        missing = set(net.state_dict()) ^ set(state)
        if missing:
            raise ModelFileError(f"{where}: weights {sorted(missing)} missing or unexpected")
        for k, v in net.state_dict().items():
            if tuple(v.shape) != tuple(state[k].shape):
                raise ModelFileError(
                    f"{where}: weight {k} has shape {tuple(state[k].shape)}, expected {tuple(v.shape)}"
                )
        net.load_state_dict(state)
        env = desc["envelope"]
        model = InverseModel(
            network=net.to(device).eval(),
            spec=spec,
            loop_dt=1.0 / float(desc["loop_rate_hz"]),
            stroke_um=tuple(desc["stroke_um"]),
            rate_limit_um_s=float(desc["rate_limit_um_s"]),
            envelope=Envelope(tuple(env["position_um"]), float(env["velocity_um_s"]), float(env["acceleration_um_s2"])),
            meta=desc.get("meta", {}),
        )
    except (KeyError, TypeError, ConfigError) as exc:
        raise ModelFileError(f"{where}: incomplete or incompatible description ({exc})") from None
    return model
