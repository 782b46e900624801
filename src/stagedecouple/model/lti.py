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
* :func:`zoh` — zero-order-hold sampling, ``exp([[A, B], [0, 0]] dt)``;
* :func:`tustin` — the bilinear map, as :func:`scipy.signal.cont2discrete`
  with ``"bilinear"``: ``A_d = (I − A dt/2)⁻¹ (I + A dt/2)``,
  ``B_d = (I − A dt/2)⁻¹ B dt``, ``C_d = C (I − A dt/2)⁻¹``, ``D_d = D + C B_d / 2``;
* :func:`is_stable` and :meth:`StateSpace.poles`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._typing import ComplexArray, FloatArray

__all__ = ["StateSpace", "is_stable", "realize", "tustin", "zoh"]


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
        return StateSpace(self.A[index], self.B[index], self.C[index], self.D[index], self.dt,
                          self.inputs, self.outputs, self.states)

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
        return StateSpace(self.A, self.B, self.C, self.D, self.dt, inputs, outputs, states)

    def columns(self, inputs: slice) -> StateSpace:
        """The system seen from some of its inputs (``B`` and ``D`` columns).

        Parameters
        ----------
        inputs : slice
            Which inputs to keep (dimensionless indices); their names follow.
        """
        names = self.inputs[inputs] if self.inputs else ()
        return StateSpace(self.A, self.B[..., inputs], self.C, self.D[..., inputs], self.dt,
                          names, self.outputs, self.states)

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

        Parameters
        ----------
        name : str, optional
            The python-control system name (no unit); ``None`` lets python-control choose.

        Examples
        --------
        >>> s = StateSpace(np.array([[-1.0]]), np.eye(1), np.eye(1), np.zeros((1, 1)),
        ...                inputs=("u",), outputs=("y",), states=("x",))
        >>> s.to_control().input_labels
        ['u']
        """
        import control

        if self.batch_shape:
            raise ValueError("to_control takes one system; index the stack first")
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
    from scipy import linalg  # here, not at import: the command line starts without scipy

    n, m = system.B.shape[-2:]
    batch = system.batch_shape
    aug = np.zeros((*batch, n + m, n + m))
    aug[..., :n, :n] = system.A * dt
    aug[..., :n, n:] = system.B * dt
    e = linalg.expm(aug) if n else aug
    return StateSpace(e[..., :n, :n], e[..., :n, n:], system.C, system.D, dt,
                      system.inputs, system.outputs, system.states)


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
    from scipy import linalg

    n = system.n_states
    eye = np.eye(n)
    ima = eye - 0.5 * dt * system.A
    # scipy's LAPACK solve, as cont2discrete uses (numpy's differs in the last bits); a pole
    # at s = 2/dt makes I − A dt/2 singular: such a design is reported unstable, not warned of
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", linalg.LinAlgWarning)
        ad = np.asarray(linalg.solve(ima, eye + 0.5 * dt * system.A), dtype=np.float64)
        bd = np.asarray(linalg.solve(ima, dt * system.B), dtype=np.float64)
        cd = np.swapaxes(linalg.solve(np.swapaxes(ima, -1, -2), np.swapaxes(system.C, -1, -2)),
                         -1, -2)
    dd = system.D + 0.5 * system.C @ bd
    return StateSpace(ad, bd, cd, dd, dt, system.inputs, system.outputs, system.states)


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
