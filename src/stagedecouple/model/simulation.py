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
u[k_0 + j]``, the only loop (``K/L`` steps). The numbers are the sample loop's to
rounding (the sums are in another order: within about 1e-14 of each output's peak,
``tests/test_simulation.py``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace

__all__ = ["block_length", "simulate_from_rest"]

STEP_COST_FLOPS = 2.4e5
"""What one step of the loop over blocks costs (about 8 µs of Python), in flops of the
block products (at about 30 GFLOP/s): the balance that sets the block length."""


def block_length(n_systems: int, outputs: int, inputs: int) -> int:
    """Samples a block: a power of two from 4 to 64 near ``√(STEP_COST / (2 N p m))``.

    A block of ``L`` samples costs ``2 L p m`` flops a sample and system in its
    products and one Python step for every ``L`` samples of all ``N`` systems, so the
    sum is least near ``L = √(STEP_COST / (2 N p m))``: long blocks for one system
    (a measurement record), short ones for a stack.

    Parameters
    ----------
    n_systems : int
        Systems simulated at once, ``N``.
    outputs, inputs : int
        Their outputs ``p`` and inputs ``m``.

    Returns
    -------
    int

    Examples
    --------
    >>> block_length(1, 7, 6), block_length(32, 7, 6)
    (64, 8)
    """
    best = np.sqrt(STEP_COST_FLOPS / (2.0 * n_systems * outputs * inputs))
    return int(2 ** np.clip(np.round(np.log2(max(best, 1.0))), 2, 6))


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
    a, b, c, d = (x.reshape(-1, *x.shape[-2:]) for x in
                  (system.A, system.B, system.C, system.D))
    y = _blocks(a, b, c, d, u.reshape(-1, m, k), n, m, p, k)
    return y.reshape(*batch, p, k)


def _blocks(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray, u: FloatArray,
            n: int, m: int, p: int, k: int) -> FloatArray:
    """:func:`simulate_from_rest` of ``N`` systems, ``[N, p, K]``."""
    n_sys = a.shape[0]
    length = max(1, min(block_length(n_sys, p, m), k))
    n_blocks = -(-k // length)
    # powers[i] = A^i, i = 0 .. L
    powers = np.empty((length + 1, n_sys, n, n))
    powers[0] = np.eye(n)
    for i in range(length):
        powers[i + 1] = powers[i] @ a
    free = c[None] @ powers[:length]                     # C A^i, [L, N, p, n]
    kicks = powers[:length] @ b[None]                    # A^i B, [L, N, n, m]
    markov = c[None] @ kicks                             # C A^i B, [L, N, p, m]
    # the block-Toeplitz map of one block's inputs to its forced outputs, [N, L p, L m]
    lag = np.subtract.outer(np.arange(length), np.arange(length)) - 1   # i − 1 − j
    toeplitz = np.where((lag >= 0)[:, :, None, None, None],
                        markov[np.maximum(lag, 0)], 0.0)  # [L, L, N, p, m]
    toeplitz[np.arange(length), np.arange(length)] = d[None]
    toeplitz = toeplitz.transpose(2, 0, 3, 1, 4).reshape(n_sys, length * p, length * m)
    padded = np.zeros((n_sys, m, n_blocks * length))
    padded[..., :k] = u
    blocks = padded.reshape(n_sys, m, n_blocks, length).transpose(0, 3, 1, 2).reshape(
        n_sys, length * m, n_blocks)                     # [N, L m, B]: sample i, input j
    forced = toeplitz @ blocks                           # [N, L p, B]
    # the block starts: x_{b+1} = A^L x_b + [A^{L-1} B … B] u_b
    carry = kicks[::-1].transpose(1, 2, 0, 3).reshape(n_sys, n, length * m) @ blocks
    jump = powers[length]
    starts = np.empty((n_blocks, n_sys, n))
    starts[0] = 0.0
    for q in range(n_blocks - 1):
        starts[q + 1] = np.einsum("nij,nj->ni", jump, starts[q]) + carry[:, :, q]
    free_all = free.transpose(1, 0, 2, 3).reshape(n_sys, length * p, n)
    y = forced + free_all @ starts.transpose(1, 2, 0)    # [N, L p, B]
    y = y.reshape(n_sys, length, p, n_blocks).transpose(0, 2, 3, 1)
    return np.ascontiguousarray(y.reshape(n_sys, p, n_blocks * length)[..., :k])
