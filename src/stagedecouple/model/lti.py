"""The one state-space type of the toolkit, with an optional batch axis and a sample time.

``StateSpace`` holds ``ẋ = A x + B u, y = C x + D u`` (``dt is None``) or
``x[k+1] = A x[k] + B u[k]`` (``dt`` in seconds). Its arrays may carry leading
batch axes, ``A`` of shape ``(..., n, n)``: N systems of one structure are one
value, and every function here maps the whole stack at once (scipy.signal's
"array in, array out"). The batch of one (``A`` of shape ``(n, n)``) is an
ordinary system; :meth:`StateSpace.to_control` hands it to python-control.

The functions are the ones every loop of the toolkit is built from:

* :func:`realize` — a rational transfer function (biproper or strictly
  proper) in controllable canonical form, the layout of
  :func:`scipy.signal.tf2ss`, for a stack of polynomials;
* :func:`zoh` — zero-order-hold sampling, ``exp([[A, B], [0, 0]] dt)`` of the
  whole stack at once (:func:`stagedecouple.model.expm.expm`);
* :func:`tustin` — the bilinear map, as :func:`scipy.signal.cont2discrete`
  with ``"bilinear"``: ``A_d = (I − A dt/2)⁻¹ (I + A dt/2)``,
  ``B_d = (I − A dt/2)⁻¹ B dt``, ``C_d = C (I − A dt/2)⁻¹``, ``D_d = D + C B_d / 2``;
* :func:`is_stable` and :meth:`StateSpace.poles`;
* :func:`as_state_space` — the one way in from outside: a
  :class:`control.StateSpace` or :class:`control.TransferFunction`
  (continuous or sampled), an object with ``numerator``/``denominator``
  polynomials, or a ``StateSpace``, checked for its shape and sample time.
  :meth:`StateSpace.to_control` is the way out.
"""

from __future__ import annotations

import math
import re
from dataclasses import KW_ONLY, dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.expm import expm

__all__ = ["StateSpace", "as_state_space", "is_stable", "output_delay", "realize", "tustin",
           "zoh"]


@dataclass(frozen=True)
class StateSpace:
    """A linear system, or a stack of them, in state-space form.

    Parameters
    ----------
    A, B, C, D : ndarray
        Shapes ``(..., n, n)``, ``(..., n, m)``, ``(..., p, n)``, ``(..., p, m)``
        with the same leading batch axes (none for a single system).
    dt : float, optional
        Sample time in s; ``None`` in continuous time.
    inputs, outputs, states : tuple of str
        Signal names (SI units), empty when unnamed.

    Examples
    --------
    >>> s = StateSpace(np.array([[-1.0]]), np.eye(1), np.eye(1), np.zeros((1, 1)))
    >>> s.frequency_response([0.0])[0, 0]
    array([1.+0.j])
    >>> zoh(s, 0.1).A.round(4)
    array([[0.9048]])
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    _: KW_ONLY
    dt: float | None = None
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    states: tuple[str, ...] = ()

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The leading batch axes, ``()`` for a single system."""
        return tuple(self.A.shape[:-2])

    @property
    def n_states(self) -> int:
        """The number of states n."""
        return int(self.A.shape[-1])

    def __getitem__(self, index: Any) -> StateSpace:
        """Some systems of a stack (``index`` selects along the batch axes)."""
        return StateSpace(self.A[index], self.B[index], self.C[index], self.D[index], dt=self.dt,
                          inputs=self.inputs, outputs=self.outputs, states=self.states)

    def with_signals(self, inputs: tuple[str, ...], outputs: tuple[str, ...],
                     states: tuple[str, ...] = ()) -> StateSpace:
        """The same matrices with signal names.

        Parameters
        ----------
        inputs : tuple of str
            Names of the inputs, one a column of ``B`` and ``D`` (SI units in the names).
        outputs : tuple of str
            Names of the outputs, one a row of ``C`` and ``D`` (SI units in the names).
        states : tuple of str, optional
            Names of the states (SI units in the names); empty leaves them unnamed.
        """
        return StateSpace(self.A, self.B, self.C, self.D, dt=self.dt, inputs=inputs,
                          outputs=outputs, states=states)

    def columns(self, inputs: slice) -> StateSpace:
        """The system seen from some of its inputs (``B`` and ``D`` columns).

        Parameters
        ----------
        inputs : slice
            Which inputs to keep (dimensionless indices); their names follow.
        """
        names = self.inputs[inputs] if self.inputs else ()
        return StateSpace(self.A, self.B[..., inputs], self.C, self.D[..., inputs], dt=self.dt,
                          inputs=names, outputs=self.outputs, states=self.states)

    def poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A`` (s-plane in rad/s, or z-plane), shape ``(..., n)``."""
        return np.asarray(np.linalg.eigvals(self.A), dtype=complex)

    def evaluate(self, points: ArrayLike) -> ComplexArray:
        """``C (λI − A)⁻¹ B + D`` at complex points λ (s in rad/s, or z), ``[..., out, in, K]``.

        Parameters
        ----------
        points : array_like of complex, shape (K,)
            The points λ: s in rad/s in continuous time, z (dimensionless) when sampled.

        Examples
        --------
        >>> s = StateSpace(np.array([[-1.0]]), np.eye(1), np.eye(1), np.zeros((1, 1)))
        >>> s.evaluate([1j]).round(3)[0, 0]        # 1 / (j + 1)
        array([0.5-0.5j])
        """
        lam = np.atleast_1d(np.asarray(points, dtype=complex))
        batch = self.batch_shape
        p, m = self.D.shape[-2:]
        if self.n_states == 0:
            g = np.broadcast_to(self.D[..., None], (*batch, p, m, lam.size))
            return np.asarray(g, dtype=complex)
        n = self.n_states
        pencil = lam[:, None, None] * np.eye(n) - self.A[..., None, :, :]
        rhs = np.broadcast_to(self.B[..., None, :, :], (*batch, lam.size, n, m))
        x = np.linalg.solve(pencil, rhs)
        g = self.C[..., None, :, :] @ x + self.D[..., None, :, :]  # [..., K, p, m]
        return np.asarray(np.moveaxis(g, -3, -1), dtype=complex)

    def frequency_response(self, frequency_hz: ArrayLike) -> ComplexArray:
        """The response at f in Hz (λ = j2πf, or z = e^{j2πf dt}), ``[..., out, in, freq]``.

        Parameters
        ----------
        frequency_hz : array_like of float, shape (K,)
            The frequencies f, Hz.

        Examples
        --------
        >>> s = StateSpace(np.array([[-1.0]]), np.eye(1), np.eye(1), np.zeros((1, 1)), dt=0.1)
        >>> round(float(abs(s.frequency_response([0.0])[0, 0, 0])), 6)   # 1 / (1 − (−1)) at z = 1
        0.5
        """
        s = 2j * np.pi * np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        return self.evaluate(s if self.dt is None else np.exp(s * self.dt))

    def to_control(self, name: str | None = None) -> Any:
        """A single system as a :class:`control.StateSpace` with its signal names.

        Unnamed signals get python-control's ``u[i]``, ``y[i]``, ``x[i]``; a sampled
        system keeps its ``dt``. :func:`as_state_space` is the way back.

        Parameters
        ----------
        name : str, optional
            The python-control system name (no unit); ``None`` lets python-control choose.

        Examples
        --------
        >>> s = StateSpace(np.array([[-1.0]]), np.eye(1), np.eye(1), np.zeros((1, 1)),
        ...                inputs=("u",), outputs=("y",), states=("x",))
        >>> sys = s.to_control("lag")
        >>> sys.name, sys.input_labels, sys.dt
        ('lag', ['u'], 0)
        """
        import control

        if self.batch_shape:
            raise InputError(
                f"to_control takes one system, got a stack of shape {self.batch_shape}; "
                f"index the stack first"
            )
        kwargs: dict[str, Any] = {}
        for key, names in (("inputs", self.inputs), ("outputs", self.outputs),
                           ("states", self.states)):
            if names:
                kwargs[key] = list(names)
        if name is not None:
            kwargs["name"] = name
        args: list[Any] = [self.A, self.B, self.C, self.D]
        if self.dt is not None:
            args.append(self.dt)
        return control.ss(*args, **kwargs)

    @classmethod
    def from_control(cls, system: Any, name: str = "system") -> StateSpace:
        """A :class:`control.StateSpace` or :class:`control.TransferFunction` as a ``StateSpace``.

        :func:`as_state_space` with any timebase (a python-control ``dt=True``,
        sampled at an unknown rate, is refused: give the rate).

        Parameters
        ----------
        system : control.StateSpace or control.TransferFunction
            The system, continuous (``dt = 0``) or sampled (``dt`` in s).
        name : str, optional
            What the error message calls it.

        Examples
        --------
        >>> import control
        >>> s = StateSpace.from_control(control.tf([1.0], [1.0, 2.0], 0.1))
        >>> s.A, s.dt
        (array([[-2.]]), 0.1)
        """
        return as_state_space(system, name)


def realize(num: ArrayLike, den: ArrayLike) -> StateSpace:
    """``num(s)/den(s)`` in controllable canonical form, for a stack of polynomials.

    The layout of :func:`scipy.signal.tf2ss`: ``A`` has ``−den[1:]/den[0]`` in its
    first row and ones below the diagonal, ``B = e₁``, ``D`` the feedthrough.
    A constant ``den`` gives a pure gain (no state, where tf2ss adds one at s = 0).

    Parameters
    ----------
    num : array_like, shape (..., k)
        Numerators, highest power first, ``k <= n + 1`` (proper).
    den : array_like, shape (..., n + 1)
        Denominators, highest power first, leading coefficient non-zero.

    Examples
    --------
    >>> s = realize([1.0, 0.0], [1.0, 2.0])     # s / (s + 2)
    >>> s.A, s.B, s.C, s.D
    (array([[-2.]]), array([[1.]]), array([[-2.]]), array([[1.]]))
    """
    den_arr = np.asarray(den, dtype=float)
    num_arr = np.asarray(num, dtype=float)
    order = den_arr.shape[-1] - 1
    if num_arr.shape[-1] > order + 1:
        raise ValueError("realize: the transfer function is improper")
    batch = np.broadcast_shapes(den_arr.shape[:-1], num_arr.shape[:-1])
    pad = order + 1 - num_arr.shape[-1]
    num_arr = np.concatenate([np.zeros((*num_arr.shape[:-1], pad)), num_arr], axis=-1)
    lead = den_arr[..., :1]
    den_arr = np.broadcast_to(den_arr / lead, (*batch, order + 1))
    num_arr = np.broadcast_to(num_arr / lead, (*batch, order + 1))
    d = num_arr[..., :1]
    a = np.zeros((*batch, order, order))
    if order:
        a[..., 0, :] = -den_arr[..., 1:]
        a[..., 1:, :-1] = np.eye(order - 1)
    b = np.zeros((*batch, order, 1))
    if order:
        b[..., 0, 0] = 1.0
    c = (num_arr[..., 1:] - d * den_arr[..., 1:])[..., None, :]
    return StateSpace(a, b, c, d[..., None])


def zoh(system: StateSpace, dt: float) -> StateSpace:
    """Zero-order-hold sampling of every system of the stack.

    Parameters
    ----------
    system : StateSpace
        The continuous-time systems (time in s), any batch shape.
    dt : float
        The sample time, s.

    Examples
    --------
    >>> s = zoh(StateSpace(np.zeros((1, 1)), np.eye(1), np.eye(1), np.zeros((1, 1))), 0.5)
    >>> s.A, s.B, s.dt                      # an integrator: x[k+1] = x[k] + 0.5 u[k]
    (array([[1.]]), array([[0.5]]), 0.5)
    """
    n, m = system.B.shape[-2:]
    batch = system.batch_shape
    aug = np.zeros((*batch, n + m, n + m))
    aug[..., :n, :n] = system.A * dt
    aug[..., :n, n:] = system.B * dt
    e = expm(aug) if n else aug  # the whole stack at once (scipy's loops over it)
    return StateSpace(e[..., :n, :n], e[..., :n, n:], system.C, system.D, dt=dt,
                      inputs=system.inputs, outputs=system.outputs, states=system.states)


def tustin(system: StateSpace, dt: float) -> StateSpace:
    """Tustin (bilinear) sampling of every system of the stack.

    Parameters
    ----------
    system : StateSpace
        The continuous-time systems (time in s), any batch shape.
    dt : float
        The sample time, s.

    Examples
    --------
    >>> s = tustin(StateSpace(np.zeros((1, 1)), np.eye(1), np.eye(1), np.zeros((1, 1))), 0.5)
    >>> s.A, s.B, s.D                        # the trapezoidal integrator
    (array([[1.]]), array([[0.5]]), array([[0.25]]))
    """
    n = system.n_states
    eye = np.eye(n)
    ima = eye - 0.5 * dt * system.A
    # numpy's LAPACK solve on the stack (scipy.linalg, which cont2discrete uses, costs 0.3 s
    # to import; the two agree to the last bits); an ill-conditioned I − A dt/2 (a pole near
    # s = 2/dt) is solved without a warning, and such a design is reported unstable
    ad = np.asarray(np.linalg.solve(ima, eye + 0.5 * dt * system.A), dtype=np.float64)
    bd = np.asarray(np.linalg.solve(ima, dt * system.B), dtype=np.float64)
    cd = np.swapaxes(np.linalg.solve(np.swapaxes(ima, -1, -2), np.swapaxes(system.C, -1, -2)),
                     -1, -2)
    dd = system.D + 0.5 * system.C @ bd
    return StateSpace(ad, bd, cd, dd, dt=dt, inputs=system.inputs, outputs=system.outputs,
                      states=system.states)


def output_delay(system: StateSpace, samples: int, *, what: str = "a delay",
                 suffix: str = "delay") -> StateSpace:
    """A sampled system followed by ``z^-N`` on every output: a shift register of N samples.

    With the output ``v = C x + D u`` and registers ``w_1 … w_N``::

        x[n+1] = A x + B u,   w_1[n+1] = C x + D u,   w_i[n+1] = w_(i−1)[n],   y[n] = w_N[n],

    so ``y[n] = v[n − N]``; ``N = 0`` returns ``system`` itself (the same object, the same
    numbers). Any batch shape; the registers' states are named ``<output>_<suffix><i>``.

    Parameters
    ----------
    system : StateSpace
        A sampled system (``dt`` in s).
    samples : int
        N, the delay in samples (dimensionless, >= 0).
    what : str, optional
        What the delay is, for the message when the system is continuous.
    suffix : str, optional
        The word in the registers' state names.

    Examples
    --------
    >>> s = StateSpace(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)),
    ...                dt=1.0)
    >>> d = output_delay(s, 2)
    >>> d.n_states, float(abs(d.evaluate([1j])[0, 0, 0]))   # |z^-2 / (z - 0)| at z = j
    (3, 1.0)
    """
    if samples == 0:
        return system
    if system.dt is None:
        raise InputError(f"{what} needs a sampled loop (give a sample rate)")
    batch, nx = system.batch_shape, system.n_states
    p, m = system.D.shape[-2:]
    size = nx + samples * p
    a = np.zeros((*batch, size, size))
    a[..., :nx, :nx] = system.A
    a[..., nx:nx + p, :nx] = system.C
    for i in range(1, samples):
        a[..., nx + i * p:nx + (i + 1) * p, nx + (i - 1) * p:nx + i * p] = np.eye(p)
    b = np.zeros((*batch, size, m))
    b[..., :nx, :] = system.B
    b[..., nx:nx + p, :] = system.D
    c = np.zeros((*batch, p, size))
    c[..., :, size - p:] = np.eye(p)
    names = system.outputs or tuple(str(i) for i in range(p))
    states = (system.states + tuple(f"{out}_{suffix}{j + 1}" for j in range(samples)
                                    for out in names) if system.states else ())
    return StateSpace(a, b, c, np.zeros((*batch, p, m)), dt=system.dt, inputs=system.inputs,
                      outputs=system.outputs, states=states)


def is_stable(system: StateSpace) -> NDArray[np.bool_]:
    """Which systems are stable: poles in the open left half-plane, or inside the unit circle.

    Parameters
    ----------
    system : StateSpace
        The systems, continuous (poles in rad/s) or sampled (``dt`` in s), any batch shape.

    Examples
    --------
    >>> s = StateSpace(np.array([[[-1.0]], [[1.0]]]), np.ones((2, 1, 1)), np.ones((2, 1, 1)),
    ...                np.zeros((2, 1, 1)))
    >>> is_stable(s)
    array([ True, False])
    """
    if system.n_states == 0:
        return np.ones(system.batch_shape, dtype=bool)
    poles = system.poles()
    inside = poles.real < 0.0 if system.dt is None else np.abs(poles) < 1.0
    return np.asarray(np.all(inside, axis=-1), dtype=bool)


_GENERIC_LABEL = re.compile(r"[uyx]\[(\d+)\]")


def _labels(labels: list[str], letter: str) -> tuple[str, ...]:
    """python-control's labels, or ``()`` when they are its defaults ``u[0]``, ``u[1]``, …."""
    generic = all(
        (m := _GENERIC_LABEL.fullmatch(label)) is not None and label[0] == letter
        and int(m.group(1)) == i
        for i, label in enumerate(labels)
    )
    return () if generic else tuple(labels)


def _transfer_matrix(num: list[list[Any]], den: list[list[Any]], name: str) -> StateSpace:
    """A p×m transfer matrix realized entry by entry (exact; minimal for SISO).

    Each entry is :func:`realize`'s controllable canonical form; the entries
    are stacked block-diagonally, so a SISO system is realized exactly as
    :func:`realize` (and a controller given as :func:`control.tf` gives the
    very matrices of one given as polynomials). No Slycot needed.
    """
    p, m = len(num), len(num[0])
    parts: list[list[StateSpace]] = []
    for i in range(p):
        row = []
        for j in range(m):
            n_ij = np.trim_zeros(np.asarray(num[i][j], dtype=float), "f")
            d_ij = np.trim_zeros(np.asarray(den[i][j], dtype=float), "f")
            if d_ij.size == 0:
                raise InputError(f"{name}: entry ({i}, {j}) has a zero denominator")
            if n_ij.size > d_ij.size:
                raise InputError(
                    f"{name}: entry ({i}, {j}) is improper (numerator degree {n_ij.size - 1} > "
                    f"denominator degree {d_ij.size - 1}); a state-space system must be proper"
                )
            row.append(realize(n_ij if n_ij.size else np.zeros(1), d_ij))
        parts.append(row)
    n = sum(part.n_states for row in parts for part in row)
    a, b, c, d = np.zeros((n, n)), np.zeros((n, m)), np.zeros((p, n)), np.zeros((p, m))
    k = 0
    for i, row in enumerate(parts):
        for j, part in enumerate(row):
            block = slice(k, k + part.n_states)
            a[block, block] = part.A
            b[block, j] = part.B[:, 0]
            c[i, block] = part.C[0]
            d[i, j] = part.D[0, 0]
            k += part.n_states
    return StateSpace(a, b, c, d)


def _timebase(system_dt: Any, dt: float | Literal["any"] | None, name: str) -> float | None:
    """Our ``dt`` of a system whose python-control timebase is ``system_dt``.

    ``0`` or ``None`` (python-control's unspecified timebase) is continuous; ``True`` is
    sampled at the context's rate; a positive number is sampled at that time.
    """
    if system_dt is None or (not isinstance(system_dt, bool) and system_dt == 0):
        return None
    context = "any sample time" if dt == "any" else (
        "a continuous-time system" if dt is None else f"dt = {dt!r} s")
    if system_dt is True:
        if dt is None or dt == "any":
            raise InputError(
                f"{name} is sampled at an unspecified rate (dt=True); give its sample time "
                f"(here {context} is expected)"
            )
        return dt
    sample = float(system_dt)
    if not (math.isfinite(sample) and sample > 0.0):
        raise InputError(f"{name} has the sample time dt = {system_dt!r}; it must be positive")
    if dt is None:
        raise InputError(
            f"{name} is sampled (dt = {sample!r} s) but {context} is expected here; "
            f"give the continuous-time system (the loop discretizes it)"
        )
    if dt != "any" and not math.isclose(sample, dt, rel_tol=1e-9):
        raise InputError(
            f"{name} is sampled at dt = {sample!r} s ({1.0 / sample:.6g} Hz) but the loop runs "
            f"at dt = {dt!r} s ({1.0 / dt:.6g} Hz)"
        )
    return sample if dt == "any" else dt


def as_state_space(
    system: Any,
    name: str,
    *,
    dt: float | Literal["any"] | None = "any",
    shape: tuple[int, int] | None = None,
) -> StateSpace:
    """One system from whatever form it was given in, checked: the way in from outside.

    Accepted forms:

    * :class:`control.StateSpace` — its matrices, ``dt`` and signal names;
    * :class:`control.TransferFunction` — realized entry by entry in
      controllable canonical form (:func:`realize`; a SISO system exactly as
      the toolkit realizes its own controllers, so a :func:`control.tf` PID
      gives the loop of the same PID given as polynomials bit for bit);
    * an object with ``numerator`` and ``denominator`` polynomials in s
      (highest power first), such as :class:`~stagedecouple.loop.design.PIDController`
      — continuous time;
    * a :class:`StateSpace` (returned as it is, after the checks).

    python-control's timebases map to ours: ``dt = 0`` (or ``None``, unspecified)
    is continuous, a positive ``dt`` is sampled at that time, ``dt = True``
    (sampled, rate unspecified) takes the context's ``dt``.

    Parameters
    ----------
    system : control.StateSpace, control.TransferFunction, RationalController or StateSpace
        The system.
    name : str
        What the user calls it (``"c1"``, ``"controllers[0]"``): every error message names it.
    dt : float, None or "any", optional
        The sample time of where the system goes, s. ``None``: a continuous-time
        context, a sampled system is refused. A number: a continuous system is
        accepted (the caller discretizes it), a sampled one only at this ``dt``
        (to a relative 1e-9). ``"any"`` (default): any timebase.
    shape : (int, int), optional
        The required ``(outputs, inputs)``, e.g. ``(1, 1)`` for a SISO controller.

    Returns
    -------
    StateSpace
        One system (no batch axes unless ``system`` was a batched ``StateSpace``).

    Raises
    ------
    InputError
        An object of another type, a non-finite or improper system, the wrong
        number of inputs or outputs, or a sampled system at another sample time.

    Examples
    --------
    >>> import control
    >>> pid = control.tf([6.0, 4.0, 1.0], [1.0, 4.0, 0.0])
    >>> c = as_state_space(pid, "c1", dt=1e-4, shape=(1, 1))
    >>> c.n_states, c.dt          # continuous: the sampled loop discretizes it
    (2, None)
    >>> as_state_space(control.c2d(pid, 1e-3), "c1", dt=1e-4)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: c1 is sampled at dt = 0.001 s (1000 Hz) but the loop ...
    """
    result = _converted(system, name, dt)
    if not all(np.all(np.isfinite(m)) for m in (result.A, result.B, result.C, result.D)):
        raise InputError(f"{name} has non-finite coefficients (NaN or inf)")
    if shape is not None and tuple(result.D.shape[-2:]) != tuple(shape):
        p, m = result.D.shape[-2:]
        raise InputError(
            f"{name} must have {shape[0]} output(s) and {shape[1]} input(s), "
            f"got {p} output(s) and {m} input(s)"
        )
    return result


def _converted(system: Any, name: str, dt: float | Literal["any"] | None) -> StateSpace:
    if isinstance(system, StateSpace):
        sample = _timebase(0 if system.dt is None else system.dt, dt, name)
        if sample == system.dt:
            return system
        return StateSpace(system.A, system.B, system.C, system.D, dt=sample,
                          inputs=system.inputs, outputs=system.outputs, states=system.states)
    module = type(system).__module__ or ""
    if module == "control" or module.startswith("control."):
        import control

        if isinstance(system, control.StateSpace):
            sample = _timebase(system.dt, dt, name)
            a, b, c, d = (np.array(m, dtype=float) for m in (system.A, system.B, system.C,
                                                             system.D))
            return StateSpace(a, b, c, d, dt=sample, inputs=_labels(system.input_labels, "u"),
                              outputs=_labels(system.output_labels, "y"),
                              states=_labels(system.state_labels, "x"))
        if isinstance(system, control.TransferFunction):
            sample = _timebase(system.dt, dt, name)
            if any(np.iscomplexobj(np.asarray(x))
                   for row in [*system.num, *system.den] for x in row):
                raise InputError(f"{name} has complex coefficients; a real system is needed")
            r = _transfer_matrix(system.num, system.den, name)
            return StateSpace(r.A, r.B, r.C, r.D, dt=sample, inputs=_labels(system.input_labels,
                                                                            "u"),
                              outputs=_labels(system.output_labels, "y"))
        raise InputError(
            f"{name} is a {type(system).__name__}; give a control.StateSpace or "
            f"control.TransferFunction (a linear system with a realization)"
        )
    numerator = getattr(system, "numerator", None)
    denominator = getattr(system, "denominator", None)
    if numerator is not None and denominator is not None and not callable(numerator):
        _timebase(0, dt, name)
        try:
            num = np.asarray(numerator, dtype=float)
            den = np.asarray(denominator, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name}: numerator and denominator must be real polynomials "
                             f"(coefficient lists, highest power first)") from None
        if num.ndim != 1 or den.ndim != 1:
            raise InputError(f"{name}: numerator and denominator must be 1-D coefficient lists")
        return _transfer_matrix([[num]], [[den]], name)
    raise InputError(
        f"{name} must be a control.TransferFunction, control.StateSpace, a controller with "
        f"numerator and denominator polynomials, or a StateSpace; got {type(system).__name__}"
    )
