"""Saving and loading model files (``.ptk``): learned inverses and identified models.

A model file is an uncompressed NumPy ``.npz`` archive (a zip) holding

* ``model.json`` — the description: format name and version, the model
  ``kind`` (``"network"`` or ``"prandtl-ishlinskii"``), what the model
  ``maps`` (:data:`MAPS_REFERENCE` for a closed-loop inverse used by
  ``piezotrack compensate``, :data:`MAPS_VOLTAGE` for a feed-forward model used
  by ``piezotrack feedforward``), its parameters, rates, limits, envelope,
  normalisation, package version, training metadata, and ``sha256``;
* one array per tensor (``w/<name>``).

``sha256`` is the digest of the canonical JSON of the whole description
except ``sha256`` itself (sorted keys, no spaces) followed by the names,
dtypes, shapes and bytes of every array: editing any field of ``model.json``
or any weight is detected.

No pickled objects. Loading never trusts the file before checking it, in
this order: the zip directory (only known members, each stored
uncompressed and no larger than the description says it should be), then
``model.json`` (at most :data:`MAX_DESCRIPTION_BYTES`), its format and
version, then a schema check of every field (types, finiteness, ranges,
sizes within :data:`MAX_HIDDEN`, :data:`MAX_LAYERS`, ...); only then are the
arrays read, their shapes and dtypes compared with the ones the description
implies (computed on PyTorch's ``meta`` device, which allocates nothing), the
digest compared, and the network built. Anything else is a
:class:`~piezotrack.errors.ModelFileError` naming the file, the field and
what would be right. Writing is atomic.

Files of format version 1 (whose digest covered only the weights) are
refused with a request to re-train: their descriptions could have been
edited without detection, so reading them silently would defeat the check.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import zipfile
from collections.abc import Callable, Mapping

import numpy as np
import torch

from piezotrack import __version__
from piezotrack.errors import ConfigError, ModelFileError
from piezotrack.io.atomic import atomic_write_bytes
from piezotrack.learn.features import FEATURE_SETS, INTERPOLATIONS, MAX_FILTER_TAPS, TARGETS, FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.networks import NETWORKS, build_network

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MAPS_REFERENCE",
    "MAPS_VOLTAGE",
    "describe",
    "load_model",
    "read_description",
    "read_model_file",
    "save_model",
    "write_model_file",
]

FORMAT = "piezotrack-inverse-model"
FORMAT_VERSION = 2

#: A closed-loop inverse: desired positions -> the reference for the unchanged loop (``compensate``).
MAPS_REFERENCE = "position->reference"
#: A feed-forward model: desired positions -> the amplifier voltage (``feedforward``).
MAPS_VOLTAGE = "position->voltage"
#: Which command uses a model of each ``maps``, for the messages.
COMMAND_FOR = {
    MAPS_REFERENCE: "piezotrack compensate (closed-loop inverses come from 'piezotrack train')",
    MAPS_VOLTAGE: "piezotrack feedforward (feed-forward models come from 'piezotrack identify')",
}

KIND_NETWORK = "network"

MAX_DESCRIPTION_BYTES = 4 << 20
MAX_MEMBERS = 256
MAX_HIDDEN = 4096
MAX_LAYERS = 16
MAX_WINDOW = 1000
MAX_DECIMATION = 10000
MAX_PARAMETERS = 50_000_000
#: Loop rates a model may declare, Hz.
RATE_RANGE_HZ = (1.0, 1.0e7)
#: Slack for the .npy header of a member beyond its data, bytes.
_HEADER_SLACK = 4096
_JSON = "model.json"


# ----------------------------------------------------------------------------------------------
# The container: write, read the directory and the description, read the arrays, the digest.


def _canonical(desc: Mapping) -> bytes:
    body = {k: v for k, v in desc.items() if k != "sha256"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode()


def _digest(desc: Mapping, arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    h.update(_canonical(desc))
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_model_file(path: str | os.PathLike, desc: dict, arrays: Mapping[str, np.ndarray]) -> None:
    """Write a description and its arrays (names without the ``w/`` prefix) atomically, with the digest.

    ``desc`` must be JSON-serialisable; ``format``, ``format_version`` and
    ``sha256`` are set here.
    """
    desc = {"format": FORMAT, "format_version": FORMAT_VERSION, **desc}
    desc.pop("sha256", None)
    desc = json.loads(json.dumps(desc))  # what a reader will see (tuples -> lists, ...)
    stored = {f"w/{k}": np.ascontiguousarray(v) for k, v in arrays.items()}
    desc["sha256"] = _digest(desc, stored)
    text = json.dumps(desc, indent=1).encode()
    buffer = io.BytesIO()
    np.savez(buffer, **{_JSON: np.frombuffer(text, dtype=np.uint8)}, **stored)
    atomic_write_bytes(path, buffer.getvalue())


def _where(path) -> str:
    return f"model file {os.fspath(path)}"


def _open(path) -> tuple[zipfile.ZipFile, dict[str, zipfile.ZipInfo]]:
    where = _where(path)
    if not os.path.exists(path):
        raise ModelFileError(f"{where} does not exist")
    if not os.path.isfile(path):
        raise ModelFileError(f"{where} is not a regular file")
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise ModelFileError(
            f"{where} is not a piezotrack model (unreadable archive: {exc}); a model file is the "
            "zip that 'piezotrack train' or 'piezotrack identify' writes; was it truncated or "
            "written by another program?"
        ) from None
    infos = zf.infolist()
    if len(infos) > MAX_MEMBERS:
        zf.close()
        raise ModelFileError(f"{where} has {len(infos)} archive members; a model file has at most {MAX_MEMBERS}")
    members: dict[str, zipfile.ZipInfo] = {}
    for info in infos:
        name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
        if name in members:
            zf.close()
            raise ModelFileError(f"{where} holds member {info.filename!r} twice; a model file names each once")
        if info.compress_type != zipfile.ZIP_STORED:
            zf.close()
            raise ModelFileError(
                f"{where}: member {info.filename!r} is compressed; model files are stored "
                "uncompressed, as save_model writes them"
            )
        members[name] = info
    return zf, members


def _read_array(zf: zipfile.ZipFile, info: zipfile.ZipInfo, where: str) -> np.ndarray:
    try:
        with zf.open(info) as handle:
            return np.lib.format.read_array(handle, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, RuntimeError) as exc:
        raise ModelFileError(
            f"{where}: member {info.filename!r} is not a readable array ({exc}); corrupt file?"
        ) from None


def _read_json(zf, members, where) -> dict:
    info = members.get(_JSON)
    if info is None:
        raise ModelFileError(f"{where} has no {_JSON} description; it is not a piezotrack model")
    if info.file_size > MAX_DESCRIPTION_BYTES:
        raise ModelFileError(
            f"{where}: its {_JSON} is {info.file_size} bytes; a description is at most {MAX_DESCRIPTION_BYTES} bytes"
        )
    raw = _read_array(zf, info, where)
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise ModelFileError(f"{where}: its {_JSON} is a {raw.dtype} array of shape {raw.shape}, expected bytes")
    try:
        desc = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ModelFileError(f"{where}: its {_JSON} is corrupt ({exc})") from None
    if not isinstance(desc, dict):
        raise ModelFileError(
            f'{where}: its {_JSON} is a JSON {type(desc).__name__}; it must be an object ({{"format": ..., ...}})'
        )
    if desc.get("format") != FORMAT:
        raise ModelFileError(f"{where} has format {desc.get('format')!r}, expected {FORMAT!r}")
    version = desc.get("format_version")
    if version != FORMAT_VERSION:
        hint = (
            "its description was not covered by the digest, so it cannot be trusted; re-train "
            "(piezotrack train / identify) to write a current file"
            if version == 1
            else "re-train with this piezotrack or use a matching piezotrack"
        )
        raise ModelFileError(
            f"{where} is format version {version!r}, this piezotrack ({__version__}) reads version "
            f"{FORMAT_VERSION}; {hint}"
        )
    if not isinstance(desc.get("sha256"), str):
        raise ModelFileError(f"{where}: model.json field sha256 is missing; it must be the file's hex digest")
    return desc


def read_description(path: str | os.PathLike) -> dict:
    """The checked-format ``model.json`` of a model file, without reading any array.

    Only the container, format and version are checked here; use it to see
    ``kind`` and ``maps`` before choosing a loader.
    """
    zf, members = _open(path)
    with zf:
        return _read_json(zf, members, _where(path))


Shapes = dict[str, tuple[tuple[int, ...], np.dtype]]


def read_model_file(
    path: str | os.PathLike, validate: Callable[[dict, str], Shapes]
) -> tuple[dict, dict[str, np.ndarray]]:
    """Read a model file: directory, description, ``validate(desc, where)``, arrays, digest.

    ``validate`` checks the description's fields (raising ModelFileError) and
    returns the expected arrays ``{name: (shape, dtype)}`` (names without
    ``w/``); members not in it are refused, and none is read before its size
    in the zip directory fits the expected shape.
    """
    where = _where(path)
    zf, members = _open(path)
    with zf:
        desc = _read_json(zf, members, where)
        expected = validate(desc, where)
        present = {name[2:] for name in members if name.startswith("w/")}
        unknown = sorted(
            name for name in members if name != _JSON and not (name.startswith("w/") and name[2:] in expected)
        )
        if unknown:
            raise ModelFileError(
                f"{where}: unexpected archive members {unknown}; the description calls for "
                f"{_JSON} and {sorted('w/' + k for k in expected)}"
            )
        missing = sorted(set(expected) - present)
        if missing:
            raise ModelFileError(f"{where}: arrays {['w/' + k for k in missing]} are missing; incomplete file")
        arrays = {}
        for name, (shape, dtype) in expected.items():
            info = members["w/" + name]
            need = int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
            if info.file_size > need + _HEADER_SLACK:
                raise ModelFileError(
                    f"{where}: member w/{name} is {info.file_size} bytes; the description gives it shape "
                    f"{shape} ({need} bytes); refusing to read it"
                )
            a = _read_array(zf, info, where)
            if a.shape != tuple(shape) or a.dtype != np.dtype(dtype):
                raise ModelFileError(
                    f"{where}: weight {name} is {a.dtype} of shape {a.shape}, the description implies "
                    f"{np.dtype(dtype)} of shape {tuple(shape)}"
                )
            if a.dtype.kind == "f" and not np.isfinite(a).all():
                raise ModelFileError(f"{where}: weight {name} contains NaN or inf; every weight must be finite")
            arrays["w/" + name] = a
    if _digest(desc, arrays) != desc["sha256"]:
        raise ModelFileError(
            f"{where}: the description or the weights do not match the recorded sha256 (the file was "
            "edited or is corrupt); re-save it from the program that made it"
        )
    return desc, {k[2:]: v for k, v in arrays.items()}


def check_maps(desc: Mapping, expect: str | None, where: str) -> None:
    """Refuse a model whose ``maps`` is not ``expect``, naming the command that uses it."""
    maps = desc.get("maps")
    if maps not in COMMAND_FOR:
        raise ModelFileError(f"{where}: model.json field maps is {maps!r}; it must be one of {sorted(COMMAND_FOR)}")
    if expect is not None and maps != expect:
        raise ModelFileError(
            f"{where} holds a model that maps {maps} ({desc.get('kind')}), but this needs one that maps "
            f"{expect}; use it with {COMMAND_FOR[maps]}, or give a model for {COMMAND_FOR[expect]}"
        )


# ----------------------------------------------------------------------------------------------
# Field checks shared by the kinds.


def _get(d: Mapping, key: str, where: str, field: str):
    if not isinstance(d, Mapping):
        raise ModelFileError(
            f"{where}: model.json field {field.rstrip('.') or '(top level)'} must be a JSON object, "
            f"got {type(d).__name__}"
        )
    if key not in d:
        raise ModelFileError(f"{where}: model.json has no field {field}{key}")
    return d[key]


def field_int(d: Mapping, key: str, where: str, lo: int, hi: int, field: str = "") -> int:
    """``d[key]`` as a whole number in ``lo..hi``."""
    value = _get(d, key, where, field)
    name = f"{field}{key}"
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ModelFileError(f"{where}: model.json field {name} is {value!r}; it must be a whole number in {lo}..{hi}")
    return value


def field_float(
    d: Mapping,
    key: str,
    where: str,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    field: str = "",
) -> float:
    """``d[key]`` as a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    value = _get(d, key, where, field)
    name = f"{field}{key}"
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bound = f"> {lo:g}" if lo_open else f">= {lo:g}"
        raise ModelFileError(
            f"{where}: model.json field {name} is {value!r}; it must be a finite number {bound}"
            + (f" and <= {hi:g}" if hi < math.inf else "")
        )
    return float(value)


def field_pair(d: Mapping, key: str, where: str, *, strict: bool = True, field: str = "") -> tuple[float, float]:
    """``d[key]`` as two finite numbers ``[lo, hi]`` with ``lo < hi`` (``<=`` unless ``strict``)."""
    value = _get(d, key, where, field)
    name = f"{field}{key}"
    good = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
        and (value[0] < value[1] if strict else value[0] <= value[1])
    )
    if not good:
        raise ModelFileError(
            f"{where}: model.json field {name} is {value!r}; it must be [low, high], two finite numbers "
            f"with low {'<' if strict else '<='} high"
        )
    return float(value[0]), float(value[1])


def field_rate(d: Mapping, key: str, where: str) -> float:
    lo, hi = RATE_RANGE_HZ
    return field_float(d, key, where, lo, hi)


def field_vector(d: Mapping, key: str, where: str, n: int, *, positive: bool = False, field: str = "") -> np.ndarray:
    value = _get(d, key, where, field)
    name = f"{field}{key}"
    good = (
        isinstance(value, list)
        and len(value) == n
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    )
    if good and positive:
        good = all(v > 0 for v in value)
    if not good:
        raise ModelFileError(
            f"{where}: model.json field {name} must be a list of {n} finite numbers"
            f"{' > 0' if positive else ''}, got {str(value)[:80]}"
        )
    return np.asarray(value, dtype=float)


# ----------------------------------------------------------------------------------------------
# Network models (InverseModel).


def network_hyper(net) -> dict:
    if net.kind == "narx":
        return {"hidden_sizes": list(net.hidden_sizes)}
    return {"hidden": net.hidden, "layers": net.layers, "dropout": float(net.drop.p), "skip": net.skip is not None}


def maps_of(model: InverseModel) -> str:
    """What an InverseModel maps: an Open-LSTM (``meta["output"] == "voltage_V"``) gives volts."""
    return MAPS_VOLTAGE if model.meta.get("output") == "voltage_V" else MAPS_REFERENCE


def describe(model: InverseModel) -> dict:
    """The JSON description of a model (without the weights and the digest)."""
    net = model.network
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": KIND_NETWORK,
        "maps": maps_of(model),
        "package_version": __version__,
        "network": {"kind": net.kind, "n_inputs": net.n_inputs, "hyper": network_hyper(net)},
        "features": dataclasses.asdict(model.spec),
        "loop_rate_hz": 1.0 / model.loop_dt,
        "model_rate_hz": 1.0 / model.model_dt,
        "stroke_um": list(model.stroke_um),
        "rate_limit_um_s": model.rate_limit_um_s,
        "envelope": _envelope_dict(model.envelope),
        "normalisation": {
            "in_mean": net.in_mean.tolist(),
            "in_std": net.in_std.tolist(),
            "out_mean": float(net.out_mean),
            "out_std": float(net.out_std),
        },
        "meta": model.meta,
    }


def save_model(path: str | os.PathLike, model: InverseModel) -> None:
    """Write ``model`` to ``path`` atomically."""
    arrays = {k: v.detach().cpu().numpy() for k, v in model.network.state_dict().items()}
    write_model_file(path, describe(model), arrays)


def _check_spec(desc, where) -> FeatureSpec:
    f = _get(desc, "features", where, "")
    if not isinstance(f, dict):
        raise ModelFileError(f"{where}: model.json field features must be an object, got {type(f).__name__}")
    allowed = {"features", "past", "future", "decimation", "target", "interpolation", "input_filter"}
    extra = sorted(set(f) - allowed)
    if extra:
        raise ModelFileError(f"{where}: model.json field features has unknown keys {extra}; allowed {sorted(allowed)}")
    if f.get("features") not in FEATURE_SETS:
        raise ModelFileError(
            f"{where}: model.json field features.features is {f.get('features')!r}; one of {list(FEATURE_SETS)}"
        )
    if f.get("target") not in TARGETS:
        raise ModelFileError(
            f"{where}: model.json field features.target is {f.get('target')!r}; one of {list(TARGETS)}"
        )
    interpolation = f.get("interpolation", "linear")  # files made before the field: linear
    if interpolation not in INTERPOLATIONS:
        raise ModelFileError(
            f"{where}: model.json field features.interpolation is {interpolation!r}; one of {list(INTERPOLATIONS)} "
            "(leave it out for linear, as files made before the field)"
        )
    return FeatureSpec(
        f["features"],
        field_int(f, "past", where, 0, MAX_WINDOW, "features."),
        field_int(f, "future", where, 0, MAX_WINDOW, "features."),
        field_int(f, "decimation", where, 1, MAX_DECIMATION, "features."),
        f["target"],
        interpolation,
        _check_input_filter(f, where),
    )


def _check_input_filter(f: Mapping, where: str) -> tuple[float, ...]:
    """The FIR input filter's taps (features.input_filter); files made before the field have none.

    Such a file's closed-loop model was trained with the zero-phase Butterworth
    named by ``meta.input_filter_hz`` (see :mod:`piezotrack.learn.prefilter`).
    """
    taps = f.get("input_filter", [])
    good = (
        isinstance(taps, list)
        and len(taps) <= MAX_FILTER_TAPS
        and (not taps or len(taps) % 2 == 1)
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in taps)
    )
    if good and taps:
        w = np.asarray(taps, dtype=float)
        good = bool(np.array_equal(w, w[::-1]) and abs(w.sum() - 1.0) <= 1e-9)
    if not good:
        raise ModelFileError(
            f"{where}: model.json field features.input_filter must be a list of an odd number (at most "
            f"{MAX_FILTER_TAPS}) of finite, symmetric taps summing to 1, or [] for none; got {str(taps)[:80]}"
        )
    return tuple(float(v) for v in taps)


def _check_network(desc, where, spec: FeatureSpec) -> tuple[str, int, dict]:
    net = _get(desc, "network", where, "")
    kind = _get(net, "kind", where, "network.")
    if kind not in NETWORKS:
        raise ModelFileError(f"{where}: model.json field network.kind is {kind!r}; one of {sorted(NETWORKS)}")
    n_inputs = field_int(net, "n_inputs", where, 1, 1_000_000, "network.")
    if n_inputs != spec.n_inputs:
        raise ModelFileError(
            f"{where}: model.json field network.n_inputs is {n_inputs}, but the features give {spec.n_inputs}"
        )
    hyper = _get(net, "hyper", where, "network.")
    if not isinstance(hyper, dict):
        raise ModelFileError(f"{where}: model.json field network.hyper must be an object, got {type(hyper).__name__}")
    if kind == "narx":
        allowed = {"hidden_sizes"}
        sizes = hyper.get("hidden_sizes")
        if (
            not isinstance(sizes, list)
            or not 0 <= len(sizes) <= MAX_LAYERS
            or not all(isinstance(s, int) and not isinstance(s, bool) and 1 <= s <= MAX_HIDDEN for s in sizes)
        ):
            raise ModelFileError(
                f"{where}: model.json field network.hyper.hidden_sizes is {str(sizes)[:80]}; it must be a list "
                f"of 0..{MAX_LAYERS} whole numbers in 1..{MAX_HIDDEN} (none: the linear inverse)"
            )
        checked = {"hidden_sizes": tuple(sizes)}
    else:
        allowed = {"hidden", "layers", "dropout", "skip"}
        checked = {
            "hidden": field_int(hyper, "hidden", where, 1, MAX_HIDDEN, "network.hyper."),
            "layers": field_int(hyper, "layers", where, 1, MAX_LAYERS, "network.hyper."),
            "dropout": field_float(hyper, "dropout", where, 0.0, 1.0, field="network.hyper."),
            "skip": hyper.get("skip"),
        }
        if checked["dropout"] >= 1.0:
            raise ModelFileError(
                f"{where}: model.json field network.hyper.dropout is {checked['dropout']!r}; it must be in [0, 1)"
            )
        if not isinstance(checked["skip"], bool):
            raise ModelFileError(f"{where}: model.json field network.hyper.skip is {checked['skip']!r}; true or false")
    extra = sorted(set(hyper) - allowed)
    if extra:
        raise ModelFileError(
            f"{where}: model.json field network.hyper has unknown keys {extra}; allowed {sorted(allowed)}"
        )
    return kind, n_inputs, checked


def _shapes_of(kind: str, n_inputs: int, hyper: dict, where: str) -> Shapes:
    """The state_dict shapes a network of this description has, computed without allocating."""
    try:
        with torch.device("meta"):
            net = build_network(kind, n_inputs, **hyper)
    except ConfigError as exc:
        raise ModelFileError(f"{where}: model.json field network does not describe a network ({exc})") from None
    shapes = {k: (tuple(v.shape), np.dtype(str(v.dtype).replace("torch.", ""))) for k, v in net.state_dict().items()}
    count = sum(int(np.prod(s)) for s, _ in shapes.values())
    if count > MAX_PARAMETERS:
        raise ModelFileError(
            f"{where}: model.json field network describes {count} parameters; at most {MAX_PARAMETERS} are read"
        )
    return shapes


def _validate_network(desc: dict, where: str, expect: str | None) -> Shapes:
    kind = desc.get("kind")
    if kind != KIND_NETWORK:
        if kind == "prandtl-ishlinskii":
            check_maps(desc, expect, where)
            raise ModelFileError(
                f"{where} is a Prandtl-Ishlinskii model, not a network; load it with "
                "piezotrack.baselines.pi_model_file.load_pi_model (or use it with 'piezotrack feedforward')"
            )
        raise ModelFileError(f"{where}: model.json field kind is {kind!r}; a network model has kind {KIND_NETWORK!r}")
    check_maps(desc, expect, where)
    spec = _check_spec(desc, where)
    net_kind, n_inputs, hyper = _check_network(desc, where, spec)
    loop = field_rate(desc, "loop_rate_hz", where)
    model_rate = field_float(desc, "model_rate_hz", where, 0.0, lo_open=True)
    if not math.isclose(model_rate * spec.decimation, loop, rel_tol=1e-9):
        raise ModelFileError(
            f"{where}: model.json field model_rate_hz is {model_rate!r}; with loop_rate_hz {loop!r} and "
            f"decimation {spec.decimation} it must be {loop / spec.decimation!r}"
        )
    field_pair(desc, "stroke_um", where)
    field_float(desc, "rate_limit_um_s", where, 0.0, lo_open=True)
    env = _get(desc, "envelope", where, "")
    field_pair(env, "position_um", where, strict=False, field="envelope.")
    field_float(env, "velocity_um_s", where, 0.0, field="envelope.")
    field_float(env, "acceleration_um_s2", where, 0.0, field="envelope.")
    norm = _get(desc, "normalisation", where, "")
    field_vector(norm, "in_mean", where, n_inputs, field="normalisation.")
    field_vector(norm, "in_std", where, n_inputs, positive=True, field="normalisation.")
    field_float(norm, "out_mean", where, field="normalisation.")
    field_float(norm, "out_std", where, 0.0, lo_open=True, field="normalisation.")
    meta = desc.get("meta", {})
    if not isinstance(meta, dict):
        raise ModelFileError(f"{where}: model.json field meta must be an object, got {type(meta).__name__}")
    if desc["maps"] == MAPS_VOLTAGE:
        field_pair(meta, "voltage_V", where, field="meta.")
    return _shapes_of(net_kind, n_inputs, hyper, where)


def load_model(path: str | os.PathLike, *, device: str = "cpu", expect: str | None = None) -> InverseModel:
    """Read and check a network model file; see the module docstring for what is checked.

    Parameters
    ----------
    path : path-like
    device : str
        Torch device of the returned network.
    expect : {MAPS_REFERENCE, MAPS_VOLTAGE} or None
        What the caller needs the model to map; a file that maps something
        else is refused with the command that uses it. None: any.
    """
    if expect is not None and expect not in COMMAND_FOR:
        raise ConfigError(f"expect must be one of {sorted(COMMAND_FOR)} or None, got {expect!r}")
    where = _where(path)
    desc, arrays = read_model_file(path, lambda d, w: _validate_network(d, w, expect))
    spec = _check_spec(desc, where)
    kind, n_inputs, hyper = _check_network(desc, where, spec)
    net = build_network(kind, n_inputs, **hyper)
    net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in arrays.items()})
    norm = desc["normalisation"]
    if not (arrays["in_std"] > 0).all() or not float(arrays["out_std"][0]) > 0:
        raise ModelFileError(
            f"{where}: weight in_std or out_std is not > 0; the normalisation must scale by a positive number"
        )
    if not np.allclose(arrays["in_std"], norm["in_std"], rtol=1e-6) or not np.allclose(
        arrays["in_mean"], norm["in_mean"], rtol=1e-6, atol=1e-12
    ):
        raise ModelFileError(f"{where}: model.json field normalisation does not match the in_mean/in_std weights")
    env = desc["envelope"]
    return InverseModel(
        network=net.to(device).eval(),
        spec=spec,
        loop_dt=1.0 / float(desc["loop_rate_hz"]),
        stroke_um=tuple(float(v) for v in desc["stroke_um"]),
        rate_limit_um_s=float(desc["rate_limit_um_s"]),
        envelope=Envelope(  # the file keeps the key position_um for the stroke (format unchanged)
            tuple(float(v) for v in env["position_um"]), float(env["velocity_um_s"]), float(env["acceleration_um_s2"])
        ),
        meta=desc.get("meta", {}),
    )


def _envelope_dict(envelope: Envelope) -> dict[str, object]:
    """The envelope as model.json stores it: the stroke under its file key ``position_um``."""
    return {
        "position_um": [float(v) for v in envelope.stroke_um],
        "velocity_um_s": float(envelope.velocity_um_s),
        "acceleration_um_s2": float(envelope.acceleration_um_s2),
    }
