"""Training an inverse network on closed-loop recordings.

Recordings (``reference`` and measured ``actual`` at the loop rate) become
model-rate sequences of feature vectors and targets; the network is fitted
with Adam on the squared error (the paper's Eq. 12) over sequence chunks,
with a validation split by trajectory, early stopping and the best
checkpoint kept.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import hashlib
import logging
import time
from collections.abc import Iterator, Sequence

import numpy as np
import torch
from tqdm.auto import tqdm

from piezotrack.errors import ConfigError, DataError, TrainingError
from piezotrack.learn.defaults import DEFAULT_EPOCHS, DEFAULT_LR, DEFAULT_PATIENCE, DEFAULT_SEQ_LEN, DEFAULT_THREADS
from piezotrack.learn.features import FeatureSpec, decimate, window_features
from piezotrack.learn.measured import describe_glitches, repair_glitches
from piezotrack.learn.networks import InverseNet, fit_linear, is_linear
from piezotrack.learn.prefilter import apply_fir, butterworth_zero_phase
from piezotrack.trajectory import Trajectory

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Optimiser settings.

    Parameters
    ----------
    epochs : int
        Upper bound on passes over the training chunks.
    batch_size : int
        Chunks per gradient step.
    lr : float
        Adam learning rate (decayed by cosine annealing to lr/20).
    seq_len : int
        Chunk length in model steps.
    burn_in : int
        Leading steps of each chunk left out of the loss (the state warms up).
    val_fraction : float
        Fraction of trajectories held out for validation (at least one).
    patience : int
        Epochs without validation improvement before stopping.
    average : float
        Decay of the exponential moving average of the weights, per gradient
        step (0: none). The averaged weights are the ones validated, kept
        and returned: they follow the optimiser's noisy walk with a memory of
        about ``1 / (1 - average)`` steps, which makes the result depend much
        less on the seed and on the epoch early stopping picks.
    seed : int
        Seeds the validation split, shuffling and dropout (from generators
        private to the call: the process's global torch and NumPy generators
        are left as they were).
    device : {"cpu", "cuda"}
    threads : int or None
        Torch intra-op threads for the duration of the training, restored
        afterwards; None takes :data:`DEFAULT_THREADS` (1): more threads
        stall when another process holds a core (see :data:`DEFAULT_THREADS`).

    Notes
    -----
    On the CPU, the same recordings, settings and seed give byte-identical
    weights on the same machine and thread count (the history's
    ``weights_sha256`` says which weights came out); on CUDA it is not
    promised (cuDNN's recurrent kernels may be nondeterministic).
    """

    epochs: int = DEFAULT_EPOCHS
    batch_size: int = 32
    lr: float = DEFAULT_LR
    seq_len: int = DEFAULT_SEQ_LEN
    burn_in: int = 20
    val_fraction: float = 0.2
    patience: int = DEFAULT_PATIENCE
    average: float = 0.99
    seed: int = 0
    device: str = "cpu"
    threads: int | None = None

    def validate(self) -> TrainConfig:
        """Return ``self`` if every field is usable, else raise :class:`ConfigError` naming it.

        >>> TrainConfig(epochs=0).validate()
        Traceback (most recent call last):
        ...
        piezotrack.errors.ConfigError: TrainConfig.epochs must be a whole number >= 1, got 0
        """

        def whole(name: str, low: int, optional: bool = False) -> None:
            value = getattr(self, name)
            if optional and value is None:
                return
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise ConfigError(f"TrainConfig.{name} must be a whole number >= {low}, got {value!r}")

        whole("epochs", 1)
        whole("batch_size", 1)
        whole("seq_len", 1)
        whole("burn_in", 0)
        whole("patience", 1)
        whole("seed", 0)
        whole("threads", 1, optional=True)
        lr = self.lr
        if isinstance(lr, bool) or not isinstance(lr, (int, float, np.floating)) or not (np.isfinite(lr) and lr > 0):
            raise ConfigError(f"TrainConfig.lr must be a finite number > 0 (e.g. 3e-3), got {lr!r}")
        avg = self.average
        if isinstance(avg, bool) or not isinstance(avg, (int, float, np.floating)) or not 0 <= avg < 1:
            raise ConfigError(f"TrainConfig.average must be a number in [0, 1) (e.g. 0.99; 0 for none), got {avg!r}")
        vf = self.val_fraction
        if isinstance(vf, bool) or not isinstance(vf, (int, float, np.floating)) or not (0 < vf < 1):
            raise ConfigError(f"TrainConfig.val_fraction must be a number between 0 and 1 (exclusive), got {vf!r}")
        if self.device not in ("cpu", "cuda"):
            raise ConfigError(f"TrainConfig.device must be 'cpu' or 'cuda', got {self.device!r}")
        return self


@contextlib.contextmanager
def scoped_torch(threads: int, seed: int, device: torch.device) -> Iterator[None]:
    """Torch's thread count and global random state set for a block, then restored.

    Inside the block torch runs on ``threads`` intra-op threads and its
    global generator (which dropout draws from) is seeded with ``seed``; on
    leaving, by return or exception, the previous thread count and generator
    state (CPU, and the CUDA device's when ``device`` is CUDA) are back, so a
    library call leaves the process as it found it. Inter-op threads are
    left alone: torch fixes their number at the first parallel work of the
    process, and the training loop runs no inter-op parallel work.
    """
    before = torch.get_num_threads()
    devices = [device.index or 0] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        if threads != before:
            torch.set_num_threads(threads)
        try:
            yield
        finally:
            if torch.get_num_threads() != before:
                torch.set_num_threads(before)


def weights_digest(net: torch.nn.Module) -> str:
    """SHA-256 hex digest of a network's state (names, dtypes, shapes and bytes, sorted by name).

    Two networks with the same digest have byte-identical weights and
    normalisation buffers; training records it as ``history["weights_sha256"]``.
    """
    h = hashlib.sha256()
    for name, tensor in sorted(net.state_dict().items()):
        a = np.ascontiguousarray(tensor.detach().cpu().numpy())
        h.update(name.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def resolve_device(name: str) -> torch.device:
    """``cpu`` or ``cuda``; asking for CUDA where there is none is an error."""
    if name == "cpu":
        return torch.device("cpu")
    if name == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(
                "device='cuda' was asked for but no CUDA device is available; use device='cpu'",
                suggest={"device": "cpu"},
            )
        return torch.device("cuda")
    raise ConfigError(f"device must be 'cpu' or 'cuda', got {name!r}")


def model_rate_input(y: np.ndarray, loop_dt: float, spec: FeatureSpec, filter_hz: float | None) -> np.ndarray:
    """Measured loop-rate positions → the model-rate positions the network sees.

    The input is low-passed, then decimated: by the spec's FIR input filter
    when it has one (:func:`piezotrack.learn.prefilter.apply_fir`, the same
    taps a compensator applies to the desired trajectory), else (Open-LSTM,
    old model files) by :func:`low_pass` at ``filter_hz``.
    """
    if spec.input_filter:
        return decimate(apply_fir(y, spec.input_filter), spec.decimation)
    return decimate(low_pass(y, loop_dt, filter_hz), spec.decimation)


def low_pass(y: np.ndarray, dt: float, filter_hz: float | None) -> np.ndarray:
    """Zero-phase Butterworth low-pass (order 2, corner ``filter_hz``) of a measured signal; ``None``: unchanged.

    What Open-LSTM and model files made before the FIR input filter use
    (:func:`piezotrack.learn.prefilter.butterworth_zero_phase`).
    """
    y = np.asarray(y, dtype=float)
    return butterworth_zero_phase(y, dt, filter_hz) if filter_hz else y


def training_pairs(
    recordings: Sequence[Trajectory],
    spec: FeatureSpec,
    filter_hz: float | None,
    *,
    target_signal: str = "reference",
    leave_out: Sequence[np.ndarray] | None = None,
):
    """Feature sequences and targets, one pair per recording.

    ``target_signal`` is what the network learns from the measured ``actual``:
    the closed loop's ``reference`` (Closed-LSTM, in ``spec.target``'s form) or an
    open loop's ``voltage`` (Open-LSTM, predicted directly).

    ``leave_out`` (one bool array of loop-rate samples per recording, True for
    a sample the model must not learn from, e.g. a saturated loop's) makes
    the target NaN at every model step whose decimation window holds such a
    sample: the features stay (the network's window and state still see the
    motion), the loss and the least-squares fits skip those steps.

    Returns
    -------
    list of (ndarray (T, n_inputs), ndarray (T,))
    """
    if not recordings:
        raise DataError("no recordings to train on")
    dt = recordings[0].dt
    pairs = []
    for rec in recordings:
        if not np.isclose(rec.dt, dt, rtol=1e-6):
            raise DataError(
                f"recording {rec.name} is sampled at {rec.rate_hz:g} Hz, the first at {1 / dt:g} Hz; "
                "all recordings must share one rate"
            )
        for name in (target_signal, "actual"):
            if not np.isfinite(rec[name]).all():
                raise DataError(f"recording {rec.name}: {name} contains NaN or inf")
        if target_signal == "reference":
            check_same_unit(rec)
        min_len = (spec.past + spec.future + 4) * spec.decimation
        if rec.n < min_len:
            raise DataError(f"recording {rec.name} has {rec.n} samples; at least {min_len} are needed")
        actual, glitches = repair_glitches(rec["actual"])
        if glitches.size:
            log.warning(
                "recording %s: measured position has %s; each replaced by its running median for training",
                rec.name or "(unnamed)",
                describe_glitches(rec["actual"], glitches, dt),
            )
        y_m = model_rate_input(actual, dt, spec, filter_hz)
        r_m = decimate(rec[target_signal], spec.decimation)
        x = window_features(y_m, spec, dt * spec.decimation)
        target = r_m - y_m if spec.target == "correction" and target_signal == "reference" else r_m
        target = target.astype(np.float32)
        if leave_out is not None and np.any(leave_out[len(pairs)]):
            target[_model_steps_touched(np.asarray(leave_out[len(pairs)], bool), spec.decimation)] = np.nan
        pairs.append((x.astype(np.float32), target))
    return pairs


def _model_steps_touched(mask: np.ndarray, decimation: int) -> np.ndarray:
    """Model steps j (sample j·D) whose window of loop samples jD − D + 1 … jD + D − 1 holds a True."""
    n_steps = (mask.size + decimation - 1) // decimation
    if decimation == 1:
        return mask.copy()
    near = np.convolve(mask.astype(float), np.ones(2 * decimation - 1), mode="same") > 0
    return near[::decimation][:n_steps]


def mean_square(d: torch.Tensor) -> torch.Tensor:
    """The mean of ``d²`` over its finite entries (NaN marks a target left out; see :func:`training_pairs`)."""
    bad = torch.isnan(d)
    if not bool(bad.any()):
        return torch.mean(d**2)
    keep = ~bad
    return torch.sum(torch.where(keep, d, torch.zeros_like(d)) ** 2) / keep.sum().clamp(min=1)


#: Smallest reference span that is a motion, µm (below it the data are at rest or not in µm).
MIN_SPAN_UM = 1e-3
#: Largest ratio of the measured to the reference span (either way) that a closed loop can give
#: (10: a loop attenuates a reference at three to five times its bandwidth by 3-5x; a unit error is 1000x).
MAX_SPAN_RATIO = 10.0


def check_same_unit(rec: Trajectory) -> None:
    """Refuse a closed-loop recording whose reference and measurement cannot be in the same unit.

    In a stable closed loop the measured position follows the reference, so
    their spans agree within :data:`MAX_SPAN_RATIO`; a ratio near 1000 is a
    position in nm labelled µm, near 1e-3 one in mm.
    """
    ref_span = float(np.ptp(rec["reference"]))
    act_span = float(np.ptp(rec["actual"]))
    name = rec.name or "(unnamed)"
    if ref_span < MIN_SPAN_UM:
        raise DataError(
            f"recording {name}: the reference spans {ref_span:.3g} µm, so it does not move; training needs a "
            f"reference that moves over the stroke (positions in µm; declare the file's units if they are m or mm)"
        )
    ratio = act_span / ref_span
    if not 1 / MAX_SPAN_RATIO <= ratio <= MAX_SPAN_RATIO:
        raise DataError(
            f"recording {name}: the measured position spans {act_span:.4g} µm but the reference {ref_span:.4g} µm "
            f"(ratio {ratio:.3g}); in a closed loop the measurement follows the reference, so both must be in the "
            "same unit (µm): declare each column's unit when reading the file"
        )


def _chunks(pairs, seq_len: int, rng: np.random.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Non-overlapping chunks of ``seq_len`` steps from every pair, stacked.

    Without ``rng`` the chunks start at 0, ``seq_len``, ... (validation,
    normalisation). With it, a pair of two or more chunk lengths gives one
    chunk fewer, all shifted by a random offset of up to one chunk length,
    so that each epoch cuts the recordings at other places with the same
    number of chunks (the number of gradient steps per epoch is fixed).
    A pair shorter than ``seq_len`` gives one chunk, and every chunk is
    then cut to the shortest pair's length.
    """
    xs, ys = [], []
    for x, y in pairs:
        n_steps = x.shape[0]
        length = min(seq_len, n_steps)
        count = n_steps // length
        offset = 0
        if rng is not None and count >= 2:
            count -= 1
            offset = int(rng.integers(0, n_steps - count * length + 1))
        for s in range(offset, offset + count * length, length):
            xs.append(x[s : s + length])
            ys.append(y[s : s + length])
    length = min(len(y) for y in ys)
    return (torch.from_numpy(np.stack([x[:length] for x in xs])), torch.from_numpy(np.stack([y[:length] for y in ys])))


def _epoch_chunk_count(pairs, seq_len: int) -> int:
    """How many chunks :func:`_chunks` gives with an ``rng`` (the same every epoch)."""
    counts = (x.shape[0] // min(seq_len, x.shape[0]) for x, _ in pairs)
    return sum(c - 1 if c >= 2 else c for c in counts)


def split_by_trajectory(
    n: int, fraction: float, rng: np.random.Generator, demand: Sequence[float] | None = None, keep: Sequence[int] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Indices of training and validation trajectories (at least one each when n >= 2).

    With ``demand`` (one number per trajectory, e.g. how fast it moves) the
    split is stratified: the trajectories, ordered by demand, are cut into
    as many consecutive groups as there are validation trajectories and one
    of each group, chosen by ``rng``, is held out. Slow and fast motion are
    then both validated and both trained on, whatever the seed; a plain
    random split may hold out most of the few fastest trajectories.

    ``keep`` (with ``demand``): trajectories never held out unless a group
    has nothing else, e.g. those that alone reach an extreme of the data
    (:func:`extreme_pairs`).
    """
    n_val = 0 if n < 2 else max(1, int(round(fraction * n)))
    if demand is None or n_val == 0:
        order = rng.permutation(n)
        return np.sort(order[n_val:]), np.sort(order[:n_val])
    ranked = np.argsort(np.asarray(demand, dtype=float), kind="stable")
    kept = {int(i) for i in keep}
    val = []
    for group in np.array_split(ranked, n_val):
        members = [int(i) for i in group if int(i) not in kept] or [int(i) for i in group]
        val.append(members[rng.integers(0, len(members))])
    val = np.sort(val)
    return np.setdiff1d(np.arange(n), val), val


def extreme_pairs(pairs) -> list[int]:
    """Indices of the (features, target) pairs that reach the data's extremes: for every feature
    column and the target, the pair with the highest maximum and the one with the lowest minimum.

    The model's envelope covers every recording, so these must be trained on: held out, the one
    recording at the corner of what was asked (the largest amplitude at the highest frequency,
    say) would be claimed as covered but never learned (a fast model held out such a
    25,500 µm/s recording and erred 0.40 µm on it, against 0.04 µm when it trained on it).

    >>> a = (np.array([[0.0], [1.0]]), np.array([0.0, 1.0]))
    >>> b = (np.array([[-3.0], [0.5]]), np.array([0.2, 0.3]))
    >>> extreme_pairs([a, b, a])
    [0, 1]
    """
    highs = np.array([np.r_[np.max(x, axis=0), np.nanmax(y)] for x, y in pairs], dtype=float)
    lows = np.array([np.r_[np.min(x, axis=0), np.nanmin(y)] for x, y in pairs], dtype=float)
    return sorted({int(i) for i in np.argmax(highs, axis=0)} | {int(i) for i in np.argmin(lows, axis=0)})


def demand_of(pair) -> float:
    """How hard a (features, target) pair is to fit: the standard deviation of its target.

    The correction yr − y a closed loop needs grows with the speed of the
    motion, and a reference target with its amplitude, so this ranks
    recordings from slow or small to fast or large.
    """
    return float(np.nanstd(pair[1]))


#: Most time blocks one long recording is cut into for its validation split.
MAX_BLOCKS = 10


#: A reference is step-like when its largest sample-to-sample change exceeds this many times the rms
#: of its changes (a sine gives sqrt(2), a smooth random trajectory 2-4, a square wave of N steps in n
#: samples sqrt(n / N): 10 for a step every 100 samples).
STEP_LIKE_RATIO = 5.0


def recording_kind(reference: np.ndarray) -> str:
    """``"steps"`` for a reference that jumps (square waves, steps), else ``"smooth"``.

    Validation must never hold out the only recording of its kind: a model
    validated on a sweep it never trained on, having seen square waves alone,
    says nothing of how it does on either.

    >>> recording_kind(np.repeat([0.0, 1.0, 0.0, 1.0], 100))
    'steps'
    >>> recording_kind(np.sin(np.linspace(0, 20, 400)))
    'smooth'
    """
    d = np.diff(np.asarray(reference, dtype=float))
    rms = float(np.sqrt(np.mean(d**2))) if d.size else 0.0
    return "steps" if rms > 0 and float(np.max(np.abs(d))) > STEP_LIKE_RATIO * rms else "smooth"


def _alone_in_kind(kinds: Sequence[str]) -> list[str]:
    """The kinds that only one recording has, when the recordings are of more than one kind."""
    counts = {k: list(kinds).count(k) for k in kinds}
    return sorted(k for k, c in counts.items() if c == 1) if len(counts) > 1 else []


def _blocks_of(n_steps: int, seq_len: int) -> np.ndarray | None:
    """Bounds of the contiguous validation blocks of one recording (None if it is too short for three)."""
    n_blocks = min(MAX_BLOCKS, n_steps // seq_len)
    return np.linspace(0, n_steps, n_blocks + 1).astype(int) if n_blocks >= 3 else None


def _split_blocks_of_each(pairs, fraction: float, seq_len: int, rng: np.random.Generator, kinds: Sequence[str]):
    """Hold out time blocks of every recording long enough, so every kind is both trained on and validated."""
    train, val, segments, held = [], [], [], []
    for i, (x, y) in enumerate(pairs):
        bounds = _blocks_of(x.shape[0], seq_len)
        if bounds is None:
            train.append((x, y))
            continue
        n_blocks = bounds.size - 1
        val_blocks = np.sort(rng.permutation(n_blocks)[: max(1, int(round(fraction * n_blocks)))])
        for b in range(n_blocks):
            part = (x[bounds[b] : bounds[b + 1]], y[bounds[b] : bounds[b + 1]])
            if b in val_blocks:
                val.append(part)
                segments.append([i, int(bounds[b]), int(bounds[b + 1])])
            else:
                train.append(part)
        held.append(i)
    return train, val, segments, held


def split_for_validation(
    pairs, fraction: float, seq_len: int, rng: np.random.Generator, kinds: Sequence[str] | None = None
):
    """Training and validation pairs: by trajectory, or by time blocks.

    With two or more recordings whole recordings are held out, stratified by
    :func:`demand_of` (see :func:`split_by_trajectory`), never one that alone reaches an extreme of
    the data (:func:`extreme_pairs`) unless its group has no other. When ``kinds`` (one per pair,
    :func:`recording_kind`) shows a kind that only one recording has, no whole recording is held out:
    a ``fraction`` of the time blocks of every recording is, so each kind is trained on and
    validated. A single recording is cut into contiguous
    time blocks of at least ``seq_len`` model steps (at most
    :data:`MAX_BLOCKS`) and a ``fraction`` of the blocks, chosen by ``rng``,
    is held out; never random samples, which would leak neighbours.

    Returns
    -------
    train, val : list of (features, target)
    split : dict
        What was held out, for the training history; ``val_segments`` lists
        ``[pair, first model step, end model step]`` of every held-out part.

    Raises
    ------
    DataError
        A single recording too short for at least three blocks.
    """
    if len(pairs) >= 2:
        alone = _alone_in_kind(kinds) if kinds is not None else []
        if alone:
            train, val, segments, held = _split_blocks_of_each(pairs, fraction, seq_len, rng, kinds)
            if val:
                return (
                    train,
                    val,
                    {
                        "by": "time blocks of each recording",
                        "kinds": list(kinds),
                        "alone_in_kind": alone,
                        "train_trajectories": list(range(len(pairs))),
                        "val_trajectories": held,
                        "val_segments": segments,
                    },
                )
        train_idx, val_idx = split_by_trajectory(
            len(pairs), fraction, rng, [demand_of(p) for p in pairs], keep=extreme_pairs(pairs)
        )
        return (
            [pairs[i] for i in train_idx],
            [pairs[i] for i in val_idx],
            {
                "by": "trajectory",
                "train_trajectories": train_idx.tolist(),
                "val_trajectories": val_idx.tolist(),
                "val_segments": [[int(i), 0, int(pairs[i][0].shape[0])] for i in val_idx],
            },
        )
    ((x, y),) = pairs
    n_blocks = min(MAX_BLOCKS, x.shape[0] // seq_len)
    if n_blocks < 3:
        raise DataError(
            f"one recording of {x.shape[0]} model steps is too short to hold out validation data: it needs at "
            f"least {3 * seq_len} model steps (three blocks of the {seq_len}-step training chunks); record a longer "
            "trajectory, give a second recording, or shorten the chunks"
        )
    bounds = np.linspace(0, x.shape[0], n_blocks + 1).astype(int)
    n_val = max(1, int(round(fraction * n_blocks)))
    val_blocks = np.sort(rng.permutation(n_blocks)[:n_val])
    train, val = [], []
    for b in range(n_blocks):
        part = (x[bounds[b] : bounds[b + 1]], y[bounds[b] : bounds[b + 1]])
        (val if b in val_blocks else train).append(part)
    return (
        train,
        val,
        {
            "by": "time block",
            "blocks": n_blocks,
            "val_blocks": val_blocks.tolist(),
            "block_bounds_model_steps": bounds.tolist(),
            "train_trajectories": [0],
            "val_trajectories": [0],
            "val_segments": [[0, int(bounds[b]), int(bounds[b + 1])] for b in val_blocks],
        },
    )


#: Training has diverged when a loss exceeds this many times the untrained
#: network's validation loss (floored at 1, the loss of predicting the mean,
#: since losses are scaled by the target's standard deviation).
DIVERGENCE_FACTOR = 1e3


def _diverged(loss: float, reference: float) -> bool:
    return not np.isfinite(loss) or loss > DIVERGENCE_FACTOR * max(reference, 1.0)


def _divergence_error(what: str, loss: float, epoch: int, reference: float, lr: float) -> TrainingError:
    cause = (
        "became NaN or inf"
        if not np.isfinite(loss)
        else (
            f"reached {loss:.3g}, more than {DIVERGENCE_FACTOR:g} x the untrained network's {max(reference, 1.0):.3g}"
        )
    )
    return TrainingError(
        f"training diverged in epoch {epoch}: the {what} loss {cause}; no model is kept. "
        f"Lower the learning rate (TrainConfig lr = {lr:g} now), e.g. to lr={min(lr / 10, TrainConfig.lr):g}",
        epoch=epoch,
        loss=float(loss),
        suggest={"lr": f"{min(lr / 10, TrainConfig.lr):g}"},
    )


def train_network(
    net: InverseNet, pairs, config: TrainConfig, *, progress: bool = True, kinds: Sequence[str] | None = None
) -> dict:
    """Fit ``net`` in place on (features, target) pairs; returns the history.

    ``kinds`` (one per pair, :func:`recording_kind`) steers the validation
    split (:func:`split_for_validation`). The linear inverse
    (:func:`~piezotrack.learn.networks.is_linear`) is fitted by least squares
    on the same training split, in one "epoch".

    The normalisation buffers are set from the training split. The weights
    of the epoch with the lowest validation loss are restored at the end.

    Raises
    ------
    ConfigError
        If ``config`` has an unusable field (:meth:`TrainConfig.validate`).
    TrainingError
        If training diverges: a batch, training or validation loss is NaN or
        inf, or exceeds :data:`DIVERGENCE_FACTOR` times the untrained
        network's validation loss (at least 1). ``net`` is then unusable.

    Notes
    -----
    Torch's thread count and global random state are set only for the
    duration of the call (:func:`scoped_torch`) and restored afterwards. The
    history's ``weights_sha256`` (:func:`weights_digest`) identifies the
    weights that came out: on the CPU the same pairs, config and initial
    weights give the same digest on the same machine and thread count.
    """
    config.validate()
    device = resolve_device(config.device)
    with scoped_torch(config.threads or DEFAULT_THREADS, config.seed, device):
        fit = _fit_linear if is_linear(net) else _train
        history = fit(net, pairs, config, device, progress=progress, kinds=kinds)
    history["weights_sha256"] = weights_digest(net)
    return history


def _split_and_normalise(net: InverseNet, pairs, config: TrainConfig, kinds: Sequence[str] | None):
    """The validation split, the stacked chunks of both parts and ``net``'s normalisation from the training part.

    Returns the generator (seeded with ``config.seed``, its first draws spent on the split), the training
    pairs, the split's description, (xt, yt), (xv, yv) and the burn-in steps left out of every loss.
    """
    rng = np.random.default_rng(config.seed)
    train_pairs, val_pairs, split = split_for_validation(pairs, config.val_fraction, config.seq_len, rng, kinds)
    xt, yt = _chunks(train_pairs, config.seq_len)
    xv, yv = _chunks(val_pairs, config.seq_len)
    burn = min(config.burn_in, xt.shape[1] // 2)
    net.set_normalisation(xt, yt[:, burn:])
    return rng, train_pairs, split, (xt, yt), (xv, yv), burn


def _fit_linear(
    net: InverseNet, pairs, config: TrainConfig, device: torch.device, *, progress: bool, kinds: Sequence[str] | None
) -> dict:
    """:func:`train_network` for the linear inverse: least squares on the training split."""
    _, train_pairs, split, (xt, yt), (xv, yv), burn = _split_and_normalise(net, pairs, config, kinds)
    scale = net.out_std.detach()

    def loss_of(x, y):
        with torch.no_grad():
            out, _ = net(x)
            return float(mean_square((out[:, burn:] - y[:, burn:]) / scale))

    (lin,) = net.mlp
    with torch.no_grad():  # untrained: the training targets' mean
        lin.weight.zero_()
        lin.bias.zero_()
    initial = loss_of(xv, yv)
    start = time.perf_counter()
    fit_linear(net, xt[:, burn:], yt[:, burn:])
    train_loss, val = loss_of(xt, yt), loss_of(xv, yv)
    for what, value in (("training", train_loss), ("validation", val)):
        if not np.isfinite(value):
            raise _divergence_error(what, value, 1, initial, config.lr)
    net.eval()
    return {
        "train_loss": [train_loss],
        "val_loss": [val],
        "epoch_s": [time.perf_counter() - start],
        **split,
        "chunks": int(_epoch_chunk_count(train_pairs, config.seq_len)),
        "fit": "least squares",
        "initial_val_loss": initial,
        "best_epoch": 1,
        "best_val_loss": val,
        "output_std_um": float(scale),
    }


def _train(
    net: InverseNet,
    pairs,
    config: TrainConfig,
    device: torch.device,
    *,
    progress: bool,
    kinds: Sequence[str] | None = None,
) -> dict:
    """The body of :func:`train_network`, run inside :func:`scoped_torch`."""
    rng, train_pairs, split, (xt, yt), (xv, yv), burn = _split_and_normalise(net, pairs, config, kinds)
    if hasattr(net, "fit_skip"):
        net.fit_skip(xt[:, burn:], yt[:, burn:])
    net.to(device)
    xv, yv = xv.to(device), yv.to(device)
    scale = net.out_std.detach()
    params = [p for p in net.parameters() if p.requires_grad]
    optimiser = torch.optim.Adam(params, lr=config.lr)
    n_chunks = _epoch_chunk_count(train_pairs, config.seq_len)
    steps_per_epoch = max(1, int(np.ceil(n_chunks / config.batch_size)))
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimiser, T_max=config.epochs * steps_per_epoch, eta_min=config.lr / 20
    )
    average = WeightAverage(params, config.average)

    def loss_of(x, y):
        out, _ = net(x)
        return mean_square((out[:, burn:] - y[:, burn:]) / scale)

    history = {"train_loss": [], "val_loss": [], "epoch_s": [], **split, "chunks": int(n_chunks)}
    best, best_state, stale = np.inf, None, 0
    net.eval()
    with torch.no_grad():
        initial = float(loss_of(xv, yv))
    history["initial_val_loss"] = initial
    if not np.isfinite(initial):
        raise TrainingError(
            f"the untrained network's validation loss is {initial}: the data or the normalisation "
            "contain NaN or inf, or the targets do not vary; check the recordings",
            epoch=0,
            loss=initial,
        )
    bar = tqdm(range(config.epochs), desc="training", unit="epoch", disable=not progress, leave=True)
    for epoch in bar:
        start = time.perf_counter()
        net.train()
        xt, yt = (t.to(device) for t in _chunks(train_pairs, config.seq_len, rng))
        perm = torch.from_numpy(rng.permutation(xt.shape[0])).to(device)
        total = 0.0
        for b in range(steps_per_epoch):
            idx = perm[b * config.batch_size : (b + 1) * config.batch_size]
            optimiser.zero_grad(set_to_none=True)
            loss = loss_of(xt[idx], yt[idx])
            if not torch.isfinite(loss):
                bar.close()
                raise _divergence_error("batch", float(loss), epoch + 1, initial, config.lr)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            optimiser.step()
            schedule.step()
            average.update()
            total += float(loss.detach()) * len(idx)
        net.eval()
        with torch.no_grad(), average.applied():
            val = float(loss_of(xv, yv))
            improved = val < best
            if improved:  # the averaged weights, which are the ones validated
                best_state = copy.deepcopy(net.state_dict())
        train_loss = total / xt.shape[0]
        for what, value in (("training", train_loss), ("validation", val)):
            if _diverged(value, initial):
                bar.close()
                raise _divergence_error(what, value, epoch + 1, initial, config.lr)
        history["train_loss"].append(train_loss)
        history["val_loss"].append(val)
        history["epoch_s"].append(time.perf_counter() - start)
        # rms error of the output in µm: sqrt of the MSE of the normalised target times its std, exactly
        bar.set_postfix_str(
            f"rms error train {np.sqrt(train_loss) * float(scale):.4f} µm, val {np.sqrt(val) * float(scale):.4f} µm"
        )
        log.info("epoch %d: train %.3e val %.3e", epoch + 1, train_loss, val)
        if improved:
            best, stale = val, 0
        else:
            stale += 1
            if stale >= config.patience:
                log.info("early stop after epoch %d", epoch + 1)
                break
    bar.close()
    if best_state is not None:
        net.load_state_dict(best_state)
    net.eval()
    history["best_epoch"] = int(np.argmin(history["val_loss"])) + 1
    history["best_val_loss"] = float(best)
    history["output_std_um"] = float(scale)
    return history


class WeightAverage:
    """Exponential moving average of parameters, updated after each optimiser step.

    ``decay`` d gives the average a memory of about 1 / (1 - d) steps; the
    first steps use the smaller decay (1 + n) / (10 + n) so the average is
    not anchored to the random initial weights. d = 0 keeps no average
    (:meth:`applied` then leaves the weights as they are).
    """

    def __init__(self, params: Sequence[torch.nn.Parameter], decay: float) -> None:
        self.params = list(params)
        self.decay = float(decay)
        self.updates = 0
        self.shadow = [p.detach().clone() for p in self.params] if self.decay > 0 else []

    def update(self) -> None:
        if not self.shadow:
            return
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        with torch.no_grad():
            for s, p in zip(self.shadow, self.params, strict=True):
                s.mul_(d).add_(p.detach(), alpha=1 - d)

    @contextlib.contextmanager
    def applied(self) -> Iterator[None]:
        """The averaged weights in the parameters for a block; the optimiser's weights back afterwards."""
        if not self.shadow:
            yield
            return
        with torch.no_grad():
            live = [p.detach().clone() for p in self.params]
            for p, s in zip(self.params, self.shadow, strict=True):
                p.copy_(s)
        try:
            yield
        finally:
            with torch.no_grad():
                for p, v in zip(self.params, live, strict=True):
                    p.copy_(v)


#: History entries that differ between identical trainings (wall times), kept out of model files.
RUN_DEPENDENT_HISTORY = ("epoch_s",)


def training_meta(
    method: str,
    train: TrainConfig,
    input_filter_hz: float | None,
    recordings: Sequence[Trajectory],
    history: dict,
    **extra,
) -> dict:
    """The ``meta`` a trained model carries: method, settings, data size, history.

    The history's per-epoch wall times (``epoch_s``) are left out: they vary
    from run to run, and without them two trainings with the same data,
    settings and seed give model files with the same digest (``sha256``).
    They stay in the estimator's ``history_``.
    """
    from piezotrack import __version__

    history = {k: v for k, v in history.items() if k not in RUN_DEPENDENT_HISTORY}

    return {
        "method": method,
        **extra,
        "package_version": __version__,
        "train": dataclasses.asdict(train),
        "input_filter_hz": input_filter_hz,
        "recordings": len(recordings),
        "recorded_seconds": float(sum(r.duration for r in recordings)),
        "history": history,
    }
