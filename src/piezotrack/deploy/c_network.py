"""The network's part of the generated C (:mod:`piezotrack.deploy.c_export`).

:func:`network_code` computes the weights as C arrays and picks the pieces of
``c_templates/network.c.in`` for the network's kind: the feature functions,
and either the recurrent step worked off over the first cycles of its period
(:func:`rnn_schedule`; LSTM, GRU) or the whole NARX step (the linear inverse
is a NARX network without hidden layers).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from piezotrack.deploy.c_render import ROW_ALIGN, Emitter, pad, padded, transposed
from piezotrack.deploy.streaming import difference_margin, position_buffer_length
from piezotrack.learn.model import InverseModel

#: The feature computation and normalisation of one input, in multiply-adds of a
#: product (their divisions; measured on x86-64), for balancing the schedule.
FEATURE_COST = 64

Part = tuple[str, int, int, int]


def rnn_schedule(
    layers: int, decimation: int, *, n_inputs: int = 0, hidden: int = 0, rows: int = 0
) -> list[list[Part]]:
    """Which parts of one recurrent network step run in which loop cycle of its period.

    The reference at the cycle a network step starts (phase 0) uses the new
    correction with weight r/D = 0, so the step only has to be complete before
    the output of phase 1. Parts are ``("input", l, lo, hi)`` (gate rows
    lo … hi − 1 of b + W_ih·x for layer l; for layer 0 only the columns of
    the features that need the newest sample, see below), ``("act", l, 0,
    rows)`` (layer l's gates and new state), ``("head", -1, 0, 0)`` (the
    correction), ``("recur", l, lo, hi)`` (rows of W_hh·h_l for the next step,
    which needs only this step's h_l) and ``("pre", 0, lo, hi)`` (rows of
    b + W_ih·x of layer 0 for the *next* step over the features that do not
    need its newest sample — all but one or two — computed from the positions
    already in the buffer; the part with lo = 0 computes those features).
    The ``pre`` parts run in every period once the model is warm, whether or
    not a network step is being worked off, so the period before the first
    network step prepares it too.

    With D ≥ 3 the layers and the head run in phases 0 and 1 — with two layers
    and the sizes given, layer 1's input product is split between them so the
    two phases carry about the same number of multiply-adds — and the ``pre``
    and recurrent products, cut into row blocks, are spread in order over
    phases 2 … D − 1 so that each phase carries about the same number of
    multiply-adds. With D = 2 each layer's recurrent product follows it and
    ``pre`` ends phase 1; with D = 1 everything runs in phase 0.

    Returns
    -------
    list of lists of (str, int, int, int)
        Per phase 0 … (at most) D − 1, the parts in order.

    Examples
    --------
    >>> [len(phase) for phase in rnn_schedule(2, 10, n_inputs=34, hidden=64, rows=256)]
    [3, 3, 1, 2, 1, 1, 1, 1, 1, 1]
    >>> rnn_schedule(2, 10, n_inputs=34, hidden=64, rows=256)[0]
    [('input', 0, 0, 256), ('act', 0, 0, 256), ('input', 1, 0, 128)]
    """
    rows = rows or ROW_ALIGN
    layer = [[("input", i, 0, rows), ("act", i, 0, rows)] for i in range(layers)]
    head = [("head", -1, 0, 0)]
    whole_pre = [("pre", 0, 0, rows)]
    whole_recur = [("recur", i, 0, rows) for i in range(layers)]
    if decimation == 1:
        return [[x for part in layer for x in part] + head + whole_recur + whole_pre]
    first = (layers + 1) // 2
    if decimation == 2:
        return [
            [x for i in range(first) for x in layer[i] + [whole_recur[i]]],
            [x for i in range(first, layers) for x in layer[i]] + head + whole_recur[first:] + whole_pre,
        ]
    if layers == 2 and hidden:  # balance layer 1's input product over phases 0 and 1
        # phase 0: layer 0's newest-sample columns (about 2 x rows); phase 1: the head
        # (about 4 x (hidden + n_inputs), its dots are not vectorised)
        work0, work1 = 2 * rows, 4 * (hidden + n_inputs)
        split = round((hidden * rows + work1 - work0) / (2 * hidden) / ROW_ALIGN) * ROW_ALIGN
        split = min(max(split, 0), rows)
    else:
        split = 0
    if split:
        phases = [layer[0] + [("input", 1, 0, split)], [("input", 1, split, rows), ("act", 1, 0, rows)] + head]
    else:
        phases = [
            [x for i in range(first) for x in layer[i]],
            [x for i in range(first, layers) for x in layer[i]] + head,
        ]
    # the rest, in row blocks of about equal size, spread in order over phases 2 .. D-1
    spare = decimation - 2
    pieces = max(1, min(rows // ROW_ALIGN, -(-spare // (layers + 1))))
    cuts = sorted({round(j * rows / pieces / ROW_ALIGN) * ROW_ALIGN for j in range(pieces)} | {rows})
    blocks = list(zip(cuts[:-1], cuts[1:], strict=True))
    k_pre = n_inputs or hidden or 1
    items = [(("pre", 0, lo, hi), (hi - lo) * k_pre + (FEATURE_COST * k_pre if lo == 0 else 0)) for lo, hi in blocks]
    items += [(("recur", i, lo, hi), (hi - lo) * (hidden or k_pre)) for i in range(layers) for lo, hi in blocks]
    rest: list[list[Part]] = [[] for _ in range(spare)]
    left, phase, load = sum(c for _, c in items), 0, 0
    for part, cost in items:  # a new phase once this one holds its share of what is left
        if rest[phase] and phase < spare - 1 and load + cost / 2 > left / (spare - phase):
            phase, left, load = phase + 1, left - load, 0
        rest[phase].append(part)
        load += cost
    return phases + [p for p in rest if p]


def _late_features(spec) -> list[int]:
    """Indices of the features that need the newest position of the buffer.

    Position j of the window is ``q[e + j]``; velocities and accelerations
    also use ``q[e + j ± 1]``, so with e = 1 only the last velocity (and
    acceleration) needs the newest sample ``q[N − 1]``, with e = 0 only the
    last position.
    """
    e, w = difference_margin(spec), spec.window
    newest = position_buffer_length(spec) - 1
    return [c * w + j for c in range(spec.channels) for j in range(w) if e + j + (1 if c else 0) == newest]


def _runs(indices: list[int]) -> list[tuple[int, int]]:
    """Sorted indices as contiguous [start, stop) runs."""
    out: list[tuple[int, int]] = []
    for i in indices:
        if out and out[-1][1] == i:
            out[-1] = (out[-1][0], i + 1)
        else:
            out.append((i, i + 1))
    return out


def _loop(em: Emitter, lo: int, hi: int, body: str) -> str:
    """``for (i = lo; i < hi; i++) body`` on one line, or body with i = lo if hi = lo + 1."""
    if hi == lo + 1:
        return em.piece("once", body=re.sub(r"\bi\b", str(lo), body))
    return em.piece("loop", lo=lo, hi=hi, body=body)


_CHANNEL_PIECES = ("feature_position", "feature_velocity", "feature_acceleration")


def _feature_function(spec, em: Emitter, name: str, offset: int, indices: list[int], note: str) -> str:
    """C function computing the raw features ``indices`` from ``s->positions + offset``
    and normalising them into ``s->z`` (same arithmetic as the whole feature vector)."""
    e, w = difference_margin(spec), spec.window
    body = ""
    for start, stop in _runs(indices):
        for c in range(spec.channels):  # a run may cross channels
            lo, hi = max(start, c * w), min(stop, (c + 1) * w)
            if lo >= hi:
                continue
            j = lo - c * w
            expr = em.piece.inline(_CHANNEL_PIECES[c], column=c * w, e=e, after=e + 1, before=e - 1)
            body += _loop(em, j, j + hi - lo, expr)
        body += _loop(em, start, stop, em.piece.inline("normalise"))
    decls = em.piece("declare_i") if "for (i" in body else ""
    return em.piece("features", note=note, name=name, offset=offset, decls=decls, body=body)


def _output(model: InverseModel, em: Emitter) -> str:
    """The network output de-normalised and returned as a correction (a reference less its position)."""
    spec = model.spec
    if spec.target == "correction":
        return em.piece("output_correction")
    return em.piece("output_reference", newest=difference_margin(spec) + spec.past)


@dataclasses.dataclass
class _Recurrent:
    """What the pieces of one recurrent network share."""

    model: InverseModel
    em: Emitter
    sd: dict[str, np.ndarray]
    rows: int
    sched: list[list[Part]]
    late: list[int]
    early: list[int]
    names: dict[Part, str] = dataclasses.field(default_factory=dict)

    @property
    def lstm(self) -> bool:
        return self.model.network.kind == "lstm"

    @property
    def what(self) -> str:
        return "W_hh h" if self.lstm else "b_hh + W_hh h"


def _recurrent_layer(rn: _Recurrent, layer: int) -> list[str]:
    """Layer ``layer``'s arrays; its gate function and its scheduled products, in order."""
    em, sd, rows, net = rn.em, rn.sd, rn.rows, rn.model.network
    H = net.hidden
    # LSTM: rows i, f, o (PyTorch order i, f, g, o) are stored halved (exact in binary),
    # so the gate loop takes tanh of every row once and sigmoid(x) = (1 + tanh(x/2)) / 2
    half = np.ones(rows)
    if rn.lstm:
        half[: 2 * H] = half[3 * H : 4 * H] = 0.5
    w_ih, w_hh = sd[f"rnn.weight_ih_l{layer}"], sd[f"rnn.weight_hh_l{layer}"]
    b_ih, b_hh = sd[f"rnn.bias_ih_l{layer}"], sd[f"rnn.bias_hh_l{layer}"]
    wx = em.array(f"l{layer}_wx", transposed(w_ih * half[: w_ih.shape[0], None], rows))
    wh = em.array(f"l{layer}_wh", transposed(w_hh * half[: w_hh.shape[0], None], rows))
    if rn.lstm:
        bx, bh = em.array(f"l{layer}_b", pad(b_ih + b_hh, rows) * half), None
    else:
        bx, bh = em.array(f"l{layer}_bi", pad(b_ih, rows)), em.array(f"l{layer}_bh", pad(b_hh, rows))
    half_literal = "0.5f" if em.dtype == "float32" else "0.5"
    act = em.piece(f"act_{net.kind}", layer=layer, rows=rows, half=half_literal, h1=H, h2=2 * H, h3=3 * H)
    rn.names[("act", layer, 0, rows)] = f"{em.p}_act{layer}"
    funcs = [act]
    parts = sorted(
        {(k, lo, hi) for phase in rn.sched for k, i, lo, hi in phase if i == layer and k in ("input", "recur", "pre")}
    )
    for kind, lo, hi in parts:
        name = rn.names[(kind, layer, lo, hi)] = f"{em.p}_{kind}{layer}_{lo}_{hi}"
        g, rec = f"s->gates[{layer}]", f"s->rec[{layer}]"
        if kind == "input" and layer == 0:  # the prepared rows + the newest-sample columns
            piece, body = "part_input_newest", _columns(rn, rn.late, g, wx, lo, hi)
        elif kind == "input":
            src, k_in = ("s->z", net.n_inputs) if layer == 0 else (f"s->h[{layer - 1}]", H)
            piece, body = "part_input", em.bias(g, bx, rows, lo, hi) + em.accumulate(g, wx, 0, src, k_in, rows, lo, hi)
        elif kind == "pre":
            body = em.piece("call", name=f"{em.p}_features_next") if lo == 0 else ""
            piece, body = "part_pre", body + em.bias(g, bx, rows, lo, hi) + _columns(rn, rn.early, g, wx, lo, hi)
        else:
            init = em.bias(rec, bh, rows, lo, hi) if bh is not None else em.piece("zero", y=rec, lo=lo, hi=hi)
            piece, body = "part_recur", init + em.accumulate(rec, wh, 0, f"s->h[{layer}]", H, rows, lo, hi)
        ints = "i, k" if "for (k" in body else "i"
        funcs.append(em.piece(piece, name=name, lo=lo, last=hi - 1, layer=layer, what=rn.what, ints=ints, body=body))
    return funcs


def _columns(rn: _Recurrent, features: list[int], g: str, wx: str, lo: int, hi: int) -> str:
    """Gate rows lo … hi − 1 of layer 0 += the columns of W_ih for ``features`` times their z."""
    return "".join(
        rn.em.accumulate(g, wx, start * rn.rows, f"(s->z + {start})", stop - start, rn.rows, lo, hi)
        for start, stop in _runs(features)
    )


def _recurrent_head(rn: _Recurrent) -> str:
    """``PREFIX_head``: the correction from the last layer's h (plus the linear skip path from z)."""
    em, sd, net = rn.em, rn.sd, rn.model.network
    head_w = em.array("head_w", sd["head.weight"])
    last_h = f"s->h[{net.layers - 1}]"
    if "skip.weight" in sd:  # linear path from the normalised input, added to the head
        skip_w = em.array("skip_w", sd["skip.weight"])
        skip = em.dot(skip_w, float(sd["skip.bias"][0]), "s->z", net.n_inputs)
        head = em.dot(head_w, float(sd["head.bias"][0]), last_h, net.hidden)
        body = em.piece("head_with_skip", skip=skip, head=head)
    else:
        body = em.dot(head_w, float(sd["head.bias"][0]), last_h, net.hidden)
    decls = em.piece("declare_i") if "for (i" in body else ""  # tiny sizes: the dots are unrolled
    return em.piece("head", decls=decls, body=body, output=_output(rn.model, em))


def _work_and_prepare(rn: _Recurrent) -> list[str]:
    """``PREFIX_clear``, ``PREFIX_work`` and ``PREFIX_prepare``: the schedule as switch cases."""
    em = rn.em
    recur_calls = [em.piece("call", name=rn.names[part]) for phase in rn.sched for part in phase if part[0] == "recur"]
    cell = em.piece("clear_cell") if rn.lstm else ""
    clear = em.piece("clear_recurrent", cell=cell, calls="".join(recur_calls))
    work_cases = prepare_cases = ""
    for r, parts in enumerate(rn.sched):
        pre = [part for part in parts if part[0] == "pre"]
        if pre:
            calls = "".join(em.piece("case_call", name=rn.names[part]) for part in pre)
            prepare_cases += em.piece("case", r=r, body=calls)
        body = "".join(
            em.piece("case_head") if part[0] == "head" else em.piece("case_call", name=rn.names[part])
            for part in parts
            if part[0] != "pre"
        )
        if r == len(rn.sched) - 1:
            body += em.piece("case_done")
        work_cases += em.piece("case", r=r, body=body)
    done_phase = next(r for r, parts in enumerate(rn.sched) if ("head", -1, 0, 0) in parts)
    work = em.piece("work", cases=work_cases, done_phase=done_phase)
    return [clear, work, em.piece("prepare", cases=prepare_cases)]


def _recurrent_code(model: InverseModel, em: Emitter, sd: dict[str, np.ndarray]) -> tuple[str, list[str], str]:
    """(state members, C functions, size macros) of an LSTM or GRU network."""
    net, spec = model.network, model.spec
    rows = padded((4 if net.kind == "lstm" else 3) * net.hidden)
    sched = rnn_schedule(net.layers, spec.decimation, n_inputs=net.n_inputs, hidden=net.hidden, rows=rows)
    late = _late_features(spec)
    early = [k for k in range(net.n_inputs) if k not in late]
    rn = _Recurrent(model, em, sd, rows, sched, late, early)
    macros = em.piece("macros_recurrent", hidden=net.hidden, layers=net.layers)
    members = em.piece("member_z") + em.piece("member_hidden")
    if rn.lstm:
        members += em.piece("member_cell")
    members += em.piece("member_gates", rows=rows, what=rn.what)
    next_note = em.piece.inline("note_features_next", late=len(late))
    funcs = [
        _feature_function(spec, em, "features_next", 1, early, next_note),
        _feature_function(spec, em, "features_late", 0, late, em.piece.inline("note_features_late")),
    ]
    for layer in range(net.layers):
        funcs += _recurrent_layer(rn, layer)
    funcs.append(_recurrent_head(rn))
    funcs += _work_and_prepare(rn)
    return members, funcs, macros


def _narx_code(model: InverseModel, em: Emitter) -> tuple[str, list[str], str]:
    """(state members, C functions, size macros) of a NARX network (or the linear inverse)."""
    net = model.network
    sizes = net.hidden_sizes
    features = _feature_function(
        model.spec, em, "features", 0, list(range(net.n_inputs)), em.piece.inline("note_features")
    )
    width, src, max_rows = net.n_inputs, "s->z", 0
    linears = [m for m in net.mlp if hasattr(m, "weight")]
    layers = ""
    for index, (size, lin) in enumerate(zip(sizes, linears, strict=False)):
        rows = padded(size)
        weight = lin.weight.detach().cpu().double().numpy()
        wn = em.array(f"mlp{index}_w", transposed(weight, rows))
        bn = em.array(f"mlp{index}_b", pad(lin.bias.detach().cpu().double().numpy(), rows))
        dst = f"s->act{index % 2}"
        max_rows = max(max_rows, rows)
        bias, product = em.bias(dst, bn, rows), em.accumulate(dst, wn, 0, src, width, rows)
        layers += em.piece("narx_layer", index=index, size=size, bias=bias, product=product, rows=rows, dst=dst)
        width, src = size, dst
    last = linears[-1]
    out_w = em.array("out_w", last.weight.detach().cpu().double().numpy())
    members = em.piece("member_z")
    if max_rows:  # the linear inverse (no hidden layer) needs no scratch
        members += em.piece("member_scratch", rows=max_rows)
    out = em.dot(out_w, float(last.bias.detach()[0]), src, width)
    network = em.piece("narx_network", ints="i, k" if sizes else "i", layers=layers, out=out, output=_output(model, em))
    return members, [features, network, em.piece("clear_stateless")], em.piece("macros_narx", layers=len(sizes))


def network_code(model: InverseModel, em: Emitter) -> tuple[str, str, str]:
    """(state members, C functions, size macros) for the network, each whole lines.

    Defines ``PREFIX_clear(s)`` (recurrent state to rest) and either
    ``PREFIX_work(s, r)`` (recurrent networks: the part of the network step
    scheduled in phase r, see :func:`rnn_schedule`; returns 1 when the
    correction is stored, see ``PREFIX_store``) or ``PREFIX_network(s)`` (NARX: the whole
    step, returning the correction).
    """
    net = model.network
    if net.kind in ("lstm", "gru"):
        sd = {k: v.detach().cpu().double().numpy() for k, v in net.state_dict().items()}
        members, funcs, macros = _recurrent_code(model, em, sd)
    else:
        members, funcs, macros = _narx_code(model, em)
    return members, "\n".join(funcs), macros
