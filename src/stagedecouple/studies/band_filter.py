r"""The estimator's band limit: a state-variable filter of sampled signals, as if continuous.

The regressions of :mod:`stagedecouple.studies.cog_estimator` hold for continuous
signals, and for any linear filter applied to all of them alike. ẍ_m and θ̈ are
not measured, so every signal passes one state-variable filter

    F(s) = λⁿ / (s + λ)ⁿ,

and the regressions use ``F u``, ``s F u`` and ``s² F u`` (n ≥ 3, so ``s² F`` is
strictly proper and rolls off). What the filter sees between samples decides how
it is sampled:

* a **command** is held by the zero-order hold: filtering it with the ZOH
  discretization of F is exact (``hold="zoh"``);
* a **sensor** is a sample of a continuous motion. Taking it linear between
  samples (``hold="foh"``, the first-order hold) errs by ``O((ωT)²)``: at 10 kHz
  and a 30 Hz band that is a bias of 1e-5 relative on the CoG height.
  :func:`intersample_correction` puts the motion between samples back from a
  model of the plant: on each sample interval the plant's state moves under the
  held command by its own equations, so the exact filter input over the interval
  is a linear map of the state at its start and the held command. The sensors give
  the positions; the velocity at a sample is the one that takes the model to the
  next sample's positions under the held command. The correction is the exact
  filter input minus what the first-order hold assumed: exact with the true model,
  and its error is the model's error times the correction. In the estimator the
  nominal model (some entries 25 % off) takes the noiseless bias on L_g2 at 10 kHz
  from 1.2e-5 to 2.4e-6, and the estimate the corrected window gives, used once
  more, to the prior's pull (tests/test_cog_estimator.py).

The filter is a chain of n first-order lags ``λ/(s + λ)`` (states ``z_1 … z_n``,
``z_n = F u``), so every state has the signal's size; ``s F u = λ (z_{n−1} − z_n)``
and ``s² F u = λ² (z_{n−2} − 2 z_{n−1} + z_n)``. It is evaluated state by state,
each a first-order section (:func:`lag`, scipy.signal.lfilter's section) driven by the states
before it: a transfer function of n coinciding poles near 1 would lose digits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._checks import integer, positive
from stagedecouple._compiled import extension
from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.expm import expm
from stagedecouple.model.lti import StateSpace

__all__ = ["BandLimit", "Hold", "filter_bank", "intersample_correction", "lagged_filter_bank"]

Hold = Literal["zoh", "foh"]
"""What a sampled signal does between samples: held (a command) or linear (a sensor)."""


@dataclass(frozen=True)
class BandLimit:
    """The state-variable filter ``F(s) = λⁿ/(s + λ)ⁿ``.

    Parameters
    ----------
    filter_hz : float
        λ/2π, Hz.
    order : int
        n, 3 to 8 (``s² F`` must be strictly proper).

    Examples
    --------
    >>> BandLimit(30.0).order
    4
    """

    filter_hz: float
    order: int = 4

    def __post_init__(self) -> None:
        positive("filter_hz", self.filter_hz)
        integer("order", self.order, low=3, high=8)

    @property
    def rate(self) -> float:
        """λ, rad/s."""
        return 2.0 * math.pi * self.filter_hz

    def chain(self) -> tuple[FloatArray, FloatArray]:
        """The continuous chain of lags, ``ż = A z + b u``: ``(A, b)``.

        Examples
        --------
        >>> a, b = BandLimit(1.0 / (2.0 * math.pi), 3).chain()
        >>> a
        array([[-1.,  0.,  0.],
               [ 1., -1.,  0.],
               [ 0.,  1., -1.]])
        """
        n, lam = self.order, self.rate
        b = np.zeros(n)
        b[0] = lam
        return -lam * np.eye(n) + lam * np.eye(n, k=-1), b

    def outputs(self) -> FloatArray:
        """The rows giving ``(F u, s F u, s² F u)`` from the chain's states, ``[3, n]``.

        Examples
        --------
        >>> BandLimit(1.0 / (2.0 * math.pi), 3).outputs()
        array([[ 0.,  0.,  1.],
               [ 0.,  1., -1.],
               [ 1., -2.,  1.]])
        """
        n, lam = self.order, self.rate
        c = np.zeros((3, n))
        c[0, n - 1] = 1.0
        c[1, n - 2:] = lam * np.array([1.0, -1.0])
        c[2, n - 3:] = lam**2 * np.array([1.0, -2.0, 1.0])
        return c

    def sampled(self, dt: float, hold: Hold) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Φ, g0, g1)`` of ``z[k+1] = Φ z[k] + g0 u[k] + g1 (u[k+1] − u[k])``.

        ``g1 = 0`` for the zero-order hold; the first-order hold's ``g1`` takes u
        linear between samples.

        Parameters
        ----------
        dt : float
            The sample time, s.
        hold : {"zoh", "foh"}
            What the signal does between samples.

        Examples
        --------
        >>> phi, g0, g1 = BandLimit(30.0).sampled(1e-4, "zoh")
        >>> float(phi[0, 0]) == math.exp(-2 * math.pi * 30.0 * 1e-4), float(g1.max())
        (True, 0.0)
        """
        if hold not in ("zoh", "foh"):
            raise InputError(f"hold must be 'zoh' or 'foh', got {hold!r}")
        n = self.order
        a, b = self.chain()
        aug = np.zeros((n + 2, n + 2))
        aug[:n, :n] = a * dt
        aug[:n, n] = b * dt
        aug[n, n + 1] = 1.0
        e = expm(aug)
        phi, g0, g1 = e[:n, :n], e[:n, n], e[:n, n + 1]
        return phi, g0, (np.zeros(n) if hold == "zoh" else g1)


def _outputs_of_states(band: BandLimit, states: dict[int, FloatArray]) -> FloatArray:
    """``(F u, s F u, s² F u)``, ``[..., 3, K]``, from the chain's last three states."""
    n = band.order
    last = np.stack([states[n - 2], states[n - 1], states[n]], axis=-2)  # [..., 3, K]
    return np.asarray(band.outputs()[:, n - 3:] @ last, dtype=float)


def filter_bank(x: ArrayLike, dt: float, band: BandLimit, hold: Hold) -> FloatArray:
    """``(F x, s F x, s² F x)`` of sampled signals, ``[..., 3, K]``; filters start at rest.

    ``hold="zoh"`` for a held command (exact), ``"foh"`` for a sampled sensor
    signal (linear between samples; :func:`intersample_correction` adds what
    that misses). The chain of lags is run state by state, each a first-order
    section (:func:`_chain_response`).

    Parameters
    ----------
    x : array_like, shape (..., K)
        The samples, any unit.
    dt : float
        The sample time, s.
    band : BandLimit
        The filter.
    hold : {"zoh", "foh"}
        What the signal does between samples.

    Examples
    --------
    >>> y = filter_bank(np.ones(20001), 1e-4, BandLimit(30.0), "zoh")  # a unit step, 2 s
    >>> np.round(y[:, -1], 6) + 0.0                                    # F → 1, sF, s²F → 0
    array([1., 0., 0.])
    """
    data = np.asarray(x, dtype=float)
    phi, g0, g1 = band.sampled(dt, hold)
    # z[k] = Φ z[k−1] + g0 x[k−1] + g1 (x[k] − x[k−1]), at rest before the record (x[−1] = 0);
    # the chain's response e[k+1] = Φ e[k] + r[k] to r[k] = that drive is z[k] = e[k+1]
    before = np.concatenate([np.zeros((*data.shape[:-1], 1)), data[..., :-1]], axis=-1)
    drive = g0[:, None] * before[..., None, :] + g1[:, None] * (data - before)[..., None, :]
    drive = np.concatenate([drive, np.zeros((*drive.shape[:-1], 1))], axis=-1)
    states = {j: z[..., 1:] for j, z in _chain_response(phi, drive).items()}
    return _outputs_of_states(band, states)


def lagged_filter_bank(x: ArrayLike, dt: float, band: BandLimit, lag_hz: float) -> FloatArray:
    """``(F d, s F d, s² F d)`` of ``d = ω/(s + ω) x``, x held (a command through a lag).

    What an actuator with a first-order lag delivers of a held command is no
    longer held: between samples it moves exponentially towards the command.
    One matrix exponential of the lag and the chain of lags gives, exactly, the
    chain's drive on each interval from the lag's state ``d[k]`` (itself a
    first-order section) and the held ``x[k]``; the chain then runs as in
    :func:`filter_bank`. As ``lag_hz`` grows this tends to ``filter_bank(x, dt,
    band, "zoh")``.

    Parameters
    ----------
    x : array_like, shape (..., K)
        The held samples, any unit.
    dt : float
        The sample time, s.
    band : BandLimit
        The filter.
    lag_hz : float
        ω/2π, the lag's corner, Hz.

    Examples
    --------
    >>> band = BandLimit(30.0)
    >>> step = np.ones(4001)
    >>> held = filter_bank(step, 1e-4, band, "zoh")
    >>> late = lagged_filter_bank(step, 1e-4, band, 200.0)
    >>> bool(np.max(np.abs(late - held)) < 0.2 * np.max(np.abs(held)))
    True
    >>> bool(late[0, 50] < held[0, 50])                # the lagged force comes later
    True
    """
    positive("lag_hz", lag_hz)
    data = np.asarray(x, dtype=float)
    n = band.order
    w = 2.0 * math.pi * lag_hz
    a_f, b_f = band.chain()
    aug = np.zeros((n + 2, n + 2))       # states: d, z_1 … z_n, the held x
    aug[0, 0], aug[0, n + 1] = -w, w
    aug[1:n + 1, 0] = b_f
    aug[1:n + 1, 1:n + 1] = a_f
    e = expm(aug * dt)
    phi, gamma_d, gamma_x = e[1:n + 1, 1:n + 1], e[1:n + 1, 0], e[1:n + 1, n + 1]
    p = float(e[0, 0])
    d = lag((1.0 - p) * data, p)                    # d[k] = p d[k−1] + (1 − p) x[k−1]
    zero = np.zeros((*data.shape[:-1], 1))
    x_before = np.concatenate([zero, data[..., :-1]], axis=-1)
    d_before = np.concatenate([zero, d[..., :-1]], axis=-1)
    drive = gamma_d[:, None] * d_before[..., None, :] + gamma_x[:, None] * x_before[..., None, :]
    drive = np.concatenate([drive, np.zeros((*drive.shape[:-1], 1))], axis=-1)
    states = {j: z[..., 1:] for j, z in _chain_response(phi, drive).items()}
    return _outputs_of_states(band, states)


def _chain_response(phi: FloatArray, drive: FloatArray) -> dict[int, FloatArray]:
    """States ``e_1 … e_n`` of ``e[k+1] = Φ e[k] + r[k]`` from rest, for r ``[..., n, K]``.

    Φ of a chain of equal lags is lower triangular with the pole p on its
    diagonal, so state j is one first-order section driven by r_j and the states
    before it: n calls of :func:`lag`, vectorized over the batch.
    """
    n = phi.shape[0]
    p = float(phi[0, 0])
    states: dict[int, FloatArray] = {}
    for j in range(n):
        v = drive[..., j, :] + sum((phi[j, i] * states[i + 1] for i in range(j)),
                                   start=np.zeros(drive.shape[:-2] + drive.shape[-1:]))
        states[j + 1] = lag(v, p)
    return states


def lag(v: ArrayLike, p: float, compiled: bool = True) -> FloatArray:
    """``y[k] = p y[k−1] + v[k−1]`` from rest (``y[0] = 0``) along the last axis.

    The first-order section ``scipy.signal.lfilter([0, 1], [1, −p], v)`` computes,
    without importing scipy.signal (1.3 s of CPU, most of it scipy.stats): by the
    compiled loop where it was built (the same operations as lfilter, so the same
    numbers), else in numpy by blocks (:func:`_lag_blocks`, within a few ulps).

    Parameters
    ----------
    v : array_like, shape (..., K)
        The drive.
    p : float
        The pole, ``|p| < 1`` for a stable lag.
    compiled : bool
        False: the numpy path even where the compiled one is built.

    Examples
    --------
    >>> lag([1.0, 0.0, 0.0, 0.0], 0.5)
    array([0.  , 1.  , 0.5 , 0.25])
    """
    data = np.ascontiguousarray(v, dtype=float)
    module = _compiled_lag() if compiled else None
    if module is None or data.size == 0:
        return _lag_blocks(data, p)
    out = np.empty_like(data)
    module.lag(data, data.size // data.shape[-1], data.shape[-1], float(p), out)
    return out


def _compiled_lag() -> Any | None:
    """``stagedecouple.studies._lag``, or None where it was not built."""
    return extension("studies._lag")


LAG_BLOCK = 32
"""Samples a block in :func:`_lag_blocks`."""


def _lag_blocks(v: FloatArray, p: float) -> FloatArray:
    """:func:`lag` in numpy: each block from rest by one product with the powers of p,
    then the blocks' last samples carried in, ``e_q = Σ_(r ≤ q) (p^b)^(q−r) w_q`` of the
    blocks' own last samples ``w``: a lag of pole ``p^b`` over the blocks, by blocks in
    turn (``log_b K`` levels, no matrix larger than ``b × b``)."""
    k = v.shape[-1]
    if k == 0:
        return v.copy()
    b = LAG_BLOCK
    nb = -(-k // b)
    u = np.zeros((*v.shape[:-1], nb * b))
    u[..., 1:k] = v[..., :-1]
    blocks = u.reshape(*v.shape[:-1], nb, b)
    out = blocks @ _powers_below(p, b).T
    if nb > 1:
        last = np.concatenate([out[..., -1], np.zeros((*v.shape[:-1], 1))], axis=-1)
        ends = _lag_blocks(last, p ** b)[..., 1:]          # e_0 … e_(B−1)
        out[..., 1:, :] += ends[..., :-1, None] * p ** np.arange(1.0, b + 1.0)
    return np.asarray(out.reshape(*v.shape[:-1], nb * b)[..., :k])


def _powers_below(p: float, n: int) -> FloatArray:
    """``T[i, j] = p^(i−j)`` for ``j ≤ i``, else 0 (``n × n``)."""
    d = np.subtract.outer(np.arange(n), np.arange(n))
    return np.where(d >= 0, float(p) ** np.maximum(d, 0), 0.0)


def _sampled_states(q: FloatArray, u: FloatArray, a_d: FloatArray, b_d: FloatArray
                    ) -> FloatArray:
    """The plant's state at every sample, ``[..., 2 n_q, K]``, from its positions ``[..., n_q, K]``.

    The velocity at sample k is the one that takes the sampled model from q[k]
    to q[k+1] under the held u[k]: ``A_d[q, v] v[k] = q[k+1] − A_d[q, q] q[k] −
    B_d[q] u[k]`` (exact for the true model; a central difference errs by
    ``O((ωT)²)``, most where the force changes fast, at a step's first samples).
    The last sample's velocity is the model's step from the one before (it
    drives no output of the window).
    """
    n_q = q.shape[-2]
    k = q.shape[-1]
    if k < 2:
        return np.concatenate([q, np.zeros_like(q)], axis=-2)
    rhs = (q[..., 1:] - a_d[..., :n_q, :n_q] @ q[..., :-1]
           - b_d[..., :n_q, :] @ u[..., :-1])
    v = np.linalg.solve(a_d[..., :n_q, n_q:], rhs)  # [..., n_q, K − 1]
    last = (a_d[..., n_q:, :n_q] @ q[..., -2:-1] + a_d[..., n_q:, n_q:] @ v[..., -1:]
            + b_d[..., n_q:, :] @ u[..., -2:-1])
    v, q = np.broadcast_arrays(np.concatenate([v, last], axis=-1), q)
    return np.concatenate([q, v], axis=-2)


def intersample_correction(plant: StateSpace, sensors: ArrayLike, commands: ArrayLike,
                           dt: float, band: BandLimit) -> FloatArray:
    """What the first-order hold misses of the filtered sensors, from a model of the plant.

    Add it to ``filter_bank(sensors, dt, band, "foh")`` for the filter of the
    continuous motion. On the interval from sample k the plant's state x moves
    under the held command u[k]; with ``ẋ = A x + B u``, ``y = C x`` and the
    filter ``ż = A_f z + b_f y``, one matrix exponential of ``[[A, 0, B],
    [b_f C, A_f, 0], [0, 0, 0]]`` gives the exact filter input of the interval,
    ``Γ_x x[k] + Γ_u u[k]``. The first-order hold took ``g0 y[k] + g1 (y[k+1] − y[k])``
    with ``y[k+1] = C (A_d x[k] + B_d u[k])``; the difference drives the chain of
    lags from rest. The positions come from the sensors (``y = C x`` on the
    position states), the velocities from the model: the one that takes it from
    q[k] to q[k+1] under u[k].

    Parameters
    ----------
    plant : StateSpace
        The continuous plant model, states (positions, velocities) with
        ``C = [E, 0]``, any batch shape ``(...)``; see
        :func:`stagedecouple.model.plant.plant_system`.
    sensors : array_like, shape (..., outputs, K)
        The sampled sensors (the plant's outputs), deviations from rest before the window.
    commands : array_like, shape (..., inputs, K)
        The held commands (the plant's inputs).
    dt : float
        The sample time, s.
    band : BandLimit
        The filter.

    Returns
    -------
    ndarray, shape (..., outputs, 3, K)
        The correction of ``(F y, s F y, s² F y)`` for every sensor.

    Examples
    --------
    A unit mass driven by a held force, its position sampled at 1 kHz: the
    correction is the part of ``s² F x`` that the straight lines between samples miss.

    >>> from stagedecouple.model.lti import StateSpace
    >>> mass = StateSpace(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
    ...                   np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    >>> u = np.sin(2 * np.pi * 5 * np.arange(2001) * 1e-3)[None]
    >>> x, v, position = 0.0, 0.0, []
    >>> for f in u[0]:
    ...     position.append(x)
    ...     x, v = x + 1e-3 * v + 0.5e-6 * f, v + 1e-3 * f
    >>> band = BandLimit(30.0)
    >>> c = intersample_correction(mass, np.array([position]), u, 1e-3, band)
    >>> linear = filter_bank(np.array([position]), 1e-3, band, "foh")
    >>> c.shape, bool(np.max(np.abs(c)) < 1e-2 * np.max(np.abs(linear)))
    ((1, 3, 2001), True)
    """
    y = np.asarray(sensors, dtype=float)
    u = np.asarray(commands, dtype=float)
    a, b, c = plant.A, plant.B, plant.C
    batch = plant.batch_shape
    n_x, n_u = b.shape[-2:]
    n_y = c.shape[-2]
    n_q = n_x // 2
    n_f = band.order
    a_f, b_f = band.chain()
    phi, g0, g1 = band.sampled(dt, "foh")
    # one exponential for the plant and a filter on every sensor
    size = n_x + n_y * n_f + n_u
    aug = np.zeros((*batch, size, size))
    aug[..., :n_x, :n_x] = a
    aug[..., :n_x, size - n_u:] = b
    for i in range(n_y):
        rows = slice(n_x + i * n_f, n_x + (i + 1) * n_f)
        aug[..., rows, :n_x] = b_f[:, None] * c[..., i:i + 1, :]
        aug[..., rows, rows] = a_f
    e = expm(aug * dt)  # the stack at once
    a_d, b_d = e[..., :n_x, :n_x], e[..., :n_x, size - n_u:]
    x = _sampled_states(np.linalg.solve(c[..., :, :n_q], y), u, a_d, b_d)
    next_y = c @ (a_d - np.eye(n_x))  # y[k+1] − y[k] = C (A_d − I) x[k] + C B_d u[k]
    next_u = c @ b_d
    out = []
    for i in range(n_y):
        rows = slice(n_x + i * n_f, n_x + (i + 1) * n_f)
        gain_x = (e[..., rows, :n_x] - g0[:, None] * c[..., i:i + 1, :]
                  - g1[:, None] * next_y[..., i:i + 1, :])
        gain_u = e[..., rows, size - n_u:] - g1[:, None] * next_u[..., i:i + 1, :]
        drive = gain_x @ x + gain_u @ u
        out.append(_outputs_of_states(band, _chain_response(phi, drive)))
    return np.stack(out, axis=-3)
