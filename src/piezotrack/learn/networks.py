"""The inverse-model networks: LSTM, GRU and NARX, chosen by name.

All share one interface: ``forward(x, state)`` over a sequence and
``step(x, state)`` for one sample, with raw (unnormalised) features in and
the raw prediction (µm) out. The normalisation is a set of buffers inside
the module, so it travels with the weights, the ONNX graph and generated C.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch
from torch import nn

from piezotrack.errors import ConfigError, DataError


class InverseNet(nn.Module):
    """Base: normalisation buffers and the shared interface.

    Buffers ``in_mean``, ``in_std`` (n_inputs,), ``out_mean``, ``out_std`` (1,).
    """

    kind = ""

    def __init__(self, n_inputs: int) -> None:
        super().__init__()
        self.n_inputs = n_inputs
        self.register_buffer("in_mean", torch.zeros(n_inputs))
        self.register_buffer("in_std", torch.ones(n_inputs))
        self.register_buffer("out_mean", torch.zeros(1))
        self.register_buffer("out_std", torch.ones(1))

    def set_normalisation(self, x: torch.Tensor, y: torch.Tensor) -> None:
        """Set the buffers from training inputs (..., n_inputs) and targets (...).

        Means and (sample) standard deviations are computed in float64 by
        NumPy's pairwise summation, whose order does not depend on torch's
        thread count, then rounded to the buffers' dtype.
        """
        flat = _float64(x).reshape(-1, self.n_inputs)
        target = _float64(y).reshape(-1)
        if np.isnan(target).any():  # targets left out (NaN): the statistics of the rest
            target = target[~np.isnan(target)]
        in_std = flat.std(0, ddof=1)
        in_std = np.maximum(in_std, 1e-6 * max(float(in_std.max()), 1e-12))
        self.in_mean.copy_(torch.from_numpy(flat.mean(0)))
        self.in_std.copy_(torch.from_numpy(in_std))
        self.out_mean.fill_(float(target.mean()))
        self.out_std.fill_(max(float(target.std(ddof=1)), 1e-9))

    def initial_state(self, batch: int = 1) -> tuple[torch.Tensor, ...]:
        return ()

    def core(self, z: torch.Tensor, state: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, tuple]:
        raise NotImplementedError

    def forward(self, x: torch.Tensor, state: tuple[torch.Tensor, ...] | None = None):
        """x: (B, T, n_inputs) raw features -> ((B, T) prediction in µm, new state)."""
        if state is None:
            state = self.initial_state(x.shape[0])
        z = (x - self.in_mean) / self.in_std
        out, state = self.core(z, state)
        return out.squeeze(-1) * self.out_std + self.out_mean, state

    def step(self, x: torch.Tensor, state: tuple[torch.Tensor, ...]):
        """One sample: x (B, n_inputs) -> ((B,) prediction, new state)."""
        out, state = self.forward(x.unsqueeze(1), state)
        return out[:, 0], state


class RecurrentInverse(InverseNet):
    """Two recurrent layers with dropout and a fully connected output (the paper's Fig. 12).

    With ``skip=True`` a linear path from the normalised input is added to the
    output (``head(rnn(z)) + skip(z)``); :meth:`fit_skip` sets it by least
    squares before training, so the recurrent layers learn only the
    nonlinear, history-dependent residual.
    """

    cell: type[nn.Module] = nn.LSTM

    def __init__(
        self, n_inputs: int, hidden: int = 64, layers: int = 2, dropout: float = 0.2, skip: bool = False
    ) -> None:
        super().__init__(n_inputs)
        self.hidden, self.layers = hidden, layers
        self.rnn = self.cell(
            n_inputs, hidden, num_layers=layers, batch_first=True, dropout=dropout if layers > 1 else 0.0
        )
        self.drop = nn.Dropout(dropout)
        self.head = nn.Linear(hidden, 1)
        self.skip = nn.Linear(n_inputs, 1) if skip else None

    def core(self, z, state):
        out, state = self.rnn(z, state if len(state) > 1 else state[0])
        if not isinstance(state, tuple):
            state = (state,)
        y = self.head(self.drop(out))
        if self.skip is not None:
            y = y + self.skip(z)
        return y, state

    @torch.no_grad()
    def fit_skip(self, x: torch.Tensor, y: torch.Tensor) -> None:
        """Least-squares fit of the skip path to raw inputs x (..., F) and targets y (...).

        Deterministic: the normal equations are accumulated in float64 over
        fixed blocks of rows in a fixed order (:func:`least_squares`), so the
        same data give the same bytes whatever torch's or the BLAS's thread
        count. Afterwards the output head is zeroed, so the untrained
        network's prediction is the linear fit.
        """
        if self.skip is None:
            return
        coef = normalised_least_squares(self, x, y)
        dtype = self.skip.weight.dtype
        self.skip.weight.copy_(torch.from_numpy(coef[:-1].reshape(1, -1)).to(dtype))
        self.skip.bias.copy_(torch.from_numpy(coef[-1:]).to(dtype))
        self.head.weight.zero_()
        self.head.bias.zero_()


#: Rows per block of :func:`least_squares`' normal equations.
LSTSQ_BLOCK_ROWS = 4096


def normalised_least_squares(net: InverseNet, x: torch.Tensor, y: torch.Tensor) -> np.ndarray:
    """Coefficients (F + 1,: weights, then bias) of the least-squares map from ``net``'s normalised
    inputs to its normalised targets, for raw inputs x (..., F) and targets y (...).

    The rows are fed to :func:`least_squares` in fixed blocks and order, so the
    result does not depend on any thread count; rows whose target is NaN (left
    out, see :func:`piezotrack.learn.training.training_pairs`) are skipped.
    """
    mean, std = _float64(net.in_mean), _float64(net.in_std)
    out_mean, out_std = float(net.out_mean), float(net.out_std)
    flat_x = x.detach().cpu().reshape(-1, net.n_inputs).numpy()
    flat_y = y.detach().cpu().reshape(-1).numpy()

    def blocks():
        for start in range(0, flat_x.shape[0], LSTSQ_BLOCK_ROWS):
            z = (flat_x[start : start + LSTSQ_BLOCK_ROWS].astype(np.float64) - mean) / std
            t = (flat_y[start : start + LSTSQ_BLOCK_ROWS].astype(np.float64) - out_mean) / out_std
            a = np.concatenate([z, np.ones((z.shape[0], 1))], axis=1)
            keep = ~np.isnan(t)
            yield (a, t) if keep.all() else (a[keep], t[keep])

    return least_squares(blocks())


def least_squares(blocks: Iterable[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Minimum-norm least-squares solution of ``a @ coef ≈ t``, bit-reproducible.

    The rows of ``a`` and ``t`` come in blocks (at most
    :data:`LSTSQ_BLOCK_ROWS` rows each is a good size); the Gram matrix
    ``aᵀa`` and ``aᵀt`` are summed in float64 block by block in the given
    order with ``np.einsum`` without BLAS, and the small (F, F) system is
    solved by LAPACK's SVD least squares, so the result does not depend on
    torch's or the BLAS's thread count. Normal equations square the
    condition number; for normalised features (unit variance) float64 keeps
    ample precision.

    Parameters
    ----------
    blocks : iterable of (ndarray (N_i, F), ndarray (N_i,))

    Returns
    -------
    ndarray of shape (F,), float64

    Examples
    --------
    >>> a = np.stack([np.arange(5.0), np.ones(5)], axis=1)
    >>> least_squares([(a[:2], 2 * a[:2, 0] + 1), (a[2:], 2 * a[2:, 0] + 1)]).round(12).tolist()
    [2.0, 1.0]
    """
    gram: np.ndarray | None = None
    rhs: np.ndarray | None = None
    for a, t in blocks:
        a = np.asarray(a, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        g = np.einsum("ni,nj->ij", a, a, optimize=False)
        r = np.einsum("ni,n->i", a, t, optimize=False)
        gram, rhs = (g, r) if gram is None else (gram + g, rhs + r)
    if gram is None:
        raise DataError("least_squares needs at least one block of rows, got none")
    return np.linalg.lstsq(gram, rhs, rcond=None)[0]


def _float64(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float64)


class LSTMInverse(RecurrentInverse):
    kind = "lstm"
    cell = nn.LSTM

    def initial_state(self, batch: int = 1):
        zeros = torch.zeros(self.layers, batch, self.hidden, device=self.in_mean.device, dtype=self.in_mean.dtype)
        return (zeros, zeros.clone())


class GRUInverse(RecurrentInverse):
    kind = "gru"
    cell = nn.GRU

    def initial_state(self, batch: int = 1):
        return (torch.zeros(self.layers, batch, self.hidden, device=self.in_mean.device, dtype=self.in_mean.dtype),)


class NARXInverse(InverseNet):
    """A feed-forward network on the tapped-delay window (stateless)."""

    kind = "narx"

    def __init__(self, n_inputs: int, hidden_sizes: tuple[int, ...] = (30, 30, 30, 20)) -> None:
        super().__init__(n_inputs)
        self.hidden_sizes = tuple(hidden_sizes)
        layers: list[nn.Module] = []
        width = n_inputs
        for size in self.hidden_sizes:
            layers += [nn.Linear(width, size), nn.Tanh()]
            width = size
        layers.append(nn.Linear(width, 1))
        self.mlp = nn.Sequential(*layers)

    def core(self, z, state):
        return self.mlp(z), state


#: The networks by name. ``linear`` is a NARX network without hidden layers: one linear map from
#: the normalised window to the output, fitted by least squares (:func:`fit_linear`), not by
#: gradient descent; it is saved, streamed and exported as a NARX network with no hidden sizes.
NETWORKS: dict[str, type[InverseNet]] = {
    "lstm": LSTMInverse,
    "gru": GRUInverse,
    "narx": NARXInverse,
    "linear": NARXInverse,
}


def is_linear(net: InverseNet) -> bool:
    """Whether ``net`` is the linear inverse (a NARX network with no hidden layer)."""
    return net.kind == "narx" and not getattr(net, "hidden_sizes", (1,))


def network_label(net: InverseNet) -> str:
    """The name a user knows the network by: ``linear`` for the linear inverse, else its kind."""
    return "linear" if is_linear(net) else net.kind


@torch.no_grad()
def trivial_network(linear: InverseNet, spec) -> InverseNet:
    """The trivial inverse, reference = actual, as a linear network with ``linear``'s normalisation.

    With ``spec.target == "correction"`` it outputs 0; with ``"reference"``
    the window's present position y(j) (feature ``spec.past``).
    """
    import copy

    net = copy.deepcopy(linear)
    (lin,) = net.mlp
    lin.weight.zero_()
    out_mean, out_std = float(net.out_mean), float(net.out_std)
    if spec.target == "correction":
        lin.bias.fill_(-out_mean / out_std)
    else:
        c = spec.past
        lin.weight[0, c] = float(net.in_std[c]) / out_std
        lin.bias.fill_((float(net.in_mean[c]) - out_mean) / out_std)
    return net.eval()


@torch.no_grad()
def fit_linear(net: InverseNet, x: torch.Tensor, y: torch.Tensor) -> None:
    """Least-squares fit of a linear inverse (:func:`is_linear`) to raw inputs x (..., F) and targets y (...).

    The normalisation buffers must be set first (:meth:`InverseNet.set_normalisation`); the
    normal equations are summed as in :meth:`RecurrentInverse.fit_skip`, so the result is
    bit-reproducible.
    """
    if not is_linear(net):
        raise ConfigError(f"fit_linear fits the linear inverse, not a {network_label(net)} network")
    coef = normalised_least_squares(net, x, y)
    (lin,) = net.mlp
    lin.weight.copy_(torch.from_numpy(coef[:-1].reshape(1, -1)).to(lin.weight.dtype))
    lin.bias.copy_(torch.from_numpy(coef[-1:]).to(lin.bias.dtype))


def network_hyper(kind: str, *, hidden: int, layers: int, dropout: float, skip: bool) -> dict:
    """The :func:`build_network` arguments for an estimator's settings (NARX keeps its defaults)."""
    if kind == "linear":
        return {"hidden_sizes": ()}
    if kind == "narx":
        return {}
    return {"hidden": hidden, "layers": layers, "dropout": dropout, "skip": skip}


def build_network(kind: str, n_inputs: int, *, seed: int | None = None, **hyper) -> InverseNet:
    """Make a network by name (``lstm``, ``gru``, ``narx``, ``linear``).

    With ``seed`` the initial weights come from a generator seeded with it
    (the global torch generator is left as it was), so they do not depend on
    what else the process drew before; without it, from the global generator.
    """
    if kind == "linear":
        hyper = {"hidden_sizes": ()}
    try:
        cls = NETWORKS[kind]
    except KeyError:
        raise ConfigError(f"unknown network {kind!r}; choose one of {', '.join(NETWORKS)}") from None
    try:
        if seed is None:
            return cls(n_inputs, **hyper)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            return cls(n_inputs, **hyper)
    except TypeError as exc:
        raise ConfigError(f"bad hyper-parameters for network {kind!r}: {exc}") from None
