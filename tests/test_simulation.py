"""Sampled systems from rest by blocks: the sample loop's numbers, python-control's too."""

from __future__ import annotations

import control
import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import closed_loop
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.simulation import block_length, simulate_from_rest
from stagedecouple.studies.batched_moves import stack_blocks


def sample_loop(system: StateSpace, u: np.ndarray) -> np.ndarray:
    """The textbook recursion, one sample at a time (the reference)."""
    x = np.zeros(system.n_states)
    y = np.empty((system.C.shape[0], u.shape[-1]))
    for k in range(u.shape[-1]):
        y[:, k] = system.C @ x + system.D @ u[:, k]
        x = system.A @ x + system.B @ u[:, k]
    return y


def within_peak(got: np.ndarray, want: np.ndarray, tol: float = 1e-13) -> bool:
    peak = np.max(np.abs(want), axis=-1, keepdims=True)
    return bool(np.all(np.abs(got - want) <= tol * peak))


@pytest.mark.parametrize("samples", [1, 5, 31, 64, 65, 1000, 4001])
def test_the_blocks_are_the_sample_loop(samples: int) -> None:
    """Any length: shorter than a block, a whole number of blocks, one sample over."""
    loop = closed_loop(StageParameters(), Hybrid(), sample_rate_hz=10e3).disturbed
    u = np.random.default_rng(samples).normal(size=(loop.B.shape[1], samples))
    assert within_peak(simulate_from_rest(loop, u), sample_loop(loop, u))


def test_a_stack_is_each_system_alone_and_python_control_agrees() -> None:
    stages = [StageParameters(K_x1=k) for k in (1e3, 5e4, 2e5)]
    loops = [closed_loop(s, FixedHeight("cog"), sample_rate_hz=5e3).disturbed for s in stages]
    stack = stack_blocks(loops)
    u = np.random.default_rng(1).normal(size=(3, loops[0].B.shape[1], 700))
    y = simulate_from_rest(stack, u)
    assert y.shape == (3, loops[0].C.shape[0], 700)
    for i, lp in enumerate(loops):
        assert within_peak(y[i], sample_loop(lp, u[i]))
        oracle = control.forced_response(lp.to_control(), U=u[i]).outputs
        assert within_peak(y[i], np.asarray(oracle), 1e-12)


def test_two_batch_axes_and_no_samples() -> None:
    loops = [closed_loop(StageParameters(L_g2=-0.03 - 0.01 * i), Hybrid(),
                         sample_rate_hz=10e3).disturbed for i in range(6)]
    flat = stack_blocks(loops)
    stack = StateSpace(*(getattr(flat, m).reshape(2, 3, *getattr(flat, m).shape[1:])
                         for m in "ABCD"), dt=flat.dt)
    u = np.random.default_rng(2).normal(size=(2, 3, loops[0].B.shape[1], 50))
    y = simulate_from_rest(stack, u)
    assert y.shape == (2, 3, loops[0].C.shape[0], 50)
    assert within_peak(y[1, 2], sample_loop(loops[5], u[1, 2]))
    assert simulate_from_rest(stack, u[..., :0]).shape == (2, 3, loops[0].C.shape[0], 0)


def test_a_pure_delay_and_a_feedthrough_are_exact() -> None:
    """x[k+1] = u[k], y = x + 2u: the output is u one sample late plus twice u now."""
    s = StateSpace(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.full((1, 1), 2.0),
                   dt=1.0)
    u = np.arange(1.0, 101.0)[None]
    want = 2.0 * u + np.concatenate([[[0.0]], u[:, :-1]], axis=1)
    np.testing.assert_array_equal(simulate_from_rest(s, u), want)


def test_shorter_blocks_for_more_outputs_and_inputs() -> None:
    assert block_length(1, 2) == 16 and block_length(7, 6) == 8 and block_length(1, 1) == 16


@pytest.mark.parametrize("blocks", [2, 3, 7, 8, 9, 300])
def test_the_scan_over_blocks_is_the_recursion(blocks: int) -> None:
    """Any number of blocks, a power of two and one either side (the prefix scan)."""
    loop = closed_loop(StageParameters(), Hybrid(), sample_rate_hz=10e3).disturbed
    length = block_length(loop.C.shape[0], loop.B.shape[1])
    u = np.random.default_rng(blocks).normal(size=(loop.B.shape[1], blocks * length - 3))
    assert within_peak(simulate_from_rest(loop, u), sample_loop(loop, u))


def test_bad_input_is_refused() -> None:
    s = StateSpace(np.eye(2) * 0.5, np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)), dt=1.0)
    with pytest.raises(InputError, match="inputs must be shaped"):
        simulate_from_rest(s, np.ones((2, 10)))
    with pytest.raises(InputError, match="sampled"):
        simulate_from_rest(StateSpace(s.A, s.B, s.C, s.D), np.ones((1, 10)))
