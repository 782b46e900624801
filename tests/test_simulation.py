"""Sampled systems from rest, by blocks and by the compiled sample loop: the sample loop's
numbers, python-control's too."""

from __future__ import annotations

import control
import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.simulation import (
    _blocks,
    _sample_loop,
    block_length,
    compiled_loop,
    simulate_from_rest,
    simulate_signals,
)
from stagedecouple.studies.batched_moves import stack_blocks


def sample_loop(system: StateSpace, u: np.ndarray) -> np.ndarray:
    """The textbook recursion, one sample at a time (the reference)."""
    x = np.zeros(system.n_states)
    y = np.empty((system.C.shape[0], u.shape[-1]))
    for k in range(u.shape[-1]):
        y[:, k] = system.C @ x + system.D @ u[:, k]
        x = system.A @ x + system.B @ u[:, k]
    return y


def every_path(system: StateSpace, u: np.ndarray) -> dict[str, np.ndarray]:
    """``simulate_from_rest``, the numpy blocks, and each unit of the compiled loop this CPU
    runs (shapes as ``simulate_from_rest``'s)."""
    batch, (n, m, p, k) = system.batch_shape, (system.n_states, u.shape[-2],
                                               system.C.shape[-2], u.shape[-1])
    a, b, c, d = (np.broadcast_to(getattr(system, x), (*batch, *getattr(system, x).shape[-2:]))
                  .reshape(-1, *getattr(system, x).shape[-2:]) for x in "ABCD")
    flat = u.reshape(-1, m, k)
    out = {"simulate_from_rest": simulate_from_rest(system, u),
           "blocks": _blocks(a, b, c, d, flat, n, m, p, k).reshape(*batch, p, k)}
    module = compiled_loop()
    if module is not None:
        for target in ("baseline", module.target()):
            out[target] = _sample_loop(module, a, b, c, d, flat, target).reshape(*batch, p, k)
    return out


def within_peak(got: np.ndarray, want: np.ndarray, tol: float = 1e-13) -> bool:
    peak = np.max(np.abs(want), axis=-1, keepdims=True)
    return bool(np.all(np.abs(got - want) <= tol * peak))


@pytest.mark.parametrize("samples", [1, 5, 31, 64, 65, 1000, 4001])
def test_the_blocks_are_the_sample_loop(samples: int) -> None:
    """Any length: shorter than a block, a whole number of blocks, one sample over."""
    loop = closed_loop(StageParameters(), Hybrid()).disturbed
    u = np.random.default_rng(samples).normal(size=(loop.B.shape[1], samples))
    want = sample_loop(loop, u)
    for path, got in every_path(loop, u).items():
        assert within_peak(got, want), path


def test_a_stack_is_each_system_alone_and_python_control_agrees() -> None:
    stages = [StageParameters(K_x1=k) for k in (1e3, 5e4, 2e5)]
    loops = [closed_loop(s, FixedHeight("cog"),
                         loop=LoopSettings(sample_rate_hz=5e3)).disturbed for s in stages]
    stack = stack_blocks(loops)
    u = np.random.default_rng(1).normal(size=(3, loops[0].B.shape[1], 700))
    y = simulate_from_rest(stack, u)
    assert y.shape == (3, loops[0].C.shape[0], 700)
    for i, lp in enumerate(loops):
        assert within_peak(y[i], sample_loop(lp, u[i]))
        oracle = control.forced_response(lp.to_control(), U=u[i]).outputs
        assert within_peak(y[i], np.asarray(oracle), 1e-12)


def test_two_batch_axes_and_no_samples() -> None:
    loops = [closed_loop(StageParameters(L_g2=-0.03 - 0.01 * i), Hybrid()).disturbed
             for i in range(6)]
    flat = stack_blocks(loops)
    stack = StateSpace(*(getattr(flat, m).reshape(2, 3, *getattr(flat, m).shape[1:])
                         for m in "ABCD"), dt=flat.dt)
    u = np.random.default_rng(2).normal(size=(2, 3, loops[0].B.shape[1], 50))
    y = simulate_from_rest(stack, u)
    assert y.shape == (2, 3, loops[0].C.shape[0], 50)
    assert within_peak(y[1, 2], sample_loop(loops[5], u[1, 2]))
    assert simulate_from_rest(stack, u[..., :0]).shape == (2, 3, loops[0].C.shape[0], 0)
    empty = StateSpace(*(getattr(flat, m)[:0] for m in "ABCD"), dt=flat.dt)  # no system
    for path, got in every_path(empty, u[0, :0]).items():
        assert got.shape == (0, loops[0].C.shape[0], 50), path


def test_a_pure_delay_and_a_feedthrough_are_exact() -> None:
    """x[k+1] = u[k], y = x + 2u: the output is u one sample late plus twice u now."""
    s = StateSpace(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.full((1, 1), 2.0),
                   dt=1.0)
    u = np.arange(1.0, 101.0)[None]
    want = 2.0 * u + np.concatenate([[[0.0]], u[:, :-1]], axis=1)
    for path, got in every_path(s, u).items():
        np.testing.assert_array_equal(got, want, err_msg=path)


compiled = pytest.mark.skipif(compiled_loop() is None, reason="the C sample loop is not built")


@compiled
@pytest.mark.parametrize("systems", [1, 2, 3, 4, 5, 8, 9, 13])
def test_the_compiled_loop_runs_each_system_as_alone(systems: int) -> None:
    """Systems in the lanes of one vector, of two (pairs of groups), and a partial group:
    each the textbook loop of that system alone, to rounding, however many beside it."""
    rng = np.random.default_rng(systems)
    n, m, p = 5, 3, 2
    a = rng.normal(size=(systems, n, n))
    a *= 0.95 / np.max(np.abs(np.linalg.eigvals(a)), axis=1)[:, None, None]
    stack = StateSpace(a, rng.normal(size=(systems, n, m)), rng.normal(size=(systems, p, n)),
                       rng.normal(size=(systems, p, m)), dt=1.0)
    u = rng.normal(size=(systems, m, 300))
    for path, got in every_path(stack, u).items():
        for i in range(systems):
            assert within_peak(got[i], sample_loop(stack[i], u[i])), (path, i)


def test_a_stack_may_share_its_input_and_output_matrices() -> None:
    """A batched A with one B, C and D: each system as alone, on every path."""
    a = np.stack([np.eye(2) * 0.5, np.eye(2) * 0.25, np.diag([0.1, 0.9])])
    stack = StateSpace(a, np.ones((2, 1)), np.ones((1, 2)), np.full((1, 1), 0.5), dt=1.0)
    u = np.random.default_rng(3).normal(size=(3, 1, 40))
    for path, got in every_path(stack, u).items():
        for i in range(3):
            alone = StateSpace(a[i], stack.B, stack.C, stack.D, dt=1.0)
            assert within_peak(got[i], sample_loop(alone, u[i])), (path, i)


@compiled
def test_the_compiled_loop_is_the_sample_loop_where_the_blocks_overflow() -> None:
    """An unstable mode the inputs never reach: the sample loop stays finite (the blocks'
    powers A^(L 2^j) overflow, which is why simulate_from_rest asks for stable systems)."""
    a = np.diag([0.5, 3.0])
    s = StateSpace(a, np.array([[1.0], [0.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)),
                   dt=1.0)
    u = np.ones((1, 2000))
    module = compiled_loop()
    got = _sample_loop(module, a[None], s.B[None], s.C[None], s.D[None], u[None])[0]
    np.testing.assert_allclose(got, sample_loop(s, u), rtol=1e-15, atol=0.0)
    with np.errstate(all="ignore"):
        assert not np.all(np.isfinite(_blocks(a[None], s.B[None], s.C[None], s.D[None],
                                              u[None], 2, 1, 1, 2000)))


@compiled
def test_the_compiled_loop_refuses_wrong_buffers_and_units() -> None:
    module = compiled_loop()
    a, b, c, d = np.eye(2)[None], np.ones((1, 2, 1)), np.ones((1, 1, 2)), np.zeros((1, 1, 1))
    u, y = np.ones((1, 1, 10)), np.empty((1, 1, 10))
    with pytest.raises(ValueError, match="u has"):
        module.simulate(a, b, c, d, u[..., :5], y, 1, 2, 1, 1, 10)
    with pytest.raises(ValueError, match="target"):
        module.simulate(a, b, c, d, u, y, 1, 2, 1, 1, 10, "avx1024")


def test_shorter_blocks_for_more_outputs_and_inputs() -> None:
    assert block_length(1, 2) == 16 and block_length(7, 6) == 8 and block_length(1, 1) == 16


@pytest.mark.parametrize("blocks", [2, 3, 7, 8, 9, 300])
def test_the_scan_over_blocks_is_the_recursion(blocks: int) -> None:
    """Any number of blocks, a power of two and one either side (the prefix scan)."""
    loop = closed_loop(StageParameters(), Hybrid()).disturbed
    length = block_length(loop.C.shape[0], loop.B.shape[1])
    u = np.random.default_rng(blocks).normal(size=(loop.B.shape[1], blocks * length - 3))
    want = sample_loop(loop, u)
    for path, got in every_path(loop, u).items():
        assert within_peak(got, want), path


def test_bad_input_is_refused() -> None:
    s = StateSpace(np.eye(2) * 0.5, np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)), dt=1.0)
    with pytest.raises(InputError, match="inputs must be shaped"):
        simulate_from_rest(s, np.ones((2, 10)))
    with pytest.raises(InputError, match="sampled"):
        simulate_from_rest(StateSpace(s.A, s.B, s.C, s.D), np.ones((1, 10)))


def test_signals_by_name_are_the_columns_and_rows_of_the_positional_run() -> None:
    loop = closed_loop(StageParameters(), Hybrid()).disturbed  # 6 inputs, 7 outputs, named
    rng = np.random.default_rng(3)
    d_tau, n_x = rng.normal(size=300), rng.normal(size=300) * 1e-6
    u = np.zeros((len(loop.inputs), 300))
    u[loop.inputs.index("d_tau")], u[loop.inputs.index("n_x")] = d_tau, n_x
    full = simulate_from_rest(loop, u)
    named = simulate_signals(loop, {"n_x": n_x, "d_tau": d_tau}, outputs=("tau_y", "x_m"))
    assert list(named) == ["tau_y", "x_m"]
    for name, y in named.items():
        ref = full[loop.outputs.index(name)]
        assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))
    everything = simulate_signals(loop, {"d_tau": d_tau})
    assert tuple(everything) == loop.outputs
    with pytest.raises(InputError, match="unknown input 'd_fz'"):
        simulate_signals(loop, {"d_fz": d_tau})
    with pytest.raises(InputError, match="unknown output 'y_m'"):
        simulate_signals(loop, {"d_tau": d_tau}, outputs=["y_m"])
