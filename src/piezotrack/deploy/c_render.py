"""Filling the C templates of :mod:`piezotrack.deploy.c_export`.

The C text lives in plain files under ``c_templates/`` (shipped as package
data, read with :mod:`importlib.resources`) and is filled with
:class:`string.Template`: ``${p}`` is the prefix, ``${P}`` the prefix in
capitals, every other ``${name}`` a value computed here, in
:mod:`piezotrack.deploy.c_network` or in :mod:`piezotrack.deploy.c_export`.

* Whole files (``compensator.h.in``, ``compensator.c.in``, ``math_*.c.in``,
  ``shim.c.in``) are the text of one output, filled by :func:`render`.
* Files of pieces (``network.c.in``, ``step.c.in``) hold many small
  templates, each after a line ``@@ name``; the text before the first such
  line is a note, and the blank lines that end a piece are dropped, so every
  piece is whole lines ending in a newline (:class:`Pieces`).

A placeholder at the start of a line stands for whole lines (each ending in
a newline, or none at all): it is written right before the text of the line
that follows it, so an empty value leaves no empty line.
"""

from __future__ import annotations

import functools
from importlib import resources
from string import Template

import numpy as np

from piezotrack.errors import ConfigError

#: Rows per product block, by dtype (4 SSE / 2 AVX registers of accumulators).
#: Product rows are zero-padded to a multiple of this (16 floats = one AVX-512 register).
ROW_ALIGN = 16
#: Inputs per pass of a product's inner loop (the sums stay in input order).
UNROLL = 4

_PIECE_MARK = "@@ "


@functools.cache
def template_text(name: str) -> str:
    """The text of ``c_templates/<name>``."""
    folder = resources.files("piezotrack.deploy").joinpath("c_templates")
    return folder.joinpath(name).read_text(encoding="utf-8")


def render(name: str, **values: object) -> str:
    """The whole template file ``name`` with every placeholder filled (a missing value raises)."""
    return Template(template_text(name)).substitute(values)


@functools.cache
def _pieces(name: str) -> dict[str, Template]:
    pieces: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in template_text(name).split("\n"):
        if line.startswith(_PIECE_MARK):
            key = line[len(_PIECE_MARK) :].strip()
            if key in pieces:
                raise ValueError(f"c_templates/{name}: piece {key!r} is defined twice")
            current = pieces[key] = []
        elif current is not None:
            current.append(line)
    return {key: Template("\n".join(lines).rstrip("\n") + "\n") for key, lines in pieces.items()}


class Pieces:
    """The pieces of one template file (``@@ name`` sections), filled for one prefix."""

    def __init__(self, name: str, prefix: str) -> None:
        self.name, self.p, self.P = name, prefix, prefix.upper()

    def __call__(self, piece: str, **values: object) -> str:
        """Piece ``piece`` filled in: whole lines, each ending in a newline."""
        return _pieces(self.name)[piece].substitute(values, p=self.p, P=self.P)

    def inline(self, piece: str, **values: object) -> str:
        """A one-line piece filled in, without its newline (for use inside a line)."""
        return self(piece, **values).removesuffix("\n")


def literals(values: np.ndarray, dtype: str) -> str:
    """C literals of ``values`` in ``dtype``, eight a line, indented, without a final newline."""
    values = np.asarray(values, dtype=np.float64).ravel()
    if not np.isfinite(values).all():
        raise ConfigError("the model holds NaN or inf weights or constants; it cannot be exported")
    if dtype == "float32":
        items = [str(v) + "f" for v in values.astype(np.float32)]
    else:
        items = [repr(float(v)) for v in values]
    rows = [", ".join(items[i : i + 8]) for i in range(0, len(items), 8)]
    return "    " + ",\n    ".join(rows)


def scalar(value: float, dtype: str) -> str:
    """One C literal."""
    return literals(np.array([value]), dtype).strip()


def transposed(w: np.ndarray, rows: int) -> np.ndarray:
    """(N, K) row-major weights -> (K, rows) input-major, zero-padded rows, flat."""
    n, k = w.shape
    out = np.zeros((k, rows))
    out[:, :n] = w.T
    return out.ravel()


def padded(n: int) -> int:
    """``n`` rounded up to a multiple of :data:`ROW_ALIGN`."""
    return -(-n // ROW_ALIGN) * ROW_ALIGN


def pad(b: np.ndarray, rows: int) -> np.ndarray:
    """``b`` zero-padded to ``rows`` entries."""
    out = np.zeros(rows)
    out[: b.size] = b
    return out


def check_prefix(prefix: str) -> str:
    """``prefix`` if it is a C identifier that does not start with ``_``; raises otherwise."""
    if not prefix.isidentifier() or not prefix.isascii() or prefix.startswith("_"):
        raise ConfigError(f"prefix must be a C identifier (letters, digits, _), got {prefix!r}")
    return prefix


class Emitter:
    """The constant arrays of one generated source and the products over them."""

    def __init__(self, prefix: str, dtype: str) -> None:
        self.p, self.P, self.dtype = prefix, prefix.upper(), dtype
        self.piece = Pieces("network.c.in", prefix)
        self.arrays: list[str] = []

    def array(self, name: str, values: np.ndarray) -> str:
        """Define ``static const PREFIX_real PREFIX_<name>[]`` holding ``values``; returns its C name."""
        full = f"{self.p}_{name}"
        values = np.asarray(values, dtype=np.float64).ravel()
        text = literals(values, self.dtype) + "\n"
        self.arrays.append(self.piece("array", name=full, size=values.size, values=text))
        return full

    def bias(self, y: str, b: str, rows: int, lo: int = 0, hi: int | None = None) -> str:
        """``y[lo..hi) = b[lo..hi)``."""
        return self.piece("bias", y=y, b=b, lo=lo, hi=rows if hi is None else hi)

    def accumulate(
        self, y: str, w: str, offset: int, x: str, k_len: int, rows: int, lo: int = 0, hi: int | None = None
    ) -> str:
        """``y[lo..hi) += W[offset + k*rows + i] * x[k]`` over k, in order of k."""
        hi = rows if hi is None else hi
        full = k_len - k_len % UNROLL
        where = {"y": y, "w": w, "offset": offset, "rows": rows, "lo": lo, "hi": hi, "full": full}
        text = ""
        if full:
            expr = f"{y}[i]"
            for u in range(UNROLL):
                expr = f"{self.P}_MADD(w{u}[i], x{u}, {expr})"
            xs = ", ".join(f"x{u} = {x}[k + {u}]" for u in range(UNROLL))
            nexts = "".join(
                self.piece("accumulate_next_weight", u=u, previous=u - 1, rows=rows) for u in range(1, UNROLL)
            )
            text += self.piece("accumulate_unrolled", unroll=UNROLL, xs=xs, next_weights=nexts, expr=expr, **where)
        if k_len > full:
            text += self.piece("accumulate_rest", x=x, k_len=k_len, **where)
        return text

    def dot(self, w: str, bias: float, x: str, n: int) -> str:
        """``acc = bias + w . x`` with four interleaved partial sums."""
        full = n - n % 4
        loop = self.piece("dot_loop", full=full, w=w, x=x) if full else ""
        tail = "".join(self.piece("dot_tail", lane=i - full, w=w, x=x, i=i) for i in range(full, n))
        return self.piece("dot", loop=loop, tail=tail, bias=scalar(bias, self.dtype))
