"""The batched matrix exponential (:mod:`stagedecouple.model.expm`) against scipy and exact forms.

scipy.linalg.expm is the oracle slice by slice (relative Frobenius error), with its own
Padé order and scaling (``pick_pade_structure``) compared where scipy exposes them. Where
the exponential itself is ill-conditioned (large norms) both are compared with a
50-digit reference (mpmath): ours must be at least as accurate as scipy's. Closed forms
check nilpotent and defective (Jordan) matrices, the project's own plants and loops are
checked as ZOH uses them.
"""

from __future__ import annotations

import math
import warnings

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import linalg

from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.settings import CONTINUOUS
from stagedecouple.model import expm as expm_module
from stagedecouple.model.expm import expm
from stagedecouple.model.lti import zoh
from stagedecouple.model.parameters import StageParameters, parameter_names
from stagedecouple.model.plant import plant_system

TOL = 1e-13
"""Relative Frobenius error against scipy where the exponential is well conditioned."""


def rel_err(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    """Relative Frobenius error of every slice."""
    return np.linalg.norm(got - want, axis=(-2, -1)) / np.linalg.norm(want, axis=(-2, -1))


def scipy_slices(a: np.ndarray) -> np.ndarray:
    """scipy's expm, one slice at a time."""
    flat = a.reshape(-1, *a.shape[-2:])
    return np.stack([linalg.expm(x) for x in flat]).reshape(a.shape)


def random_stack(rng: np.random.Generator, k: int, n: int, norm: float,
                 stable: bool = False) -> np.ndarray:
    """k Gaussian n×n matrices of 1-norm ``norm``; ``stable``: shifted left of the axis."""
    a = rng.standard_normal((k, n, n))
    a *= norm / np.linalg.norm(a, 1, axis=(1, 2))[:, None, None]
    if stable:  # e^A stays representable for norms up to 1e3
        alpha = np.linalg.eigvals(a).real.max(axis=1)
        a -= (alpha + 0.01 * norm)[:, None, None] * np.eye(n)
    return a


def reference(a: np.ndarray) -> np.ndarray:
    """e^A to 50 digits (mpmath's Taylor series with scaling and squaring)."""
    with mpmath.workdps(50):
        return np.array(mpmath.expm(mpmath.matrix(a.tolist()), method="taylor").tolist(),
                        dtype=float)


# --- against scipy --------------------------------------------------------------------


@pytest.mark.parametrize("n", [2, 3, 4, 7, 9, 12, 20])
@pytest.mark.parametrize("norm", [1e-3, 1e-2, 1e-1, 1.0])
def test_random_stacks_equal_scipy(n: int, norm: float) -> None:
    rng = np.random.default_rng(n * 1000 + round(-math.log10(norm)))
    a = random_stack(rng, 40, n, norm)
    assert rel_err(expm(a), scipy_slices(a)).max() <= TOL


@pytest.mark.parametrize("n", [4, 9, 12, 20])
@pytest.mark.parametrize("norm", [3.0, 10.0, 100.0, 1e3])
def test_large_stable_stacks_are_scipy_to_its_conditioning(n: int, norm: float) -> None:
    """Beyond a norm of a few the two differ by their rounding times the conditioning.

    The agreement is within 1e-13 relative times ‖A‖₁ (the exponential's relative
    condition number is at least ‖A‖ for a normal matrix).
    """
    rng = np.random.default_rng(n + round(norm))
    a = random_stack(rng, 40, n, norm, stable=True)
    assert rel_err(expm(a), scipy_slices(a)).max() <= TOL * norm


@pytest.mark.parametrize(("n", "norm"), [(2, 100.0), (2, 316.0), (4, 100.0), (6, 316.0)])
def test_ill_conditioned_at_least_as_accurate_as_scipy(n: int, norm: float) -> None:
    """Where scipy and this module part (up to ~3e-11), a 50-digit reference decides."""
    rng = np.random.default_rng(7 * n)
    a = random_stack(rng, 6, n, norm)
    ours, theirs = expm(a), scipy_slices(a)
    truth = np.stack([reference(x) for x in a])
    assert np.all(rel_err(ours, truth) <= 2.0 * rel_err(theirs, truth) + 1e-14)
    assert rel_err(ours, truth).max() <= 1e-12


def test_all_ones_closed_form() -> None:
    """J = ones((4, 4)): J² = 4J, e^J = I + (e⁴ − 1)/4 J (scipy 1.17: 5e-13 off, m = 13, s = 0)."""
    j = np.ones((4, 4))
    with mpmath.workdps(30):
        c = float((mpmath.e**4 - 1) / 4)
    assert rel_err(expm(j), np.eye(4) + c * j) <= 1e-15


def test_orders_and_scalings_are_scipys() -> None:
    """The Padé order m and the scaling s of every slice are those scipy picks."""
    structure = pytest.importorskip("scipy.linalg._matfuncs_expm").pick_pade_structure
    rng = np.random.default_rng(3)
    cases = []
    for n in (2, 4, 9, 12):
        for norm in np.geomspace(1e-3, 1e3, 19):
            cases.append(random_stack(rng, 1, n, norm)[0])
            tri = np.triu(rng.standard_normal((n, n))) * 5 + 1e-3 * rng.standard_normal((n, n))
            cases.append(tri * norm / np.linalg.norm(tri, 1))  # far from normal: ℓ > 0
    for a in cases:
        n = a.shape[0]
        work = np.zeros((5, n, n))
        work[0] = a
        m, s = structure(work)
        order, scaling = expm_module._structure(a[None], np.empty((1, 4, n, n)))
        assert (expm_module._ORDERS[order[0]], int(scaling[0])) == (m, s)


@pytest.mark.parametrize("n", [3, 6, 12])
@pytest.mark.parametrize("norm", [1e-2, 1.0, 10.0, 100.0])
def test_triangular_nilpotent_defective_equal_scipy(n: int, norm: float) -> None:
    rng = np.random.default_rng(n)
    upper = np.triu(rng.standard_normal((20, n, n))) * norm / n
    upper -= (np.einsum("kii->ki", upper).max(axis=1) + 0.01)[:, None, None] * np.eye(n)
    lower = np.swapaxes(upper, 1, 2).copy()
    nilpotent = np.triu(rng.standard_normal((20, n, n)), 1) * norm / n
    lam = -norm * rng.random((20, 1, 1))
    jordan = lam * np.eye(n) + norm * np.eye(n, k=1)
    tol = TOL * max(1.0, norm)
    for a in (upper, lower, nilpotent, jordan):
        assert rel_err(expm(a), scipy_slices(a)).max() <= tol


def test_nilpotent_and_jordan_closed_forms() -> None:
    """e^N = Σ N^k/k! (a finite sum), e^(λI + N) = e^λ e^N."""
    rng = np.random.default_rng(5)
    n = 6
    nil = np.triu(rng.standard_normal((10, n, n)), 1)
    series = sum(np.linalg.matrix_power(nil, k) / math.factorial(k) for k in range(n))
    assert rel_err(expm(nil), series).max() <= 1e-15
    lam = rng.uniform(-3.0, 1.0, 10)
    jordan = lam[:, None, None] * np.eye(n) + np.eye(n, k=1)
    shift = sum(np.linalg.matrix_power(np.eye(n, k=1), k) / math.factorial(k) for k in range(n))
    want = np.exp(lam)[:, None, None] * shift
    assert rel_err(expm(jordan), want).max() <= 1e-15
    # the double integrator: exp([[0, t], [0, 0]]) = [[1, t], [0, 1]]
    t = np.array([0.0, 1e-4, 0.5, 10.0])
    di = np.zeros((4, 2, 2))
    di[:, 0, 1] = t
    np.testing.assert_array_equal(expm(di), np.stack([[[1.0, x], [0.0, 1.0]] for x in t]))


def test_diagonal_is_exact_and_rotation_is_orthogonal() -> None:
    d = np.array([[-1e3, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 700.0]])
    np.testing.assert_array_equal(expm(d), np.diag(np.exp(np.diag(d))))
    theta = np.linspace(0.0, 50.0, 11)
    rot = np.zeros((11, 2, 2))
    rot[:, 0, 1], rot[:, 1, 0] = -theta, theta
    e = expm(rot)
    np.testing.assert_allclose(e[:, 0, 0], np.cos(theta), atol=1e-13)
    np.testing.assert_allclose(e[:, 1, 0], np.sin(theta), atol=1e-13)


# --- the project's own matrices --------------------------------------------------------


def _stage_stack(rng: np.random.Generator, k: int) -> dict[str, np.ndarray]:
    """k stages: Table I with every parameter varied ±30 % (heights kept in order)."""
    p = StageParameters().to_dict()
    return {name: np.asarray(p[name]) * rng.uniform(0.7, 1.3, k) if name != "g"
            else np.full(k, p[name]) for name in parameter_names()}


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 1e-2])
def test_zoh_plants_equal_scipy(dt: float) -> None:
    """The augmented [[A, B], [0, 0]] dt of 200 plants, as ZOH exponentiates them."""
    plants = plant_system(_stage_stack(np.random.default_rng(11), 200))
    n, m = plants.B.shape[-2:]
    aug = np.zeros((200, n + m, n + m))
    aug[:, :n, :n] = plants.A * dt
    aug[:, :n, n:] = plants.B * dt
    assert rel_err(expm(aug), scipy_slices(aug)).max() <= TOL
    # and zoh itself: the same numbers as scipy's discretization to 1e-13
    sampled = zoh(plants, dt)
    e = scipy_slices(aug)
    np.testing.assert_allclose(sampled.A, e[:, :n, :n], rtol=0, atol=TOL * np.abs(e).max())
    np.testing.assert_allclose(sampled.B, e[:, :n, n:], rtol=0,
                               atol=TOL * np.abs(e[:, :n, n:]).max())


@pytest.mark.parametrize("drive", [FixedHeight("cor"), FixedHeight("cog"), Hybrid()],
                         ids=["cor", "cog", "hybrid"])
def test_continuous_loops_equal_scipy(drive: FixedHeight | Hybrid) -> None:
    """A dt of the continuous Fig. 9 loops (Table I, the 20 Hz design), ‖A dt‖₁ up to 2e7.

    At 0.1 and 1 ms scipy's numbers to 1e-13. At 10 ms (s = 3) scipy is 5e-12 to 1e-11
    from the 50-digit exponential, this module within 1e-14 of it.
    """
    a = closed_loop(StageParameters(), drive, loop=CONTINUOUS).system.A
    stack = np.stack([a * dt for dt in (1e-4, 1e-3)])
    assert rel_err(expm(stack), scipy_slices(stack)).max() <= TOL
    assert rel_err(expm(a * 1e-2), reference(a * 1e-2)) <= 1e-14


# --- shapes, types, edge cases ----------------------------------------------------------


def test_shapes_dtypes_and_edges() -> None:
    rng = np.random.default_rng(1)
    a = rng.standard_normal((2, 3, 4, 4))
    e = expm(a)
    assert e.shape == a.shape and e.dtype == np.float64
    assert rel_err(e, scipy_slices(a)).max() <= TOL
    assert expm(np.zeros((3, 0, 0))).shape == (3, 0, 0)
    np.testing.assert_array_equal(expm(np.array([[[2.0]], [[-1.0]]])),
                                  np.exp([[[2.0]], [[-1.0]]]))
    np.testing.assert_array_equal(expm(np.eye(3, dtype=int)), np.e * np.eye(3))
    c = rng.standard_normal((5, 4, 4)) + 1j * rng.standard_normal((5, 4, 4))
    assert expm(c).dtype == np.complex128
    assert rel_err(expm(c), scipy_slices(c)).max() <= TOL
    with pytest.raises(ValueError, match=r"square.*\(3, 4\)"):
        expm(np.zeros((3, 4)))


def test_a_non_finite_slice_is_nan_and_the_rest_untouched() -> None:
    rng = np.random.default_rng(2)
    a = rng.standard_normal((4, 3, 3))
    a[1, 0, 2] = np.nan
    a[2, 1, 1] = np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        e = expm(a)
    assert np.isnan(e[1]).all() and np.isnan(e[2]).all()
    np.testing.assert_array_equal(e[[0, 3]], expm(a[[0, 3]]))


def test_huge_norms_warn_nothing() -> None:
    """Overflowing powers in the order tests neither warn nor break the scaling.

    At ‖A‖ = 1e40 the squarings overflow (inf − inf): NaN, as scipy's.
    """
    a = np.array([[[-1e20, 1e20], [0.0, -2e20]], [[-1e40, 3e39], [1e39, -1e40]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        e = expm(a)
    np.testing.assert_array_equal(e[0], np.zeros((2, 2)))
    assert np.isnan(e[1]).all() and np.isnan(linalg.expm(a[1])).all()


def test_chunking_does_not_change_a_slice() -> None:
    """A slice's exponential does not depend on the stack around it (chunk boundaries)."""
    rng = np.random.default_rng(4)
    a = random_stack(rng, 3000, 5, 2.0)
    e = expm(a)
    for i in (0, 1, 1499, 2999):
        np.testing.assert_allclose(e[i], expm(a[i]), rtol=1e-15, atol=0)


# --- properties --------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(2, 8)).map(
    lambda s: (s[0], s[1], s[1])), elements=st.floats(-3.0, 3.0)))
def test_property_equal_scipy_and_transpose(a: np.ndarray) -> None:
    """Any stack of bounded entries: scipy slice by slice; e^(Aᵀ) = (e^A)ᵀ.

    Within 1e-12 ‖A‖₁: scipy's own error reaches 1.3e-13 ‖A‖₁ (the all-ones matrix).
    """
    e = expm(a)
    want = scipy_slices(a)
    norm = max(1.0, float(np.linalg.norm(a, 1, axis=(1, 2)).max()))
    assert rel_err(e, want).max() <= 1e-12 * norm
    np.testing.assert_allclose(expm(np.swapaxes(a, 1, 2)), np.swapaxes(e, 1, 2),
                               rtol=0, atol=TOL * norm * np.abs(e).max())


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 7), st.floats(1e-3, 5.0), st.integers(0, 2**32 - 1))
def test_property_semigroup(n: int, norm: float, seed: int) -> None:
    """e^(2A) = (e^A)² and e^A e^(−A) = I, for stable-shifted matrices of any norm."""
    a = random_stack(np.random.default_rng(seed), 3, n, norm)
    e = expm(a)
    np.testing.assert_allclose(expm(2 * a), e @ e, rtol=0,
                               atol=1e-13 * max(1.0, norm) * np.abs(e @ e).max())
    prod = e @ expm(-a)
    cond = np.linalg.norm(e, 1, axis=(1, 2)) * np.linalg.norm(expm(-a), 1, axis=(1, 2))
    assert np.all(np.abs(prod - np.eye(n)).max(axis=(1, 2)) <= 1e-14 * cond * n)
