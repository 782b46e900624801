"""The batched interconnect by signal name, against python-control's ``interconnect``.

Random blocks (with and without feedthrough, algebraic loops, batches that broadcast,
continuous and sampled) are wired by our :func:`interconnect` and, one design at a time,
by :func:`control.interconnect` with summing junctions and auto-connection by name; the
two must have the same transfer functions and poles. Then the loop of Fig. 9 from its
parts, and the 2-DOF stage as a stage model against the closed forms of eqs. (3)–(7).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import control
import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.drive.split import hybrid_split, ratio_between
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import (
    DISTURBED_INPUTS,
    LOOP_OUTPUTS,
    assemble_loop,
    closed_loop,
    wire_loop,
)
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.interconnect import Terms, interconnect
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.model.lti import StateSpace, as_state_space, realize
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import closed_form
from stagedecouple.model.protocol import StageModel, signal_names
from stagedecouple.model.two_dof import TwoDofStage

FREQS = np.array([0.3, 2.0, 17.0, 140.0])


def random_block(rng: np.random.Generator, n: int, ins: Sequence[str], outs: Sequence[str],
                 batch: tuple[int, ...] = (), feedthrough: bool = True,
                 dt: float | None = None) -> StateSpace:
    """A random stable-ish block (its poles do not matter: the responses are compared)."""
    m, p = len(ins), len(outs)
    a = rng.standard_normal((*batch, n, n)) - 3.0 * np.eye(n)
    if dt is not None:
        a = 0.2 * rng.standard_normal((*batch, n, n))
    d = rng.standard_normal((*batch, p, m)) * 0.4 if feedthrough else np.zeros((*batch, p, m))
    return StateSpace(a, rng.standard_normal((*batch, n, m)), rng.standard_normal((*batch, p, n)),
                      d, dt=dt, inputs=tuple(ins), outputs=tuple(outs))


def oracle(blocks: Sequence[StateSpace], connections: Mapping[str, Terms],
           inputs: Sequence[str], outputs: Sequence[str], index: tuple[int, ...]) -> object:
    """python-control's interconnect of design ``index``: sums as summing junctions."""
    systems = []
    for k, blk in enumerate(blocks):
        one = blk if not blk.batch_shape else blk[tuple(min(i, s - 1) for i, s in
                                                        zip(index, blk.batch_shape, strict=True))]
        systems.append(StateSpace(one.A, one.B, one.C, one.D, dt=one.dt, inputs=one.inputs,
                                  outputs=one.outputs).to_control(f"b{k}"))
    dt = blocks[0].dt
    for name, terms in connections.items():
        items = [terms] if isinstance(terms, str) else list(terms)
        systems.append(control.summing_junction(inputs=items, output=name, name=f"sum_{name}",
                                                dt=0 if dt is None else dt))
    return control.interconnect(systems, inplist=list(inputs), outlist=list(outputs),
                                check_unused=False)


def assert_same(ours: StateSpace, blocks: Sequence[StateSpace],
                connections: Mapping[str, Terms], inputs: Sequence[str],
                outputs: Sequence[str]) -> None:
    assert ours.inputs == tuple(inputs) and ours.outputs == tuple(outputs)
    for index in np.ndindex(*ours.batch_shape):
        ref = oracle(blocks, connections, inputs, outputs, index)
        one = ours[index] if ours.batch_shape else ours
        theirs = as_state_space(ref, "oracle")
        assert one.n_states == theirs.n_states
        np.testing.assert_allclose(one.frequency_response(FREQS),
                                   theirs.frequency_response(FREQS), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(np.sort_complex(one.poles()),
                                   np.sort_complex(theirs.poles()), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("dt", [None, 0.01])
def test_feedback_loop_with_feedthrough_matches_control(dt: float | None) -> None:
    rng = np.random.default_rng(1)
    plant = random_block(rng, 3, ["u1", "u2"], ["y1", "y2"], (3,), feedthrough=False, dt=dt)
    ctrl = random_block(rng, 2, ["e1", "e2"], ["u1", "u2"], (3,), dt=dt)
    conns = {"e1": ("r1", "-y1"), "e2": ("r2", "-y2", "d")}
    ours = interconnect([plant, ctrl], conns, inputs=["r1", "r2", "d"],
                        outputs=["y1", "y2", "u1", "e2"])
    assert ours.batch_shape == (3,) and ours.dt == dt
    assert_same(ours, [plant, ctrl], conns, ["r1", "r2", "d"], ["y1", "y2", "u1", "e2"])


def test_algebraic_loop_is_solved_as_control_feedback_does() -> None:
    """A cycle through two feedthroughs (a → b, c → v → w → a): control.feedback's numbers."""
    rng = np.random.default_rng(2)
    first = random_block(rng, 2, ["a"], ["b", "c"], (2,))
    second = random_block(rng, 1, ["v"], ["w"], (2,))
    conns = {"a": ("r", "-w"), "v": ("b", "c")}
    ours = interconnect([first, second], conns, inputs=["r"], outputs=["w", "b", "a"])
    for i in range(2):
        f, g = first[i].to_control(), second[i].to_control()
        forward = g * control.ss([], [], [], [[1.0, 1.0]]) * f          # r − w → w
        sensitivity = control.feedback(1, forward)                     # a / r
        refs = [control.feedback(forward, 1), f[0, 0] * sensitivity, sensitivity]
        got = ours[i].frequency_response(FREQS)[:, 0]
        for k, ref in enumerate(refs):
            np.testing.assert_allclose(got[k], ref(2j * np.pi * FREQS), rtol=1e-9)


@pytest.mark.parametrize(("seed", "reader"), [(3, True), (4, True), (5, False), (6, False)])
def test_shared_blocks_joined_once_are_the_flat_interconnect(seed: int, reader: bool) -> None:
    """One plant and one controller (batch of one) with N filters: the two-step path (with
    a varying block reading another's output; without, the varying blocks enter linearly)."""
    rng = np.random.default_rng(seed)
    plant = random_block(rng, 4, ["f1", "f2", "t"], ["x", "th"], (1,), feedthrough=False)
    c1 = random_block(rng, 2, ["ex"], ["fs"])
    c2 = random_block(rng, 1, ["et"], ["t"])
    split = random_block(rng, 1, ["f"], ["f1", "f2"], (4,))
    back = random_block(rng, 1, ["f1"], ["z"], (4,), feedthrough=False)  # reads a varying block
    blocks = [plant, c1, split, c2, back] if reader else [plant, c1, split, c2]
    conns = {"ex": ("r", "-x"), "et": ("-th", "n"), "f": ("fs", "d", "-z") if reader
             else ("fs", "d")}
    ins, outs = ["r", "n", "d"], ["x", "th", "f1", "t", "ex"] + (["z"] if reader else [])
    ours = interconnect(blocks, conns, inputs=ins, outputs=outs)
    assert ours.batch_shape == (4,)
    assert_same(ours, blocks, conns, ins, outs)
    flat = interconnect([b if b.batch_shape == (4,) else StateSpace(
        *(np.broadcast_to(m, (4, *m.shape[-2:])) for m in (b.A, b.B, b.C, b.D)), dt=b.dt,
        inputs=b.inputs, outputs=b.outputs) for b in blocks], conns, inputs=ins, outputs=outs)
    np.testing.assert_allclose(ours.frequency_response(FREQS), flat.frequency_response(FREQS),
                               rtol=1e-10)


def test_singular_algebraic_loop_is_an_input_error() -> None:
    one = StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)),
                     dt=None, inputs=("u",), outputs=("y",))
    with pytest.raises(InputError, match=r"algebraic loop through y.*singular"):
        interconnect([one], {"u": ("y", "r")}, inputs=["r"], outputs=["y"])


def test_wiring_mistakes_name_the_signal() -> None:
    rng = np.random.default_rng(6)
    g = random_block(rng, 1, ["u"], ["y"])
    with pytest.raises(InputError, match="input 'u' reads 'u'"):
        interconnect([g], inputs=["r"], outputs=["y"])
    with pytest.raises(InputError, match="'y' is an output of two blocks"):
        interconnect([g, random_block(rng, 1, ["y"], ["y"])], inputs=["u"], outputs=["y"])
    with pytest.raises(InputError, match="all continuous or all sampled"):
        interconnect([g, random_block(rng, 1, ["y"], ["z"], dt=0.1)], inputs=["u"],
                     outputs=["z"])
    with pytest.raises(InputError, match="output 'q' reads 'q'"):
        interconnect([g], inputs=["u"], outputs=["q"])


def _fig9_oracle(plant: StateSpace, c1: StateSpace, c2: StateSpace, split: StateSpace) -> object:
    """Fig. 9 by python-control, every part a system and every sum a summing junction."""
    dt = 0 if plant.dt is None else plant.dt
    parts = [plant.to_control("plant"),
             c1.with_signals(("e_x",), ("fs",)).to_control("c1"),
             split.with_signals(("fx",), ("f_x1", "f_x2")).to_control("split"),
             c2.with_signals(("e_theta",), ("ts",)).to_control("c2"),
             control.summing_junction(["x_ref", "-x_m", "-n_x"], "e_x", dt=dt),
             control.summing_junction(["theta_ref", "-theta_y", "-n_theta"], "e_theta", dt=dt),
             control.summing_junction(["fs", "d_fx"], "fx", dt=dt),
             control.summing_junction(["ts", "d_tau"], "tau_y", dt=dt)]
    return control.interconnect(parts, inplist=list(DISTURBED_INPUTS),
                                outlist=list(LOOP_OUTPUTS), check_unused=False)


@pytest.mark.parametrize("rate", [None, 10e3])
def test_fig9_loop_is_controls_interconnect_of_its_parts(rate: float | None) -> None:
    p = StageParameters()
    drive = Hybrid().resolved(p)
    loop = closed_loop(p, drive, loop=LoopSettings(sample_rate_hz=rate)).disturbed
    c1, c2 = (realize(c.numerator, c.denominator) for c in design_axis_controllers(p))
    split = drive.split(p)
    plant = TwoDofStage.of(p).plant()
    if rate is not None:
        from stagedecouple.model.lti import tustin, zoh

        dt = 1.0 / rate
        plant, c1, c2, split = zoh(plant, dt), tustin(c1, dt), tustin(c2, dt), tustin(split, dt)
    ref = as_state_space(_fig9_oracle(plant, c1, c2, split), "oracle")
    assert loop.inputs == DISTURBED_INPUTS and loop.outputs == LOOP_OUTPUTS
    np.testing.assert_allclose(loop.frequency_response(FREQS), ref.frequency_response(FREQS),
                               rtol=1e-9, atol=1e-14)
    assert np.array_equal(assemble_loop(plant, c1, c2, split, rate).A, loop.A) or rate is None


def test_batched_loops_share_the_parts_that_do_not_vary() -> None:
    """N hybrids on one stage: the wired batch is each design's own loop."""
    p = StageParameters()
    cutoffs = np.array([5.0, 13.0, 40.0])
    a_r, a_g = (ratio_between(h, p.L_fx1, p.L_fx2) for h in (0.0, p.L_g2))
    split = hybrid_split(np.full(3, a_r), np.full(3, a_g), cutoffs)
    c1, c2 = (realize(c.numerator, c.denominator) for c in design_axis_controllers(p))
    batch = wire_loop(TwoDofStage.of(p).plant(), c1, c2, split)
    for i, cut in enumerate(cutoffs):
        one = closed_loop(p, Hybrid(low=0.0, high=p.L_g2, cutoff_hz=float(cut)),
                          loop=CONTINUOUS).disturbed
        np.testing.assert_allclose(batch[i].frequency_response(FREQS),
                                   one.frequency_response(FREQS), rtol=1e-10, atol=1e-16)


def test_two_dof_stage_is_a_stage_model_with_the_closed_forms() -> None:
    """plant() of the model is eqs. (3)–(7): g11 … g22 of a force at L_fx and τ_y."""
    p = StageParameters()
    model = TwoDofStage.of(p, p.replace(L_g2=-0.06))
    assert isinstance(model, StageModel)
    assert signal_names(model.actuators) == model.plant().inputs
    assert signal_names(model.sensors) == model.plant().outputs
    assert len(model.axes) == len(model.wrench) == model.pose_map().shape[-2]
    plant = model.plant()
    assert plant.batch_shape == (2,)
    for i, stage in enumerate((p, p.replace(L_g2=-0.06))):
        h = -0.02
        form = closed_form(stage, h).response(FREQS)     # [x_m, θ_y] × [f_x, τ_y]
        g = plant[i].frequency_response(FREQS)             # [x_m, θ_y] × [f_x1, f_x2, τ_y]
        a = ratio_between(h, stage.L_fx1, stage.L_fx2)
        np.testing.assert_allclose(g[:, 0] * a + g[:, 1] * (1 - a), form[:, 0], rtol=1e-10)
        np.testing.assert_allclose(g[:, 2], form[:, 1], rtol=1e-10)


def test_fixed_height_loop_batch_of_one_is_the_object_face() -> None:
    from stagedecouple.loop.batch import closed_loops, designs_from

    p = StageParameters()
    loops = closed_loops(designs_from([p], [FixedHeight("cog")], pole_hz=20.0))
    one = closed_loop(p, FixedHeight("cog")).disturbed
    np.testing.assert_allclose(loops[0].frequency_response(FREQS),
                               one.frequency_response(FREQS), rtol=1e-11)


def test_shared_parts_kept_between_calls_are_keyed_by_their_values() -> None:
    """A sweep's chunks reuse the joined shared parts; another stage must not get them."""
    cutoffs = np.array([6.0, 30.0])
    for stage in (StageParameters(), StageParameters().replace(L_g2=-0.06, J_y=0.13)):
        a_r, a_g = (ratio_between(h, stage.L_fx1, stage.L_fx2) for h in (0.0, stage.L_g2))
        split = hybrid_split(np.full(2, a_r), np.full(2, a_g), cutoffs)
        c1, c2 = (realize(c.numerator, c.denominator) for c in design_axis_controllers(stage))
        for _ in range(2):   # the second call meets its own parts again
            batch = wire_loop(TwoDofStage.of(stage).plant(), c1, c2, split)
            for i, cut in enumerate(cutoffs):
                one = closed_loop(stage, Hybrid(low=0.0, high=stage.L_g2,
                                                cutoff_hz=float(cut)),
                                  loop=CONTINUOUS).disturbed
                np.testing.assert_allclose(batch[i].frequency_response(FREQS),
                                           one.frequency_response(FREQS), rtol=1e-10,
                                           atol=1e-16)
