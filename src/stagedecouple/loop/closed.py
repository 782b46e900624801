"""The closed loop of Fig. 9, continuous and sampled.

References ``r = (x*, θ_y*)`` enter two SISO controllers, ``c1`` on the x
error and ``c2`` on the θ_y error; ``c1`` gives the total force ``f_x*``,
which the drive splits between the two motors, and ``c2`` gives ``τ_y*``:

    e = r − y,   f_x* = c1 e_x,   τ_y* = c2 e_θ,
    (f_x1*, f_x2*) = split(f_x*),   y = (x_m, θ_y) = plant(f_x1, f_x2, τ_y).

Everything between the error and the plant input (the two controllers and
the force split, with its complementary filter) is one state-space block
``K: e → u``; with the plant ``(A_p, B_p, C_p, 0)`` the loop is

    ẋ_p = (A_p − B_p D_k C_p) x_p + B_p C_k x_k + B_p D_k r
    ẋ_k = −B_k C_p x_p + A_k x_k + B_k r

with outputs ``(x_m, θ_y, f_x1, f_x2, τ_y, e_x, e_θ)``. The *sampled* loop is
what a real stage runs: ``K`` discretized by Tustin (a bilinear map, so
discretizing c1, c2 and the filter one by one gives the same), the plant by a
zero-order hold, at ``sample_rate_hz``; the same formulas then hold for the
discrete matrices (no computation delay is modelled).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from stagedecouple.drive.drives import Drive
from stagedecouple.errors import InputError
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import FloatArray, StateSpaceModel, plant_state_space

LOOP_INPUTS = ("x_ref", "theta_ref")
DISTURBED_INPUTS = ("x_ref", "theta_ref", "d_fx", "d_tau", "n_x", "n_theta")
"""All inputs of :attr:`ClosedLoop.disturbed`: references, excitations added to f_x* and τ_y*
(N, N·m), and sensor noise on x_m and θ_y (m, rad)."""
LOOP_OUTPUTS = ("x_m", "theta_y", "f_x1", "f_x2", "tau_y", "e_x", "e_theta")

BADLY_DAMPED = 0.05
"""A closed-loop pole with damping ratio below this is reported as badly damped."""


class RationalController(Protocol):
    """Anything with a numerator and a denominator polynomial (highest power first)."""

    @property
    def numerator(self) -> NDArray[np.float64]: ...

    @property
    def denominator(self) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class LinearSystem:
    """Matrices ``(A, B, C, D)`` of a linear system; ``dt`` is ``None`` in continuous time."""

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    dt: float | None = None

    def frequency_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """``C (λI − A)⁻¹ B + D`` at λ = j2πf (or z = e^{j2πf dt}), ``[output, input, frequency]``.

        Examples
        --------
        >>> LinearSystem(np.array([[-1.0]]), np.eye(1), np.eye(1), np.zeros((1, 1))
        ...              ).frequency_response([0.0])[0, 0]
        array([1.+0.j])
        """
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        s = 2j * np.pi * f
        lam = s if self.dt is None else np.exp(s * self.dt)
        n = self.A.shape[0]
        pencil = lam[:, None, None] * np.eye(n) - self.A
        x = np.linalg.solve(pencil, np.broadcast_to(self.B, (f.size, *self.B.shape)))
        return np.moveaxis(np.asarray(self.C @ x + self.D, dtype=complex), 0, -1)


def _realize(controller: RationalController) -> tuple[FloatArray, ...]:
    """A minimal state-space realization; a pure gain has no state."""
    num = np.trim_zeros(np.asarray(controller.numerator, dtype=float), "f")
    den = np.trim_zeros(np.asarray(controller.denominator, dtype=float), "f")
    if den.size == 1:  # scipy's tf2ss would add a dummy state at s = 0
        gain = np.array([[num[-1] / den[0] if num.size else 0.0]])
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), gain
    a, b, c, d = signal.tf2ss(num, den)
    return a, b, c, d


def _controller_block(
    c1: RationalController, c2: RationalController, split: StateSpaceModel
) -> LinearSystem:
    """``K: (e_x, e_θ, d_fx, d_τ) → (f_x1, f_x2, τ_y)``: c1 then the split, beside c2.

    ``d_fx`` and ``d_τ`` are excitations added to the controller outputs
    ``f_x*`` and ``τ_y*`` (where an FRF measurement injects its signal).
    """
    a1, b1, cc1, d1 = _realize(c1)
    a2, b2, cc2, d2 = _realize(c2)
    n1, n2, ns = a1.shape[0], a2.shape[0], split.A.shape[0]
    # f_x* = c1 e_x + d_fx drives the split; τ_y = c2 e_θ + d_τ
    a = np.zeros((n1 + ns + n2,) * 2)
    a[:n1, :n1] = a1
    a[n1:n1 + ns, :n1] = split.B @ cc1
    a[n1:n1 + ns, n1:n1 + ns] = split.A
    a[n1 + ns:, n1 + ns:] = a2
    b = np.zeros((a.shape[0], 4))
    b[:n1, 0] = b1[:, 0]
    b[n1:n1 + ns, 0] = split.B[:, 0] * d1[0, 0]
    b[n1:n1 + ns, 2] = split.B[:, 0]
    b[n1 + ns:, 1] = b2[:, 0]
    c = np.zeros((3, a.shape[0]))
    c[:2, :n1] = split.D @ cc1
    c[:2, n1:n1 + ns] = split.C
    c[2, n1 + ns:] = cc2[0]
    d = np.zeros((3, 4))
    d[:2, 0] = split.D[:, 0] * d1[0, 0]
    d[:2, 2] = split.D[:, 0]
    d[2, 1] = d2[0, 0]
    d[2, 3] = 1.0
    return LinearSystem(a, b, c, d)


def _close(plant: LinearSystem, k: LinearSystem) -> LinearSystem:
    """The loop of plant and ``K`` with ``e = r − (y + n)`` (plant strictly proper).

    Inputs ``(r, d, n)``: references, excitations at the controller outputs,
    sensor noise. Outputs ``(y, u, e)``.
    """
    ap, bp, cp = plant.A, plant.B, plant.C
    ak, ck = k.A, k.C
    bke, bkd = k.B[:, :2], k.B[:, 2:]
    dke, dkd = k.D[:, :2], k.D[:, 2:]
    nk = ak.shape[0]
    a = np.block([[ap - bp @ dke @ cp, bp @ ck], [-bke @ cp, ak]])
    b = np.block([[bp @ dke, bp @ dkd, -bp @ dke], [bke, bkd, -bke]])
    c = np.vstack([
        np.hstack([cp, np.zeros((2, nk))]),          # y = (x_m, θ_y)
        np.hstack([-dke @ cp, ck]),                  # u = (f_x1, f_x2, τ_y)
        np.hstack([-cp, np.zeros((2, nk))]),         # e = r − y − n
    ])
    d = np.vstack([
        np.zeros((2, 6)),
        np.hstack([dke, dkd, -dke]),
        np.hstack([np.eye(2), np.zeros((2, 2)), -np.eye(2)]),
    ])
    return LinearSystem(a, b, c, d, plant.dt)


def discretize(system: LinearSystem, dt: float, method: str) -> LinearSystem:
    """The system sampled every ``dt`` s by ``method`` ("zoh", or "bilinear" for Tustin)."""
    if system.A.shape[0] == 0:
        return LinearSystem(system.A, system.B, system.C, system.D, dt)
    ad, bd, cd, dd, _ = signal.cont2discrete((system.A, system.B, system.C, system.D), dt, method)
    return LinearSystem(ad, bd, cd, dd, dt)


@dataclass(frozen=True)
class Stability:
    """The closed-loop poles and what they say.

    ``poles`` are in the s-plane (rad/s) for a continuous loop and in the
    z-plane for a sampled one; ``damping`` is the damping ratio of each pole
    (for a sampled loop, of its s-plane equivalent ``ln(z)/dt``).
    """

    poles: NDArray[np.complex128]
    damping: FloatArray
    stable: bool
    min_damping: float

    @property
    def badly_damped(self) -> bool:
        """True when a pole's damping ratio is below :data:`BADLY_DAMPED`."""
        return self.min_damping < BADLY_DAMPED

    def describe(self) -> str:
        """A plain sentence for the terminal and the report."""
        if not self.stable:
            return "UNSTABLE: a closed-loop pole is outside the stability region"
        if self.badly_damped:
            return f"stable but badly damped (minimum damping ratio {self.min_damping:.3f})"
        return f"stable (minimum damping ratio {self.min_damping:.3f})"


@dataclass(frozen=True)
class ClosedLoop:
    """Fig. 9 as one system, inputs (x*, θ_y*), outputs :data:`LOOP_OUTPUTS`.

    Build it with :func:`closed_loop`. :attr:`disturbed` is the same loop with
    excitation and sensor-noise inputs as well, for FRF measurements.
    """

    params: StageParameters
    drive: Drive
    c1: RationalController
    c2: RationalController
    disturbed: LinearSystem
    """The loop with every input of :data:`DISTURBED_INPUTS`."""

    @property
    def system(self) -> LinearSystem:
        """The loop from the references (x*, θ_y*) alone to :data:`LOOP_OUTPUTS`."""
        s = self.disturbed
        return LinearSystem(s.A, s.B[:, :2], s.C, s.D[:, :2], s.dt)

    @property
    def sampled(self) -> bool:
        """True for the sampled implementation, False for the continuous loop."""
        return self.system.dt is not None

    def stability(self) -> Stability:
        """Poles, damping ratios and stability of the loop.

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> loop = closed_loop(StageParameters(), FixedHeight("cor"))
        >>> loop.stability().stable
        True
        """
        poles = np.linalg.eigvals(self.system.A).astype(complex)
        dt = self.system.dt
        s = poles if dt is None else np.log(poles + 0j) / dt
        mag = np.abs(s)
        damping = np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)
        stable = bool(np.all(poles.real < 0) if dt is None else np.all(np.abs(poles) < 1))
        return Stability(poles, damping, stable, float(damping.min(initial=1.0)))

    def to_control(self) -> Any:
        """The loop as a :class:`control.StateSpace` with named signals (dt for a sampled loop).

        Examples
        --------
        >>> from stagedecouple.drive.drives import Hybrid
        >>> sys = closed_loop(StageParameters(), Hybrid()).to_control()
        >>> sys.ninputs, sys.noutputs
        (2, 7)
        """
        import control

        s = self.system
        args: list[Any] = [s.A, s.B, s.C, s.D]
        if s.dt is not None:
            args.append(s.dt)
        return control.ss(*args, inputs=list(LOOP_INPUTS), outputs=list(LOOP_OUTPUTS))


def closed_loop(
    params: StageParameters,
    drive: Drive,
    controllers: tuple[RationalController, RationalController] | None = None,
    pole_hz: float = 20.0,
    sample_rate_hz: float | None = None,
) -> ClosedLoop:
    """The closed loop of Fig. 9 for a stage and a drive.

    Parameters
    ----------
    params : StageParameters
        The stage (the true plant of the loop).
    drive : Drive
        The thrust distribution (fixed height, CoR, CoG, hybrid in either form).
    controllers : (c1, c2), optional
        The x and θ_y controllers; by default designed by pole assignment on
        the nominal axis models with every pole at ``pole_hz``
        (:func:`stagedecouple.loop.design.design_axis_controllers`).
    pole_hz : float
        Closed-loop pole frequency of the default design, Hz.
    sample_rate_hz : float, optional
        ``None`` for the continuous loop; otherwise the sampled implementation
        (controllers and filter by Tustin, plant by zero-order hold).

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> loop = closed_loop(StageParameters(), Hybrid(), sample_rate_hz=10e3)
    >>> loop.sampled, loop.stability().stable
    (True, True)
    """
    if controllers is None:
        controllers = design_axis_controllers(params, pole_hz)
    c1, c2 = controllers
    plant_model = plant_state_space(params)
    plant = LinearSystem(plant_model.A, plant_model.B, plant_model.C, plant_model.D)
    k = _controller_block(c1, c2, drive.split(params))
    if sample_rate_hz is not None:
        if not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise InputError(f"sample rate must be a positive frequency (Hz), got {sample_rate_hz}")
        dt = 1.0 / sample_rate_hz
        plant = discretize(plant, dt, "zoh")
        k = discretize(k, dt, "bilinear")
    return ClosedLoop(params, drive, c1, c2, _close(plant, k))
