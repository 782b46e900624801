"""Blocks connected by signal name, batched: the array analogue of :func:`control.interconnect`.

Every block is a :class:`~stagedecouple.model.lti.StateSpace` with named inputs and
outputs (all continuous, or all sampled at one ``dt``; leading batch axes that
broadcast). A *signal* is a name: each block output is one, each external input is
one, and ``connections`` defines more as signed sums of those::

    connections = {"e_x": ("x_ref", "-x_m", "-n_x")}     # e_x = x_ref − x_m − n_x

A block input reads the signal of its own name (a block output, an external input,
or a sum), so blocks whose names match are wired without a word (python-control's
auto-connection). The result has the external ``inputs`` and ``outputs`` chosen by
name (an output may be any signal, a block input's sum too) and every block's states
in block order, named.

With ``y`` the stacked block outputs, ``u`` the stacked block inputs and ``w`` the
external inputs, the wiring is ``u = K y + S w`` and ``y = C x + D u``, so
``(I − D K) y = C x + D S w``: the algebraic loops through the blocks' feedthrough
are solved by inverting ``I − D K`` (an :class:`~stagedecouple.errors.InputError`
names the loop's signals when it is singular), and

    A_cl = A + B K G C,   B_cl = B (K G D + I) S,   G = (I − D K)⁻¹,

with the outputs read from ``y``, ``u`` or ``w``. When ``D K`` is nilpotent (no
algebraic loop, the usual case) ``G`` is the finite sum ``I + DK + (DK)² + …``.

Blocks of different batch shapes are joined in two steps, so what does not vary is
built once: the blocks that broadcast (a plant or a controller shared by N designs)
are connected first, with the signals of the varying blocks left open, and that one
system is closed with the varying blocks (a linear fractional transformation whose
N-fold work is only the varying blocks' own size). When the varying blocks enter
linearly (no path from their outputs back to their inputs without a state), every entry
of the result is a constant plus a linear form in the varying blocks' entries, and the N
systems are one matrix product a matrix. The result is the same system as connecting
all blocks at once (to rounding; states in block order either way).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from stagedecouple._cache import BoundedCache
from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace

__all__ = ["Terms", "interconnect"]

Terms = str | Sequence[str]
"""A signal's definition: one name, or signed names summed (``("x_ref", "-x_m")``)."""


@dataclass(frozen=True)
class _Wiring:
    """The constant matrices of one wiring (they depend on the names and sizes only)."""

    K: FloatArray        # [m, p]: block inputs from block outputs
    S: FloatArray        # [m, r]: block inputs from external inputs
    Oy: FloatArray       # [q, p]: external outputs from block outputs
    Ow: FloatArray       # [q, r]: external outputs from external inputs


def _terms(name: str, terms: Terms) -> tuple[tuple[float, str], ...]:
    items = (terms,) if isinstance(terms, str) else tuple(terms)
    if not items:
        raise InputError(f"interconnect: signal {name!r} is defined as an empty sum")
    out = []
    for item in items:
        if not isinstance(item, str) or not item.lstrip("+-"):
            raise InputError(f"interconnect: signal {name!r} has the term {item!r}; "
                             f"give signal names, '-name' to subtract")
        sign = -1.0 if item.startswith("-") else 1.0
        out.append((sign, item.lstrip("+-")))
    return tuple(out)


@lru_cache(maxsize=256)
def _wiring(
    blocks: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...],
    connections: tuple[tuple[str, tuple[tuple[float, str], ...]], ...],
    inputs: tuple[str, ...],
    outputs: tuple[str, ...],
) -> _Wiring:
    """The matrices K, S, O_y, O_w of blocks given by their (input, output) names."""
    sources: dict[str, tuple[str, int]] = {}
    p = 0
    for k, (_, outs) in enumerate(blocks):
        for name in outs:
            if name in sources:
                raise InputError(f"interconnect: signal {name!r} is an output of two blocks "
                                 f"(block {sources[name][1]} and block {k}); rename one")
            sources[name] = ("y", p)
            p += 1
    for j, name in enumerate(inputs):
        if name in sources:
            raise InputError(f"interconnect: external input {name!r} is also a block output")
        if name in inputs[:j]:
            raise InputError(f"interconnect: external input {name!r} is listed twice")
        sources[name] = ("w", j)
    r = len(inputs)
    sums = dict(connections)
    for name in sums:
        if name in sources:
            raise InputError(f"interconnect: signal {name!r} is defined by a connection and is "
                             f"also a block output or an external input")

    def row(name: str, what: str) -> tuple[FloatArray, FloatArray]:
        ky, kw = np.zeros(p), np.zeros(r)
        for sign, term in sums.get(name, ((1.0, name),)):
            if term not in sources:
                known = "a defined sum" if term in sums else "no block output or external input"
                raise InputError(f"interconnect: {what} {name!r} reads {term!r}, which is "
                                 f"{known}; connect it to block outputs and external inputs")
            kind, index = sources[term]
            (ky if kind == "y" else kw)[index] += sign
        return ky, kw

    rows = [row(name, "input") for ins, _ in blocks for name in ins]
    m = len(rows)
    k_mat = np.array([a for a, _ in rows]).reshape(m, p)
    s_mat = np.array([b for _, b in rows]).reshape(m, r)
    outs_rows = [row(name, "output") for name in outputs]
    oy = np.array([a for a, _ in outs_rows]).reshape(len(outputs), p)
    ow = np.array([b for _, b in outs_rows]).reshape(len(outputs), r)
    for mat in (k_mat, s_mat, oy, ow):
        mat.setflags(write=False)
    return _Wiring(k_mat, s_mat, oy, ow)


def _sample_time(blocks: Sequence[StateSpace]) -> float | None:
    dts = {b.dt for b in blocks}
    if len(dts) > 1:
        shown = ", ".join("continuous" if d is None else f"dt = {d!r} s"
                          for d in sorted(dts, key=lambda d: -1.0 if d is None else d))
        raise InputError(f"interconnect: the blocks must be all continuous or all sampled at "
                         f"one dt, got {shown}")
    return dts.pop()


def _block_diagonal(blocks: Sequence[StateSpace], batch: tuple[int, ...]
                    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The blocks' A, B, C, D side by side (block-diagonal), batch shape ``batch``."""
    n = [b.n_states for b in blocks]
    m = [b.B.shape[-1] for b in blocks]
    p = [b.C.shape[-2] for b in blocks]
    if len(blocks) == 1:
        s = blocks[0]
        return tuple(np.broadcast_to(x, (*batch, *x.shape[-2:]))  # type: ignore[return-value]
                     for x in (s.A, s.B, s.C, s.D))
    a = np.zeros((*batch, sum(n), sum(n)))
    b = np.zeros((*batch, sum(n), sum(m)))
    c = np.zeros((*batch, sum(p), sum(n)))
    d = np.zeros((*batch, sum(p), sum(m)))
    i = j = k = 0
    for s, ni, mi, pi in zip(blocks, n, m, p, strict=True):
        if ni:
            a[..., i:i + ni, i:i + ni] = s.A
            if mi:
                b[..., i:i + ni, j:j + mi] = s.B
            if pi:
                c[..., k:k + pi, i:i + ni] = s.C
        if mi and pi:
            d[..., k:k + pi, j:j + mi] = s.D
        i, j, k = i + ni, j + mi, k + pi
    return a, b, c, d


def _feedback_gain(d: FloatArray, k_mat: FloatArray, signals: tuple[str, ...]) -> FloatArray:
    """``G = (I − D K)⁻¹`` of the stack (a finite sum when ``D K`` is nilpotent)."""
    p = d.shape[-2]
    dk = d @ k_mat
    pattern = np.any(dk != 0.0, axis=tuple(range(dk.ndim - 2))) if dk.ndim > 2 else dk != 0.0
    eye = np.eye(p)
    if not pattern.any():
        return eye
    # a loop-free chain of feedthroughs (the pattern nilpotent) ends within p steps:
    # G = I + DK + … + (DK)^(q−1), exact where the inverse would round
    step = pattern.astype(np.int64)
    power = step
    for q in range(1, p + 1):
        if not power.any():
            g = eye + dk
            term = dk
            for _ in range(q - 2):
                term = term @ dk
                g = g + term
            return np.asarray(g, dtype=np.float64)
        power = np.minimum(power @ step, 1)
    try:
        inverse = np.linalg.inv(eye - dk)
    except np.linalg.LinAlgError:
        inverse = None
    if inverse is None or not np.all(np.isfinite(inverse)):
        reach = step
        for _ in range(p):
            reach = np.minimum(reach + reach @ reach, 1)
        cyclic = [signals[i] for i in np.flatnonzero(np.diag(reach))]
        raise InputError(f"interconnect: the algebraic loop through {', '.join(cyclic)} is "
                         f"singular (I − D K has no inverse: its feedthrough loop gain is 1)")
    return np.asarray(inverse, dtype=np.float64)


def _state_names(blocks: Sequence[StateSpace]) -> tuple[str, ...]:
    """The blocks' state names, in block order, made unique (``()`` if no block names any).

    A block without names gets ``<its first output>_x<i>``; a name met twice gets ``_<k>``.
    """
    if not any(b.states for b in blocks):
        return ()
    names: list[str] = []
    seen: set[str] = set()
    for blk in blocks:
        own = blk.states or tuple(f"{(blk.outputs or ('x',))[0]}_x{i}"
                                  for i in range(blk.n_states))
        for name in own:
            unique, k = name, 1
            while unique in seen:
                unique, k = f"{name}_{k}", k + 1
            seen.add(unique)
            names.append(unique)
    return tuple(names)


def _connect(blocks: Sequence[StateSpace], connections: Mapping[str, Terms],
             inputs: tuple[str, ...], outputs: tuple[str, ...]) -> StateSpace:
    """All blocks at once (one batch shape, broadcast): the formulas of the module docstring."""
    dt = _sample_time(blocks)
    wiring = _wiring(tuple((b.inputs, b.outputs) for b in blocks),
                     tuple((k, _terms(k, v)) for k, v in connections.items()), inputs, outputs)
    batch = np.broadcast_shapes(*(b.batch_shape for b in blocks))
    a, b, c, d = _block_diagonal(blocks, batch)
    signals = tuple(name for blk in blocks for name in blk.outputs)
    g = _feedback_gain(d, wiring.K, signals)
    kg = wiring.K @ g                                   # [m, p] (batched if G is)
    # u = K G C x + (K G D + I) S w
    feed = (kg @ d + np.eye(wiring.K.shape[0])) @ wiring.S
    a_cl = a + (b @ kg) @ c                             # left to right, as by hand
    b_cl = b @ feed
    oyg = wiring.Oy @ g
    c_cl = oyg @ c
    d_cl = oyg @ d @ wiring.S + wiring.Ow
    a_cl, b_cl, c_cl, d_cl = (np.broadcast_to(x, (*batch, *x.shape[-2:]))
                              if x.ndim - 2 < len(batch) else x
                              for x in (a_cl, b_cl, c_cl, d_cl))
    return StateSpace(a_cl, b_cl, c_cl, d_cl, dt=dt, inputs=inputs, outputs=outputs,
                      states=_state_names(blocks))


def _mm(x: FloatArray, y: FloatArray) -> FloatArray:
    """``x @ y`` where one side is one matrix for the whole stack: one BLAS call, not N.

    A stack times one matrix (either side) with a short inner dimension (≤ 4) is one
    product of the stack laid flat; numpy's stacked ``matmul`` calls BLAS once a matrix,
    which for the loop's 2×3 blocks costs 5–10 times more. The sums are the same (a
    short inner dimension is summed in one order either way).
    """
    if x.ndim > 2 and y.ndim > 2 and y.ndim <= x.ndim and all(n == 1 for n in y.shape[:-2]):
        y = y.reshape(y.shape[-2:])
    elif y.ndim > 2 and x.ndim > 2 and x.ndim <= y.ndim and all(n == 1 for n in x.shape[:-2]):
        x = x.reshape(x.shape[-2:])
    inner = x.shape[-1]
    if inner > 4 or x.size == 0 or y.size == 0:
        return np.asarray(x @ y, dtype=np.float64)
    if y.ndim == 2 and x.ndim > 2:
        return (np.ascontiguousarray(x).reshape(-1, inner) @ y).reshape(*x.shape[:-1],
                                                                         y.shape[-1])
    if x.ndim == 2 and y.ndim > 2:
        batch, cols = y.shape[:-2], y.shape[-1]
        flat = np.moveaxis(y, -2, 0).reshape(inner, -1)          # [inner, batch…, cols]
        return np.moveaxis((x @ flat).reshape(x.shape[0], *batch, cols), 0, -2)
    return np.asarray(x @ y, dtype=np.float64)


@dataclass(frozen=True)
class _Linear:
    """The result of :func:`_lft` as ``const + θ M`` (θ the varying blocks' entries, row by
    row: A, B, C, D), one ``M`` a result matrix, the states already in block order."""

    maps: tuple[FloatArray, ...]        # [P, rows · cols] for A, B, C, D
    const: tuple[FloatArray, ...]       # [rows · cols]
    shapes: tuple[tuple[int, int], ...]


def _linear_map(rest: StateSpace, nv: int, nq: int, v_in: int,
                order: NDArray[np.int64]) -> _Linear:
    """:func:`_lft` of one ``rest`` as a linear map of the varying blocks' entries.

    With ``D_22 = 0`` (the varying blocks enter linearly) every entry of the result is a
    constant plus a linear form in the entries of A_v, B_v, C_v, D_v: the terms X V Y of
    :func:`_lft`, each placed as the products ``X[i, k] Y[l, j]`` (exact), and the states
    put in the block order ``order`` by permuting M's columns (free)."""
    a_r, b_r, c_r, d_r = (np.reshape(x, (x.shape[-2], x.shape[-1]))
                          for x in (rest.A, rest.B, rest.C, rest.D))
    nr = rest.n_states
    b1, b2 = b_r[:, :b_r.shape[1] - nq], b_r[:, b_r.shape[1] - nq:]
    c1, c2 = c_r[:c_r.shape[0] - v_in], c_r[c_r.shape[0] - v_in:]
    d11, d12 = d_r[:d_r.shape[0] - v_in, :d_r.shape[1] - nq], d_r[:d_r.shape[0] - v_in,
                                                                  d_r.shape[1] - nq:]
    d21 = d_r[d_r.shape[0] - v_in:, :d_r.shape[1] - nq]
    size, m, p = nr + nv, b1.shape[1], c1.shape[0]
    shapes = [(nv, nv), (nv, v_in), (nq, nv), (nq, v_in)]
    offsets = [0, *itertools.accumulate(r * c for r, c in shapes)]
    outs = {"A": (size, size), "B": (size, m), "C": (p, size), "D": (p, m)}
    lin = {k: np.zeros((offsets[-1], *shape)) for k, shape in outs.items()}
    const = {"A": np.zeros(outs["A"]), "B": np.zeros(outs["B"]), "C": np.zeros(outs["C"]),
             "D": d11.copy()}
    const["A"][:nr, :nr] = a_r
    const["B"][:nr] = b1
    const["C"][:, :nr] = c1
    r_, v_ = slice(0, nr), slice(nr, size)
    eye_v = np.eye(nv)
    # (output, rows, cols, which entries of the varying blocks, X, Y): X V Y at [rows, cols]
    terms = [("A", r_, r_, 3, b2, c2), ("A", r_, v_, 2, b2, eye_v), ("A", v_, r_, 1, eye_v, c2),
             ("A", v_, v_, 0, eye_v, eye_v), ("B", r_, slice(None), 3, b2, d21),
             ("B", v_, slice(None), 1, eye_v, d21), ("C", slice(None), r_, 3, d12, c2),
             ("C", slice(None), v_, 2, d12, eye_v), ("D", slice(None), slice(None), 3, d12, d21)]
    for out, rows, cols, which, x, y in terms:
        rows_v, cols_v = shapes[which]
        block = (x.T[:, None, :, None] * y[None, :, None, :]).reshape(rows_v * cols_v,
                                                                      x.shape[0], y.shape[1])
        lin[out][offsets[which]:offsets[which + 1], rows, cols] += block
    lin["A"] = lin["A"][:, order][:, :, order]
    lin["B"], lin["C"] = lin["B"][:, order], lin["C"][:, :, order]
    const["A"] = const["A"][order][:, order]
    const["B"], const["C"] = const["B"][order], const["C"][:, order]
    return _Linear(tuple(lin[k].reshape(offsets[-1], -1) for k in outs),
                   tuple(const[k].reshape(-1) for k in outs), tuple(outs.values()))


def _linear_lft(linear: _Linear, varying: StateSpace) -> tuple[FloatArray, ...]:
    """The N results ``const + θ M``: one BLAS call a matrix, θ cut to the entries that
    differ between the designs (the others folded into the constant)."""
    batch = varying.batch_shape
    n = math.prod(batch)
    theta = np.concatenate([np.reshape(np.broadcast_to(x, (*batch, *x.shape[-2:])),
                                       (n, x.shape[-2] * x.shape[-1]))
                            for x in (varying.A, varying.B, varying.C, varying.D)], axis=1)
    varies = ~np.all(theta == theta[:1], axis=0)
    fixed = theta[0, ~varies]
    theta_v = np.ascontiguousarray(theta[:, varies])
    result = []
    for flat, const, shape in zip(linear.maps, linear.const, linear.shapes, strict=True):
        value = theta_v @ flat[varies]
        value += const + fixed @ flat[~varies]
        result.append(value.reshape(*batch, *shape))
    return tuple(result)


_SHARED: BoundedCache[tuple[object, ...], tuple[StateSpace, _Linear | None]] = (
    BoundedCache(16))
"""The joined shared blocks (and their linear map) of the last few wirings whose shared
blocks are one system: the chunks of a sweep meet the same ones again and again."""


def _lft(rest: StateSpace, varying: StateSpace, v_in: int) -> StateSpace:
    """``rest`` with its last inputs fed by ``varying``'s outputs and its last ``v_in``
    outputs feeding ``varying``'s inputs; states (rest, varying)."""
    nq = varying.D.shape[-2]
    nr = rest.n_states
    a_r, b_r, c_r, d_r = rest.A, rest.B, rest.C, rest.D
    b1, b2 = b_r[..., :, :-nq], b_r[..., :, -nq:] if nq else b_r[..., :, :0]
    c1, c2 = c_r[..., :-v_in, :], c_r[..., -v_in:, :]
    d11, d12 = d_r[..., :-v_in, :-nq], d_r[..., :-v_in, -nq:]
    d21, d22 = d_r[..., -v_in:, :-nq], d_r[..., -v_in:, -nq:]
    av, bv, cv, dv = varying.A, varying.B, varying.C, varying.D
    if np.any(d22):  # v_in reads v_out directly: G = (I − D_v D_22)⁻¹
        g = _feedback_gain(dv, d22, varying.outputs)
        gd, gc = _mm(g, dv), _mm(g, cv)
    else:
        gd, gc = dv, cv
    # v_out = G C_v x_v + G D_v (C_2 x_r + D_21 w);  v_in = C_2 x_r + D_21 w + D_22 v_out;
    # every product left to right, as the loops were written by hand before
    batch = np.broadcast_shapes(rest.batch_shape, varying.batch_shape)
    nv = varying.n_states
    size = nr + nv
    through = bool(np.any(gd))        # the varying blocks' feedthrough (none: a plant)
    looped = bool(np.any(d22))        # v_in reading v_out directly
    a = np.empty((*batch, size, size))
    b = np.empty((*batch, size, b1.shape[-1]))
    c = np.empty((*batch, c1.shape[-2], size))
    a[..., :nr, nr:] = _mm(b2, gc)
    c[..., :, nr:] = _mm(d12, gc)
    a[..., nr:, :nr] = _mm(bv, c2)
    b[..., nr:, :] = _mm(bv, d21)
    a[..., nr:, nr:] = av + _mm(_mm(bv, d22), gc) if looped else av
    if through:
        b2gd, d12gd = _mm(b2, gd), _mm(d12, gd)
        a[..., :nr, :nr] = a_r + _mm(b2gd, c2)
        b[..., :nr, :] = b1 + _mm(b2gd, d21)
        c[..., :, :nr] = c1 + _mm(d12gd, c2)
        d = d11 + _mm(d12gd, d21)
        if looped:
            bvgd = _mm(_mm(bv, d22), gd)
            a[..., nr:, :nr] += _mm(bvgd, c2)
            b[..., nr:, :] += _mm(bvgd, d21)
    else:
        a[..., :nr, :nr] = a_r
        b[..., :nr, :] = b1
        c[..., :, :nr] = c1
        d = d11
    d = np.broadcast_to(d, (*batch, *d11.shape[-2:]))
    return StateSpace(a, b, c, d, dt=rest.dt, inputs=(), outputs=(), states=())


def interconnect(
    blocks: Sequence[StateSpace],
    connections: Mapping[str, Terms] | None = None,
    *,
    inputs: Sequence[str],
    outputs: Sequence[str],
) -> StateSpace:
    """The blocks wired by signal name, with the external inputs and outputs chosen by name.

    Parameters
    ----------
    blocks : sequence of StateSpace
        The blocks, each with named inputs and outputs (no output name twice), all
        continuous or all sampled at one ``dt`` (s); batch shapes that broadcast.
    connections : mapping of str to str or sequence of str, optional
        Signals defined as signed sums of block outputs and external inputs
        (``{"e_x": ("x_ref", "-x_m")}``); a block input reads the signal of its name.
    inputs : sequence of str
        The external inputs, in order: names that no block outputs.
    outputs : sequence of str
        The external outputs, in order: any signal (a block output, an external input,
        or a connection's sum, which a block input may read).

    Returns
    -------
    StateSpace
        Inputs ``inputs``, outputs ``outputs``, the blocks' states, batch shape the
        broadcast of the blocks'.

    Raises
    ------
    InputError
        A block input or output that reads no signal, a name given twice, blocks of
        different sample times, or a singular algebraic loop.

    Examples
    --------
    >>> from stagedecouple.model.lti import realize
    >>> plant = realize([1.0], [1.0, 1.0]).with_signals(("u",), ("y",))
    >>> gain = realize([4.0], [1.0]).with_signals(("e",), ("u",))
    >>> loop = interconnect([plant, gain], {"e": ("r", "-y")}, inputs=["r"], outputs=["y", "e"])
    >>> loop.A, loop.evaluate([0.0])[:, 0, 0]          # 4 / (s + 5) and 1 − 4 / 5 at s = 0
    (array([[-5.]]), array([0.8+0.j, 0.2+0.j]))
    >>> gains = realize([[1.0], [4.0]], [1.0]).with_signals(("e",), ("u",))   # two designs
    >>> interconnect([plant, gains], {"e": ("r", "-y")}, inputs=["r"], outputs=["y"]).A[:, 0, 0]
    array([-2., -5.])
    """
    blocks = list(blocks)
    if not blocks:
        raise InputError("interconnect: no blocks")
    inputs, outputs = tuple(inputs), tuple(outputs)
    connections = dict(connections or {})
    for k, blk in enumerate(blocks):
        if len(blk.inputs) != blk.B.shape[-1] or len(blk.outputs) != blk.C.shape[-2]:
            raise InputError(f"interconnect: block {k} must name its {blk.B.shape[-1]} input(s) "
                             f"and {blk.C.shape[-2]} output(s) (StateSpace.with_signals)")
    try:
        batch = np.broadcast_shapes(*(b.batch_shape for b in blocks))
    except ValueError:
        raise InputError("interconnect: the blocks' batch shapes do not broadcast: "
                         f"{[b.batch_shape for b in blocks]}") from None
    varying = [b for b in blocks if b.batch_shape == batch]
    shared = [b for b in blocks if b.batch_shape != batch]
    if not shared or not varying:
        return _connect(blocks, connections, inputs, outputs)
    _sample_time(blocks)
    # step 1: the shared blocks, with the varying blocks' outputs as inputs and the signals
    # their inputs read as outputs (checked against the flat wiring first: same messages)
    sums = tuple((k, _terms(k, v)) for k, v in connections.items())
    _wiring(tuple((b.inputs, b.outputs) for b in blocks), sums, inputs, outputs)
    v_outs = tuple(name for b in varying for name in b.outputs)
    v_ins = tuple(name for b in varying for name in b.inputs)
    # the states back in block order (a free slice when the varying blocks come first)
    owner = [k for k, blk in enumerate(blocks) for _ in range(blk.n_states)]
    order = np.argsort([k for k in owner if blocks[k].batch_shape != batch]
                       + [k for k in owner if blocks[k].batch_shape == batch], kind="stable")
    nv, nq = sum(b.n_states for b in varying), len(v_outs)
    one = all(math.prod(b.batch_shape) == 1 and len(b.batch_shape) <= len(batch)
              for b in shared)
    key: tuple[object, ...] | None = None
    if one:  # the shared blocks are one system: joined (and mapped) once, kept
        key = (tuple((b.inputs, b.outputs, b.A.shape, b.B.shape, b.C.shape, b.A.tobytes(),
                      b.B.tobytes(), b.C.tobytes(), b.D.tobytes()) for b in shared),
               tuple((b.inputs, b.outputs, b.n_states) for b in varying),
               sums, inputs, outputs,
               blocks[0].dt, order.tobytes())
    kept = _SHARED.get(key) if key is not None else None
    if kept is None:
        rest = _connect(shared, connections, inputs + v_outs, outputs + v_ins)
        linear = None
        if one and not np.any(rest.D[..., rest.D.shape[-2] - len(v_ins):,
                                     rest.D.shape[-1] - nq:]):
            linear = _linear_map(rest, nv, nq, len(v_ins), order)
        kept = (rest, linear)
        if key is not None:
            _SHARED.put(key, kept)
    rest, linear = kept
    # step 2: the varying blocks side by side, then the feedback between them and the rest
    if len(varying) == 1:
        inner = varying[0]
    else:
        a, b, c, d = _block_diagonal(varying, batch)
        inner = StateSpace(a, b, c, d, dt=varying[0].dt, inputs=v_ins, outputs=v_outs)
    if linear is not None:
        a, b, c, d = _linear_lft(linear, inner)
        return StateSpace(a, b, c, d, dt=rest.dt, inputs=inputs, outputs=outputs,
                          states=_state_names(blocks))
    closed = _lft(rest, inner, len(v_ins))
    a, b, c = closed.A, closed.B, closed.C
    if np.any(order != np.arange(order.size)):
        a, b, c = a[..., order, :][..., :, order], b[..., order, :], c[..., :, order]
    return StateSpace(a, b, c, closed.D, dt=rest.dt, inputs=inputs, outputs=outputs,
                      states=_state_names(blocks))
