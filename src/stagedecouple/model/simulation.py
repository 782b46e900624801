"""Sampled systems driven from rest, by blocks of samples: ``y = lsim(system, u)``.

``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``, ``x[0] = 0``, for a stack of
systems at once. A loop over the samples pays Python's overhead at every sample (a
measurement record is tens of thousands). Here the samples go in blocks of ``L``
(:func:`block_length`): within a block ``b`` starting at sample ``k0``,

.. math::

    y[k_0 + i] = C A^i x[k_0] + D u[k_0 + i] + \\sum_{j < i} C A^{i-1-j} B\\, u[k_0 + j],

a block-Toeplitz product of the Markov parameters ``C A^m B`` with the block's inputs
(one matrix product for all blocks) plus the free response from the block's start;
the starts follow from block to block, ``x[k_0 + L] = A^L x[k_0] + Σ_j A^{L-1-j} B
u[k_0 + j]``, by a prefix scan over the blocks (``log₂(K/L)`` products: no Python loop
over samples or blocks). The numbers are the sample loop's to rounding, the sums in
another order: within about 1e-14 of each output's peak for the toolkit's loops
(``tests/test_simulation.py``; 1.2e-14 over 40,000 samples with 5 Hz poles against a
long-double reference). Strongly non-normal slow modes lose more (a nearly repeated pair
at ``|z| = 0.99999`` over 20,000 samples: 8e-10, the sample loop 1e-12).

Where it is built (``pip install`` compiles it), the compiled sample loop
``stagedecouple.model._simkernel`` runs instead: the loop over the samples itself, in
C, several systems in the lanes of a vector, so the sample loop's numbers (to the
rounding of fused multiply-adds) at 2.4–3.5× the speed of the blocks on the toolkit's
stacks of loops, and theirs on one loop alone (``benchmarks/bench_simulation.py``). The
blocks stay, the path where it is not built, and the tests hold the two to each other.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._compiled import extension
from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace

__all__ = ["block_length", "simulate_from_rest", "simulate_signals"]

def block_length(outputs: int, inputs: int) -> int:
    """Samples a block: 16 for at most 8 output–input pairs, else 8.

    A block of ``L`` samples costs ``2 L p m`` flops a sample in its Toeplitz
    product, and every block a few products of its own (its start, its free
    response, the scan), so short blocks for many outputs and inputs. Measured on
    the toolkit's loops (9–13 states, 1 to 10⁴ systems, 2,000–60,000 samples):
    one output of two inputs ran fastest at 16, seven outputs of six inputs at 8
    (within 10 % of the best at every size tried).

    Parameters
    ----------
    outputs, inputs : int
        The systems' outputs ``p`` and inputs ``m``.

    Returns
    -------
    int

    Examples
    --------
    >>> block_length(1, 2), block_length(7, 6)
    (16, 8)
    """
    return 16 if outputs * inputs <= 8 else 8


def simulate_from_rest(system: StateSpace, inputs: ArrayLike) -> FloatArray:
    """Outputs of sampled systems from rest, ``[..., out, K]``, for inputs ``[..., in, K]``.

    Parameters
    ----------
    system : StateSpace
        Sampled (``dt`` set); a single system or a stack, batch shape ``S``.
    inputs : array_like, shape S + (in, K)
        Input samples, in the inputs' units.

    Returns
    -------
    ndarray, shape S + (out, K)

    Notes
    -----
    The systems must be stable, as every caller checks first: the block starts use
    powers ``A^(L 2^j)``, which overflow for an unstable mode even where the inputs do
    not reach it (the sample loop would stay finite there).

    Examples
    --------
    >>> s = StateSpace(np.array([[0.5]]), np.eye(1), np.eye(1), np.zeros((1, 1)), dt=1.0)
    >>> simulate_from_rest(s, np.ones((1, 4)))
    array([[0.  , 1.  , 1.5 , 1.75]])
    """
    if system.dt is None:
        raise InputError("simulating from rest needs a sampled (discrete-time) system")
    u = np.asarray(inputs, dtype=float)
    batch = system.batch_shape
    n, m, p = system.n_states, system.B.shape[-1], system.C.shape[-2]
    if u.ndim != len(batch) + 2 or u.shape[:-1] != (*batch, m):
        raise InputError(f"inputs must be shaped {(*batch, m, 'K')}, got {u.shape}")
    k = u.shape[-1]
    if k == 0 or n == 0:  # no samples, or a pure gain
        return np.asarray(system.D @ u, dtype=float)
    a, b, c, d = (np.broadcast_to(x, (*batch, *x.shape[-2:])).reshape(-1, *x.shape[-2:])
                  for x in (system.A, system.B, system.C, system.D))  # B, C, D may be shared
    module = compiled_loop()
    if module is None:
        y = _blocks(a, b, c, d, u.reshape(-1, m, k), n, m, p, k)
    else:
        y = _sample_loop(module, a, b, c, d, u.reshape(-1, m, k))
    return y.reshape(*batch, p, k)


def simulate_signals(system: StateSpace, inputs: Mapping[str, ArrayLike],
                     outputs: Sequence[str] | None = None) -> dict[str, FloatArray]:
    """Named outputs of sampled systems from rest, for named inputs (:func:`simulate_from_rest`).

    The system's signals go by its names (:attr:`StateSpace.inputs`,
    :attr:`StateSpace.outputs`), any number of each: the inputs not given are zero, and
    only the outputs asked for are computed (the rows of ``C`` and ``D`` are picked by
    name once, before the samples run).

    Parameters
    ----------
    system : StateSpace
        Sampled, with named inputs and outputs; a single system or a stack, batch shape ``S``.
    inputs : mapping of str to array_like
        Input name to its samples, shape ``S + (K,)`` (or broadcastable to it), in the
        input's unit; every array the same number of samples ``K``.
    outputs : sequence of str, optional
        The outputs wanted, by name (default all, in the system's order).

    Returns
    -------
    dict of str to ndarray
        Output name to its samples, shape ``S + (K,)``.

    Raises
    ------
    InputError
        An input or output the system does not have, or no input given.

    Examples
    --------
    >>> s = StateSpace(np.array([[0.5]]), np.array([[1.0, 2.0]]), np.array([[1.0], [2.0]]),
    ...                np.zeros((2, 2)), dt=1.0, inputs=("u", "v"), outputs=("y", "z"))
    >>> simulate_signals(s, {"v": np.ones(4)}, outputs=["z"])
    {'z': array([0., 4., 6., 7.])}
    """
    names_in, names_out = system.inputs, system.outputs
    if not names_in or not names_out:
        raise InputError("simulating by name needs a system with named inputs and outputs")
    unknown = [name for name in inputs if name not in names_in]
    if unknown:
        raise InputError(f"unknown input {unknown[0]!r}; the system's inputs are "
                         f"{', '.join(names_in)}")
    wanted = tuple(names_out if outputs is None else outputs)
    missing = [name for name in wanted if name not in names_out]
    if missing:
        raise InputError(f"unknown output {missing[0]!r}; the system's outputs are "
                         f"{', '.join(names_out)}")
    if not inputs:
        raise InputError("simulating needs at least one input's samples")
    given = [name for name in names_in if name in inputs]
    cols = [names_in.index(name) for name in given]
    rows = [names_out.index(name) for name in wanted]
    batch = system.batch_shape
    arrays = [np.asarray(inputs[name], dtype=float) for name in given]
    k = arrays[0].shape[-1]
    u = np.stack([np.broadcast_to(x, (*batch, k)) for x in arrays], axis=-2)
    sub = StateSpace(system.A, system.B[..., cols], system.C[..., rows, :],
                     system.D[..., rows, :][..., cols], dt=system.dt,
                     inputs=tuple(given), outputs=wanted)
    y = simulate_from_rest(sub, u)
    return {name: y[..., r, :] for r, name in enumerate(wanted)}


def compiled_loop() -> Any | None:
    """The compiled sample loop (``stagedecouple.model._simkernel``), or None if not built.

    Examples
    --------
    >>> compiled_loop() is None or hasattr(compiled_loop(), "simulate")
    True
    """
    return extension("model._simkernel")


def _sample_loop(module: Any, a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray,
                 u: FloatArray, target: str | None = None) -> FloatArray:
    """``[N, p, K]`` outputs of the compiled sample loop; ``target`` a narrower unit
    (``"baseline"``) than the widest this CPU runs (the tests compare them)."""
    n_sys, n, m = b.shape
    p, k = c.shape[1], u.shape[-1]
    y = np.empty((n_sys, p, k))
    f64 = np.float64
    module.simulate(*(np.ascontiguousarray(x, dtype=f64) for x in (a, b, c, d, u)), y,
                    n_sys, n, m, p, k, *(() if target is None else (target,)))
    return y


def _blocks(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray, u: FloatArray,
            n: int, m: int, p: int, k: int) -> FloatArray:
    """:func:`simulate_from_rest` of ``N`` systems, ``[N, p, K]``."""
    n_sys = a.shape[0]
    length = max(1, min(block_length(p, m), k))
    n_blocks = -(-k // length)
    # powers[i] = A^i, i = 0 .. L
    powers = np.empty((length + 1, n_sys, n, n))
    powers[0] = np.eye(n)
    for i in range(length):
        powers[i + 1] = powers[i] @ a
    kicks = powers[:length] @ b[None]                    # A^i B, [L, N, n, m]
    markov = c[None] @ kicks                             # C A^i B, [L, N, p, m]
    # one block's inputs (input s, sample j) to its forced outputs (sample i, output r):
    # C A^(i-1-j) B for j < i, D for j = i; [N, m L, L p]
    lag = np.subtract.outer(np.arange(length), np.arange(length)) - 1   # [i, j]: i − 1 − j
    toeplitz = np.where((lag >= 0)[:, :, None, None, None],
                        markov[np.maximum(lag, 0)], 0.0)  # [i, j, N, p, m]
    toeplitz[np.arange(length), np.arange(length)] = d[None]
    toeplitz = toeplitz.transpose(2, 4, 1, 0, 3).reshape(n_sys, m * length, length * p)
    padded = np.zeros((n_sys, m, n_blocks * length))
    padded[..., :k] = u
    blocks = padded.reshape(n_sys, m, n_blocks, length).transpose(0, 2, 1, 3).reshape(
        n_sys, n_blocks, m * length)                     # [N, B, m L]
    y = blocks @ toeplitz                                # the forced outputs, [N, B, L p]
    if n_blocks > 1:
        # the block starts: x_{b+1} = A^L x_b + g_b with g_b = Σ_j A^(L-1-j) B u_b[j]
        gains = kicks[::-1].transpose(1, 3, 0, 2).reshape(n_sys, m * length, n)
        free = (c[None] @ powers[:length]).transpose(1, 3, 0, 2).reshape(
            n_sys, n, length * p)                        # C A^i, [N, n, L p]
        starts = np.zeros((n_sys, n_blocks, n))
        starts[:, 1:] = _prefix_states(powers[length], (blocks @ gains)[:, :-1])
        y += starts @ free
    y = y.reshape(n_sys, n_blocks, length, p).transpose(0, 3, 1, 2)
    return np.ascontiguousarray(y.reshape(n_sys, p, n_blocks * length)[..., :k])


def _prefix_states(jump: FloatArray, drive: FloatArray) -> FloatArray:
    """``z_q = Σ_{r ≤ q} J^(q−r) g_r`` for ``g`` ``[N, Q, n]``: the states after each block.

    A prefix scan (Hillis and Steele) in ``⌈log₂ Q⌉`` products: after the step with
    offset ``h`` each ``z_q`` holds the last ``2h`` terms, ``z_q += J^h z_(q−h)``, and
    ``J^h`` is squared.
    """
    z = drive.copy()
    power = jump.swapaxes(-1, -2)                        # (J^h)ᵀ: rows times it
    h = 1
    while h < z.shape[1]:
        z[:, h:] = z[:, h:] + z[:, :-h] @ power
        power = power @ power
        h *= 2
    return z
