"""The uncertainty set of the robust studies: the possible true stages, and draws from it.

A drive is tuned on a *model* of the stage (the nominal parameters) but runs on the
*true* stage, which differs: every parameter is only known to a tolerance, and a payload
moves the CoG. :class:`UncertaintySet` is the set of possible true stages: a box of
relative tolerances on the stage parameters, plus a payload range
(:class:`PayloadRange`) that moves the CoG through
:func:`stagedecouple.model.parameters.with_payload`; :func:`default_uncertainty` is the
setting of issue 5, and :func:`draw_stages` the seeded Monte Carlo sample of it that
:mod:`stagedecouple.studies.robust` evaluates the drives on.

Coordinates
-----------
A true stage is a point ``z`` of the box ``[-1, 1]^k``: coordinate ``i`` of an
uncertain parameter scales it as ``p = p₀ (1 + tol_i z_i)``; the last
coordinate, when there is a payload, is the payload coordinate ``u`` of
:class:`PayloadRange`. Parameters are perturbed first, then the payload is
added. A point whose stage :class:`~stagedecouple.model.parameters.StageParameters`
rejects (say a statically unstable pitch, or two motors at one height) is not
a possible stage: it is **skipped and counted** (``n_rejected``), never clipped.
"""

from __future__ import annotations

import difflib
import types
from collections.abc import Iterable, Mapping
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._checks import finite
from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.parameters import (
    StageParameters,
    combine_payload,
    parameter_names,
    stage_valid,
    with_payload,
)

__all__ = [
    "DEFAULT_PAYLOAD_OFFSET_M",
    "PAYLOAD",
    "PayloadRange",
    "StageSample",
    "UncertaintySet",
    "default_uncertainty",
    "draw_stages",
    "stages_at",
]

PAYLOAD = "payload"
"""The name of the payload coordinate in :attr:`UncertaintySet.coordinates`."""

DEFAULT_PAYLOAD_OFFSET_M = 0.1
"""Default distance of the two payloads of :meth:`PayloadRange.cog_shift` from the CoG, m."""


@dataclass(frozen=True)
class PayloadRange:
    """A payload that moves the CoG up or down, through one coordinate ``u`` in [-1, 1].

    A payload can only pull the CoG toward its own height, so moving the CoG
    both ways takes two payload positions: ``u > 0`` adds a point mass
    ``u · mass_up_kg`` at ``height_up_m`` (above the CoG: the CoG rises), ``u < 0``
    adds ``|u| · mass_down_kg`` at ``height_down_m`` (below the CoG: it sinks),
    and ``u = 0`` is the bare stage. Heights are metres above the CoR.

    Parameters
    ----------
    mass_up_kg : float
        Payload mass at ``u = 1``, kg, placed at ``height_up_m``.
    height_up_m : float
        Its CoG height above the CoR, m (above the stage's CoG).
    mass_down_kg : float
        Payload mass at ``u = -1``, kg, placed at ``height_down_m``.
    height_down_m : float
        Its CoG height above the CoR, m (below the stage's CoG).

    Examples
    --------
    >>> p = StageParameters()
    >>> r = PayloadRange.cog_shift(p, fraction=0.2)            # ±20 % of L_g2
    >>> round(r.mass_up_kg, 4), r.height_up_m, r.height_down_m
    (0.602, 0.049, -0.151)
    >>> [round(r.apply(p, u).L_g2, 4) for u in (-1.0, 0.0, 1.0)]
    [-0.0612, -0.051, -0.0408]
    """

    mass_up_kg: float
    height_up_m: float
    mass_down_kg: float
    height_down_m: float

    def __post_init__(self) -> None:
        for name in ("mass_up_kg", "height_up_m", "mass_down_kg", "height_down_m"):
            object.__setattr__(self, name, finite(name, getattr(self, name)))
        if self.mass_up_kg < 0.0 or self.mass_down_kg < 0.0:
            raise InputError(
                f"payload masses must not be negative, got {self.mass_up_kg!r} and "
                f"{self.mass_down_kg!r} kg"
            )

    @classmethod
    def cog_shift(
        cls,
        params: StageParameters,
        *,
        fraction: float = 0.2,
        height_up_m: float | None = None,
        height_down_m: float | None = None,
    ) -> PayloadRange:
        """The payload range that moves ``L_g2`` by ``±fraction · |L_g2|`` on ``params``.

        Parameters
        ----------
        params : StageParameters
            The (nominal) stage the shift is computed on.
        fraction : float
            Relative CoG shift, e.g. 0.2 for ±20 %.
        height_up_m, height_down_m : float, optional
            Heights of the payload that raises the CoG and of the one that lowers
            it, m above the CoR; by default :data:`DEFAULT_PAYLOAD_OFFSET_M` above
            and below the CoG. Each must lie beyond the CoG it is to reach.

        Notes
        -----
        A mass ``m`` at height ``h`` moves the CoG by ``m (h − L_g2) / (M_x2 + m)``,
        so a shift ``δ`` takes ``m = δ M_x2 / (h − L_g2 − δ)``.
        """
        frac = finite("CoG shift fraction", fraction)
        if not 0.0 <= frac < 1.0:
            raise InputError(f"CoG shift fraction must be in [0, 1), got {fraction!r}")
        lg = params.L_g2
        if lg == 0.0 and frac > 0.0:
            raise InputError("L_g2 = 0: a relative CoG shift of a CoG at the CoR is zero")
        delta = frac * abs(lg)
        up = lg + DEFAULT_PAYLOAD_OFFSET_M if height_up_m is None else height_up_m
        down = lg - DEFAULT_PAYLOAD_OFFSET_M if height_down_m is None else height_down_m
        up = finite("height_up_m", up)
        down = finite("height_down_m", down)
        if up - lg <= delta:
            raise InputError(
                f"a payload at {up!r} m cannot raise the CoG from {lg!r} m by {delta:.4g} m "
                f"(it must sit above {lg + delta:.4g} m)"
            )
        if lg - down <= delta:
            raise InputError(
                f"a payload at {down!r} m cannot lower the CoG from {lg!r} m by {delta:.4g} m "
                f"(it must sit below {lg - delta:.4g} m)"
            )
        m_up = delta * params.M_x2 / (up - lg - delta)
        m_down = delta * params.M_x2 / (lg - down - delta)
        return cls(m_up, up, m_down, down)

    def apply(self, params: StageParameters, u: float) -> StageParameters:
        """The stage carrying the payload of coordinate ``u`` in [-1, 1].

        Parameters
        ----------
        params : StageParameters
            The bare stage, SI units.
        u : float
            The payload coordinate, in [-1, 1].
        """
        if not -1.0 <= u <= 1.0:
            raise InputError(f"payload coordinate must be in [-1, 1], got {u!r}")
        if u > 0.0:
            return with_payload(params, u * self.mass_up_kg, self.height_up_m)
        if u < 0.0:
            return with_payload(params, -u * self.mass_down_kg, self.height_down_m)
        return params

    def to_dict(self) -> dict[str, float]:
        """JSON form."""
        return {
            "mass_up_kg": self.mass_up_kg, "height_up_m": self.height_up_m,
            "mass_down_kg": self.mass_down_kg, "height_down_m": self.height_down_m,
        }


@dataclass(frozen=True)
class UncertaintySet:
    """The possible true stages: relative tolerances on parameters, and a payload range.

    Parameters
    ----------
    relative : mapping of str to float
        Parameter name (:func:`~stagedecouple.model.parameters.parameter_names`, ``g`` and
        the motor heights included) to its relative tolerance ``tol`` in [0, 1):
        the true value is ``p₀ (1 + tol z)`` with ``z`` in [-1, 1]. A parameter
        whose nominal value is 0 stays 0.
    payload : PayloadRange, optional
        A payload that moves the CoG; its coordinate is the last one.

    Raises
    ------
    InputError
        An unknown parameter name or a tolerance outside [0, 1).

    Examples
    --------
    >>> u = UncertaintySet({"M_x2": 0.1, "L_g2": 0.05})
    >>> u.coordinates
    ('M_x2', 'L_g2')
    >>> u.stage(StageParameters(), [1.0, -1.0]).M_x2
    5.83
    >>> try:
    ...     UncertaintySet({"M_x3": 0.1})
    ... except InputError as err:
    ...     print(err)
    unknown stage parameter 'M_x3' in the uncertainty set (did you mean 'M_x2'?)
    """

    relative: Mapping[str, float] = field(default_factory=dict)
    _: KW_ONLY
    payload: PayloadRange | None = None

    def __post_init__(self) -> None:
        names = parameter_names()
        checked: dict[str, float] = {}
        for key, tol in dict(self.relative).items():
            if key not in names:
                hint = difflib.get_close_matches(str(key), names, n=1)
                also = f" (did you mean {hint[0]!r}?)" if hint else ""
                raise InputError(f"unknown stage parameter {key!r} in the uncertainty set{also}")
            value = finite(f"tolerance of {key}", tol)
            if not 0.0 <= value < 1.0:
                raise InputError(f"tolerance of {key} must be in [0, 1), got {tol!r}")
            checked[key] = value
        ordered = {n: checked[n] for n in names if n in checked}
        object.__setattr__(self, "relative", types.MappingProxyType(ordered))
        if self.payload is not None and not isinstance(self.payload, PayloadRange):
            raise InputError(f"payload must be a PayloadRange, got {self.payload!r}")

    @classmethod
    def uniform(
        cls,
        tolerance: float,
        *,
        names: Iterable[str] | None = None,
        payload: PayloadRange | None = None,
    ) -> UncertaintySet:
        """The same relative tolerance on every parameter in ``names`` (default: the stage's).

        The default is every stage parameter, the motor heights included (11
        coordinates), but not ``g``: the local gravity is known to 1e-4, and a
        ±10 % g would only stand in for a pitch stiffness error already covered
        by ``K_y``. Pass ``names`` to choose (``"g"`` is accepted).

        Parameters
        ----------
        tolerance : float
            Relative tolerance, in [0, 1) (0.1 for ±10 %).
        names : iterable of str, optional
            The stage parameters it applies to; every one but ``g`` by default.
        payload : PayloadRange, optional
            A payload moving the CoG as one more coordinate; none by default.

        Examples
        --------
        >>> len(UncertaintySet.uniform(0.1).coordinates)
        11
        >>> UncertaintySet.uniform(0.1, names=["J_y"]).relative["J_y"]
        0.1
        """
        chosen = tuple(n for n in parameter_names() if n != "g") if names is None else tuple(names)
        return cls({n: tolerance for n in chosen}, payload=payload)

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The names of the box coordinates: the uncertain parameters, then ``"payload"``."""
        extra = (PAYLOAD,) if self.payload is not None else ()
        return (*self.relative, *extra)

    @property
    def dimension(self) -> int:
        """k, the number of coordinates."""
        return len(self.coordinates)

    def stage(self, nominal: StageParameters, z: ArrayLike) -> StageParameters:
        """The true stage at the point ``z`` of the box [-1, 1]^k.

        Parameters
        ----------
        nominal : StageParameters
            The nominal stage, SI units.
        z : array_like
            The point, one value in [-1, 1] per coordinate.

        Raises
        ------
        InputError
            ``z`` of the wrong length or outside the box, or a stage that
            :class:`~stagedecouple.model.parameters.StageParameters` rejects.
        """
        point = np.asarray(z, dtype=float).reshape(-1)
        if point.size != self.dimension:
            raise InputError(
                f"a point of this set has {self.dimension} coordinates, got {point.size}"
            )
        if not np.all(np.abs(point) <= 1.0 + 1e-12):
            raise InputError("uncertainty coordinates must be in [-1, 1]")
        point = np.clip(point, -1.0, 1.0)
        values = nominal.to_dict()
        changes = {
            name: values[name] * (1.0 + tol * float(zi))
            for (name, tol), zi in zip(self.relative.items(), point, strict=False)
        }
        true = nominal.replace(**changes) if changes else nominal
        if self.payload is not None:
            true = self.payload.apply(true, float(point[-1]))
        return true

    def stage_arrays(
        self, nominal: StageParameters, points: ArrayLike
    ) -> tuple[dict[str, FloatArray], BoolArray]:
        """The true stages at many points of the box at once, as arrays, and which are valid.

        The numbers of :meth:`stage` point by point, without a
        :class:`~stagedecouple.model.parameters.StageParameters` each: the worst-case
        search tests thousands of points. A point is valid where :meth:`stage` would
        accept it: the perturbed stage and the stage with its payload both pass
        :func:`~stagedecouple.model.parameters.stage_valid` (the rules of the class).

        Parameters
        ----------
        nominal : StageParameters
            The nominal stage, SI units.
        points : array_like, shape (n, k)
            The points, clipped into [-1, 1].

        Examples
        --------
        >>> p = StageParameters()
        >>> u = default_uncertainty(p)
        >>> z = u.sample(np.random.default_rng(0), 3)
        >>> arrays, ok = u.stage_arrays(p, z)
        >>> bool(ok.all()), float(arrays["L_g2"][1]) == u.stage(p, z[1]).L_g2
        (True, True)
        """
        pts = np.clip(np.atleast_2d(np.asarray(points, dtype=float)), -1.0, 1.0)
        if pts.ndim != 2 or pts.shape[1] != self.dimension:
            raise InputError(f"points of this set have {self.dimension} coordinates, "
                             f"got shape {np.shape(points)}")
        n = pts.shape[0]
        arrays = {name: np.full(n, value) for name, value in nominal.to_dict().items()}
        for j, (name, tol) in enumerate(self.relative.items()):
            arrays[name] = arrays[name] * (1.0 + tol * pts[:, j])
        ok = stage_valid(arrays)
        if self.payload is not None:
            u = pts[:, -1]
            pay = self.payload
            mass = np.where(u > 0.0, u * pay.mass_up_kg, -u * pay.mass_down_kg)
            height = np.where(u > 0.0, pay.height_up_m, pay.height_down_m)
            m_total, cog, j_y = combine_payload(arrays["M_x2"], arrays["L_g2"], arrays["J_y"],
                                                mass, height)
            carried = u != 0.0  # no payload: the stage as it is (as :meth:`stage`)
            arrays["M_x2"] = np.where(carried, m_total, arrays["M_x2"])
            arrays["L_g2"] = np.where(carried, cog, arrays["L_g2"])
            arrays["J_y"] = np.where(carried, j_y, arrays["J_y"])
            ok &= stage_valid(arrays)
        return arrays, ok

    def sample(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``n`` points drawn uniformly from the box, shape ``(n, k)``.

        Parameters
        ----------
        rng : numpy.random.Generator
            The random generator.
        n : int
            Number of points.
        """
        return rng.uniform(-1.0, 1.0, size=(n, self.dimension))

    def describe(self, z: ArrayLike) -> dict[str, float]:
        """``{coordinate: value}`` for a point of the box.

        Parameters
        ----------
        z : array_like
            The point, one value in [-1, 1] per coordinate.
        """
        point = np.asarray(z, dtype=float).reshape(-1)
        return {name: float(v) for name, v in zip(self.coordinates, point, strict=True)}

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "relative": dict(self.relative),
            "payload": None if self.payload is None else self.payload.to_dict(),
        }


def default_uncertainty(
    nominal: StageParameters, *, tolerance: float = 0.1, cog_shift: float = 0.2
) -> UncertaintySet:
    """±``tolerance`` on every parameter and a payload moving the CoG by ±``cog_shift``.

    The setting of issue 5: ±10 % on all eleven stage parameters (the motor
    heights included, ``g`` not: see :meth:`UncertaintySet.uniform`) and a
    payload that moves ``L_g2`` by ±20 %.

    Parameters
    ----------
    nominal : StageParameters
        The nominal stage, SI units (its L_g2 sizes the payload).
    tolerance : float, optional
        Relative tolerance on every parameter (default 0.1, ±10 %).
    cog_shift : float, optional
        Relative shift of L_g2 at the payload's ends (default 0.2, ±20 %).

    Examples
    --------
    >>> u = default_uncertainty(StageParameters())
    >>> u.dimension, u.coordinates[-1]
    (12, 'payload')
    """
    return UncertaintySet.uniform(tolerance, payload=PayloadRange.cog_shift(nominal,
                                                                            fraction=cog_shift))



@dataclass(frozen=True)
class StageSample:
    """True stages drawn from an uncertainty set (the accepted ones only).

    Attributes
    ----------
    points : ndarray, shape (n, k)
        Their coordinates in the box.
    stages : tuple of StageParameters
    n_rejected : int
        Draws skipped because :class:`~stagedecouple.model.parameters.StageParameters`
        rejected the stage (not replaced by new draws).
    seed : int or None
    """

    points: FloatArray
    stages: tuple[StageParameters, ...]
    n_rejected: int
    seed: int | None

    def __len__(self) -> int:
        return len(self.stages)


def stages_at(
    nominal: StageParameters, uncertainty: UncertaintySet, points: FloatArray
) -> tuple[list[StageParameters | None], int]:
    """The true stage at each point of the box, None where it is rejected, and how many were.

    :meth:`UncertaintySet.stage` point by point: a point whose stage
    :class:`~stagedecouple.model.parameters.StageParameters` rejects is not a possible
    stage, and is skipped (None) and counted, never clipped.

    Parameters
    ----------
    nominal : StageParameters
        The nominal stage, SI units.
    uncertainty : UncertaintySet
        The box the points belong to.
    points : ndarray, shape (n, k)
        The points, one value in [-1, 1] per coordinate.

    Returns
    -------
    stages : list of StageParameters or None
        One a point, in order.
    rejected : int
        How many are None.

    Examples
    --------
    A CoG 50 mm above the CoR on a soft pitch spring, which at half its stiffness
    (``z = -1``) no longer holds it up:

    >>> high = StageParameters(K_y=3.0, L_g2=0.05)
    >>> u = UncertaintySet({"K_y": 0.5})
    >>> stages, rejected = stages_at(high, u, np.array([[0.0], [-1.0]]))
    >>> stages[0] == high, stages[1], rejected
    (True, None, 1)
    """
    stages: list[StageParameters | None] = []
    rejected = 0
    for z in points:
        try:
            stages.append(uncertainty.stage(nominal, z))
        except InputError:
            stages.append(None)
            rejected += 1
    return stages, rejected


def draw_stages(
    nominal: StageParameters, uncertainty: UncertaintySet, n: int, seed: int | None = 0
) -> StageSample:
    """``n`` draws, uniform in the box, from a seeded :func:`numpy.random.default_rng`.

    Draws whose stage is rejected are skipped and counted; the same seed gives
    the same sample (common random numbers for every drive).

    Parameters
    ----------
    nominal : StageParameters
        The nominal stage, SI units.
    uncertainty : UncertaintySet
        The box to draw from.
    n : int
        Number of draws.
    seed : int or None, optional
        Seed of the generator (default 0; None for a fresh one).

    Examples
    --------
    >>> p = StageParameters()
    >>> s = draw_stages(p, default_uncertainty(p), 5, seed=1)
    >>> len(s), s.n_rejected, s.points.shape
    (5, 0, (5, 12))
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise InputError(f"number of samples must be a non-negative integer, got {n!r}")
    points = uncertainty.sample(np.random.default_rng(seed), n)
    stages, rejected = stages_at(nominal, uncertainty, points)
    keep = [i for i, s in enumerate(stages) if s is not None]
    return StageSample(points[keep], tuple(s for s in stages if s is not None), rejected, seed)
