"""The sampled controller of a design as one value, and its ``controller.json`` document.

:func:`sampled_controller` takes a stage, a drive and the loop settings (what a
design file holds, :mod:`stagedecouple.loop.design_file`), designs c1 and c2 as
the simulation does (:func:`~stagedecouple.loop.design.design_axis_controllers`)
and discretizes them and the force split by Tustin, part by part, into
second-order sections (:mod:`stagedecouple.export.sos`). The controller runs,
once a sample,

    e_x = x_ref − x_m,  e_θ = θ_ref − θ_y,
    f_x* = c1(e_x) + r_fx,  f_x1 = a(f_x*),  f_x2 = f_x* − f_x1,  τ_y = c2(e_θ) + r_τ,

which is the block ``K`` of :func:`stagedecouple.loop.closed.sampled_parts`, with
the excitations r_fx, r_τ where the virtual experiment adds them (``d_fx``, ``d_tau``:
before the split). With actuator limits (:class:`~stagedecouple.loop.design_file.Limits`)
f_x* is scaled by the largest factor in [0, 1] that keeps both motors within the
force limit (the split then runs on what is applied), τ_y is clipped to the
torque limit, and each controller is conditioned on its own share of what was
applied (the realizable reference, :data:`ANTI_WINDUP`: a limit's factor k cuts
k·c1 of c1 and k·r_fx of the excitation, and only c1's cut is charged to c1).
A hybrid drive is exported in the one-filter form of Fig. 7(d) (a Fig. 7(c)
design has the same forces). The computation delay of the design's ``[loop]`` is
recorded, not built in: it is the target's own time from sampling to output.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.export.sos import (
    Sections,
    controller_sections,
    hold_states,
    split_sections,
    steady_states,
)
from stagedecouple.io.atomic import write_text_atomic
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.design_file import Limits, LoopSettings
from stagedecouple.model.parameters import StageParameters

__all__ = ["ANTI_WINDUP", "CONTROLLER_INPUTS", "CONTROLLER_OUTPUTS", "FAULT_INIT",
           "FAULT_OVERFLOW", "FORMAT_VERSION", "SampledController", "sampled_controller",
           "write_controller"]

FORMAT_VERSION = 2
"""The version of ``controller.json`` (2: six inputs, limits, anti-windup, fault, init)."""

CONTROLLER_INPUTS = (("x_ref", "m"), ("theta_ref", "rad"), ("x_m", "m"), ("theta_y", "rad"),
                     ("r_fx", "N"), ("r_tau", "N m"))
"""The controller's inputs in order, with their SI units (r_fx, r_tau: excitations)."""

CONTROLLER_OUTPUTS = (("f_x1", "N"), ("f_x2", "N"), ("tau_y", "N m"))
"""The controller's outputs in order (the plant inputs), with their SI units."""

FAULT_INIT = 1 << len(CONTROLLER_INPUTS)
"""The fault bit of a refused init (``SD_FAULT_INIT``); bit i is input i not finite."""

FAULT_OVERFLOW = 1 << (len(CONTROLLER_INPUTS) + 1)
"""The fault bit of finite inputs that overflowed (``SD_FAULT_OVERFLOW``)."""

STRUCTURE = (
    "if any input is not finite: hold the last outputs, set the input's fault bit, stop",
    "e_x = x_ref - x_m", "e_theta = theta_ref - theta_y",
    "v = c1(e_x) (output only)", "f_x = v + r_fx",
    "f_x1 = split(f_x) (output only)", "f_x2 = f_x - f_x1",
    "with force_max_n, if |f_x1| or |f_x2| > force_max_n: f_x = k f_x with the largest k in "
    "[0, 1] such that |split(k f_x)| and |k f_x - split(k f_x)| <= force_max_n (split(u) = "
    "gain u + split(0)), f_x1 = split(f_x), f_x2 = f_x - f_x1 (both clipped to the limit), "
    "e_x = (k v - c1(0)) / gain(c1), c1(0) its output at zero input (that is e_x + (k - 1) v "
    "/ gain(c1) without the cancellation: c1's share of the applied k (v + r_fx) is k v; the "
    "excitation's excess (1 - k) r_fx is not charged to c1)",
    "v = c2(e_theta) (output only)", "tau_y = v + r_tau",
    "with torque_max_nm, if |tau_y| > torque_max_nm: t = tau_y clipped to the limit, "
    "k = t / tau_y, e_theta = (k v - c2(0)) / gain(c2), tau_y = t",
    "new states (on a copy): c1 updated with e_x, the split with f_x, c2 with e_theta",
    "if e_x, e_theta, f_x, f_x1, f_x2, tau_y or a new state is not finite (finite inputs "
    "that overflow): hold the last outputs, keep the old states, set the overflow fault bit, "
    "stop",
    "keep the new states; out = (f_x1, f_x2, tau_y), kept as the last outputs",
)
"""What the controller computes each sample, in order."""

ANTI_WINDUP = (
    "realizable reference (Hanus' conditioning): when a limit is hit, the controller's input "
    "is replaced by the one that would have made it write its share of what was applied, "
    "e' = e + (k - 1) v / gain (v: its output, k: the limit's factor, applied = k (v + r) "
    "with r the excitation, so its share is k v; gain: the controller's feedthrough, the "
    "product of the sections' beta0), computed as e' = (k v - c(0)) / gain (c(0): its "
    "output at zero input; v = gain e + c(0)), which does not cancel a huge e; "
    "the states are updated with e'; the states are "
    "those of the linear controller that wrote exactly its applied share, and an excitation "
    "beyond a limit is not charged to it. Without a limit hit e' is e: "
    "the controller is the linear one, operation for operation. The conditioned loop's extra "
    "poles are the controller's zeros (inside the unit circle: checked at export)."
)
"""The anti-windup scheme of the generated code (``controller.json`` ``anti_windup``)."""


@dataclass(frozen=True)
class SampledController:
    """c1, c2 and the force split of one design, sampled, as second-order sections.

    Parameters
    ----------
    stage : StageParameters
        The stage the controllers and the split were designed on.
    drive : Drive
        The drive, resolved on the stage (a hybrid in the form of Fig. 7(d)).
    loop : LoopSettings
        Pole frequency (Hz), sample rate (Hz), nominal model, computation delay (samples).
    c1 : Sections
        e_x (m) → f_x (N).
    c2 : Sections
        e_θ (rad) → τ_y (N·m).
    split : Sections
        f_x (N) → f_x1 (N); ``f_x2 = f_x − f_x1``.
    limits : Limits
        The actuator limits the code applies (none by default).
    """

    stage: StageParameters
    drive: Drive
    loop: LoopSettings
    c1: Sections
    c2: Sections
    split: Sections
    limits: Limits = field(default_factory=Limits)

    def hold(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The states ``(w0, w1)`` per section of c1, the split and c2 at rest, per unit.

        c1 and c2 per newton (newton metre) of the output they hold at zero error
        (:func:`~stagedecouple.export.sos.hold_states`), the split per newton of
        f_x (:func:`~stagedecouple.export.sos.steady_states`): what
        ``sd_controller_init`` sets.

        Examples
        --------
        >>> c = sampled_controller(StageParameters(), Hybrid(), LoopSettings())
        >>> [h.shape for h in c.hold()]
        [(2, 2), (1, 2), (2, 2)]
        """
        return hold_states(self.c1), steady_states(self.split), hold_states(self.c2)

    def split_offset(self) -> tuple[int, float] | None:
        """Where ``sd_controller_init`` puts f_x1's departure from the split's steady ratio.

        The last section of the split with every pole inside the unit circle, and
        the factor from an offset of its ``w0`` to the offset of f_x1 (the β0 of
        the sections after it, inverted); ``None`` for a split without dynamics
        (a fixed height: the forces take its ratio).

        Examples
        --------
        >>> c = sampled_controller(StageParameters(), Hybrid(), LoopSettings())
        >>> c.split_offset()
        (0, 1.0)
        """
        rows = self.split.delta
        stable = [i for i, r in enumerate(rows)
                  if np.all(np.abs(1.0 + np.roots([1.0, r[4], r[5]])) < 1.0 - 1e-12)]
        if not stable:
            return None
        i = stable[-1]
        return i, float(1.0 / np.prod(rows[i + 1:, 0]))

    @property
    def sample_rate_hz(self) -> float:
        """The rate the controller must be called at, Hz."""
        assert self.loop.sample_rate_hz is not None  # sampled_controller refuses None
        return self.loop.sample_rate_hz

    @property
    def filters(self) -> tuple[Sections, Sections, Sections]:
        """``(c1, split, c2)``, in the order the controller runs them."""
        return self.c1, self.split, self.c2

    def to_dict(self) -> dict[str, Any]:
        """The ``controller.json`` document (plain JSON values).

        Examples
        --------
        >>> c = sampled_controller(StageParameters(), Hybrid(), LoopSettings())
        >>> d = c.to_dict()
        >>> d["sample_rate_hz"], [f["name"] for f in d["filters"]], d["drive"]["kind"]
        (10000.0, ['c1', 'split', 'c2'], 'hybrid')
        """
        from stagedecouple import __version__

        limits = self.limits
        hold_c1, hold_split, hold_c2 = self.hold()
        offset = self.split_offset()
        return {
            "format": "stagedecouple-controller",
            "format_version": FORMAT_VERSION,
            "tool": f"stagedecouple {__version__}",
            "sample_rate_hz": self.sample_rate_hz,
            "sample_time_s": 1.0 / self.sample_rate_hz,
            "discretization": "Tustin (bilinear, no prewarping), each filter on its own, "
                              "as the simulation samples the controller",
            "inputs": [{"name": n, "unit": u} for n, u in CONTROLLER_INPUTS],
            "outputs": [{"name": n, "unit": u} for n, u in CONTROLLER_OUTPUTS],
            "structure": list(STRUCTURE),
            "filters": [f.to_dict() for f in self.filters],
            "limits": {
                "force_max_n": limits.force_max_n,
                "torque_max_nm": limits.torque_max_nm,
                "note": "null: no limit. The force limit scales f_x = c1 + r_fx before the "
                        "split by one factor in [0, 1], so f_x1 + f_x2 is the scaled f_x and "
                        "the split's states run on what is applied; the torque limit clips "
                        "tau_y",
            },
            "anti_windup": {
                "scheme": "realizable reference",
                "description": ANTI_WINDUP,
                "gain": {f.name: f.gain for f in (self.c1, self.c2)},
            },
            "fault": "an input that is not finite (NaN, +-inf) holds the last outputs, enters "
                     "no state and sets bit i (1 << i) of the fault word for in[i]; finite "
                     "inputs that overflow (an error, f_x, f_x1, f_x2, tau_y or a new state "
                     "not finite) do the same and set bit 7 (overflow); a value given to init "
                     "that is not finite, or whose states are not, sets bit 6 and leaves the "
                     "states at zero; the bits are latched; reset and init clear the word",
            "fault_bits": {**{n: 1 << i for i, (n, _) in enumerate(CONTROLLER_INPUTS)},
                           "init": FAULT_INIT, "overflow": FAULT_OVERFLOW},
            "init": {
                "arguments": ["x_m", "theta_y", "f_x1", "f_x2", "tau_y"],
                "description": "the forces (scaled into the limits as a step would) are held "
                               "at zero error: c1's states are f_x * hold.c1 (f_x = f_x1 + "
                               "f_x2), c2's tau_y * hold.c2, the split's f_x * hold.split, "
                               "the Kahan compensations zero; then w0 of the split's section "
                               "split_offset.section is raised by split_offset.scale * "
                               "(f_x1 - split(f_x)) so that the first f_x1 is the one given "
                               "(it then relaxes to the split's ratio at the split's own "
                               "rate); the references start at x_m, theta_y",
                "hold": {"c1": hold_c1.tolist(), "split": hold_split.tolist(),
                         "c2": hold_c2.tolist()},
                "split_offset": None if offset is None else
                {"section": offset[0], "scale": offset[1]},
            },
            "delay_samples": self.loop.delay_samples,
            "delay_note": "the computation delay (samples from reading the sensors to writing "
                          "the actuators) the loop was analysed with; it is the target's own, "
                          "the filters do not contain it",
            "stage": self.stage.to_dict(),
            "drive": self.drive.to_dict(),
            "drive_label": self.drive.label,
            "loop": self.loop.to_dict(),
        }


def _check_conditioning(sections: Sections, limit: str) -> None:
    """The realizable reference needs a feedthrough and the controller's zeros stable."""
    zeros = sections.zeros()
    largest = float(np.max(np.abs(zeros), initial=0.0))
    if sections.gain == 0.0 or largest >= 1.0 - 1e-12:
        raise InputError(f"{limit}: the anti-windup (realizable reference) needs "
                         f"{sections.name} with a feedthrough and its zeros inside the unit "
                         f"circle; this design's {sections.name} has a zero at |z| = "
                         f"{largest:.6g}")


def sampled_controller(
    params: StageParameters, drive: Drive, loop: LoopSettings, limits: Limits | None = None,
) -> SampledController:
    """The sampled controller of a design: c1, c2 and the split, Tustin part by part.

    Parameters
    ----------
    params : StageParameters
        The stage model (the controllers and the split are designed on it).
    drive : Drive
        Fixed height, CoR, CoG, hybrid (either form; exported as Fig. 7(d)) or exact.
    loop : LoopSettings
        Poles (Hz), a sample rate (Hz; a continuous loop is refused), nominal model,
        computation delay (samples, recorded only).
    limits : Limits, optional
        The actuator limits (none by default).

    Raises
    ------
    InputError
        For a continuous loop; with a limit, for a controller the anti-windup
        cannot condition (no feedthrough, or a zero outside the unit circle).

    Examples
    --------
    >>> from stagedecouple.drive.drives import ExactDecoupling
    >>> c = sampled_controller(StageParameters(), ExactDecoupling(), LoopSettings())
    >>> c.c1.n_sections, c.split.n_sections, c.c2.n_sections
    (2, 1, 2)
    """
    if loop.sample_rate_hz is None:
        raise InputError("export needs a sampled loop: give --sample-rate (the stage file's "
                         "[loop] says continuous = true)")
    resolved = drive.resolved(params)
    if isinstance(resolved, Hybrid) and resolved.form != "d":
        resolved = dataclasses.replace(resolved, form="d")
    c1, c2 = design_axis_controllers(params, pole_hz=loop.pole_hz, nominal_model=loop.nominal_model)
    rate = loop.sample_rate_hz
    limits = limits or Limits()
    out = SampledController(
        params, resolved, loop,
        controller_sections(c1, rate, "c1", ("e_x", "f_x", "m", "N")),
        controller_sections(c2, rate, "c2", ("e_theta", "tau_y", "rad", "N m")),
        split_sections(resolved.split(params), rate),
        limits,
    )
    if limits.force_max_n is not None:
        _check_conditioning(out.c1, "the force limit (--force-limit, [limits] force_max_n)")
    if limits.torque_max_nm is not None:
        _check_conditioning(out.c2, "the torque limit (--torque-limit, [limits] torque_max_nm)")
    out.hold()  # refuses a controller without an integrator or a split with one
    return out


def write_controller(folder: str | os.PathLike[str], controller: SampledController) -> list[Path]:
    """Write ``controller.json``, ``stagedecouple_controller.h`` and ``.c`` into ``folder``.

    Each file is written atomically; build the folder with
    :func:`stagedecouple.io.atomic.building_folder` to write it whole.

    Parameters
    ----------
    folder : str or os.PathLike
        An existing folder.
    controller : SampledController
        The controller.

    Examples
    --------
    >>> import tempfile
    >>> c = sampled_controller(StageParameters(), Hybrid(), LoopSettings())
    >>> with tempfile.TemporaryDirectory() as d:
    ...     [p.name for p in write_controller(d, c)]
    ['controller.json', 'stagedecouple_controller.h', 'stagedecouple_controller.c']
    """
    from stagedecouple.export.ccode import C_BASENAME, c_header, c_source

    base = Path(folder)
    return [
        write_text_atomic(base / "controller.json",
                          json.dumps(controller.to_dict(), indent=2, allow_nan=False) + "\n"),
        write_text_atomic(base / f"{C_BASENAME}.h", c_header(controller)),
        write_text_atomic(base / f"{C_BASENAME}.c", c_source(controller)),
    ]
