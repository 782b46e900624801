"""The sampled controller of a design as one value, and its ``controller.json`` document.

:func:`sampled_controller` takes a stage, a drive and the loop settings (what a
design file holds, :mod:`stagedecouple.loop.design_file`), designs c1 and c2 as
the simulation does (:func:`~stagedecouple.loop.design.design_axis_controllers`)
and discretizes them and the force split by Tustin, part by part, into
second-order sections (:mod:`stagedecouple.export.sos`). The controller runs,
once a sample,

    e_x = x_ref − x_m,  e_θ = θ_ref − θ_y,
    f_x = c1(e_x),  f_x1 = a(f_x),  f_x2 = f_x − f_x1,  τ_y = c2(e_θ),

which is the block ``K`` of :func:`stagedecouple.loop.closed.sampled_parts`.
A hybrid drive is exported in the one-filter form of Fig. 7(d) (a Fig. 7(c)
design has the same forces). The computation delay of the design's ``[loop]`` is
recorded, not built in: it is the target's own time from sampling to output.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stagedecouple.drive.drives import Drive, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.export.sos import Sections, controller_sections, split_sections
from stagedecouple.io.atomic import write_text_atomic
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.design_file import LoopSettings
from stagedecouple.model.parameters import StageParameters

__all__ = ["CONTROLLER_INPUTS", "CONTROLLER_OUTPUTS", "SampledController", "sampled_controller",
           "write_controller"]

CONTROLLER_INPUTS = (("x_ref", "m"), ("theta_ref", "rad"), ("x_m", "m"), ("theta_y", "rad"))
"""The controller's inputs in order, with their SI units."""

CONTROLLER_OUTPUTS = (("f_x1", "N"), ("f_x2", "N"), ("tau_y", "N m"))
"""The controller's outputs in order (the plant inputs), with their SI units."""

STRUCTURE = ("e_x = x_ref - x_m", "e_theta = theta_ref - theta_y", "f_x = c1(e_x)",
             "f_x1 = split(f_x)", "f_x2 = f_x - f_x1", "tau_y = c2(e_theta)")
"""What the controller computes each sample, in order."""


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
    """

    stage: StageParameters
    drive: Drive
    loop: LoopSettings
    c1: Sections
    c2: Sections
    split: Sections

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

        return {
            "format": "stagedecouple-controller",
            "format_version": 1,
            "tool": f"stagedecouple {__version__}",
            "sample_rate_hz": self.sample_rate_hz,
            "sample_time_s": 1.0 / self.sample_rate_hz,
            "discretization": "Tustin (bilinear, no prewarping), each filter on its own, "
                              "as the simulation samples the controller",
            "inputs": [{"name": n, "unit": u} for n, u in CONTROLLER_INPUTS],
            "outputs": [{"name": n, "unit": u} for n, u in CONTROLLER_OUTPUTS],
            "structure": list(STRUCTURE),
            "filters": [f.to_dict() for f in self.filters],
            "delay_samples": self.loop.delay_samples,
            "delay_note": "the computation delay (samples from reading the sensors to writing "
                          "the actuators) the loop was analysed with; it is the target's own, "
                          "the filters do not contain it",
            "stage": self.stage.to_dict(),
            "drive": self.drive.to_dict(),
            "drive_label": self.drive.label,
            "loop": self.loop.to_dict(),
        }


def sampled_controller(
    stage: StageParameters, drive: Drive, loop: LoopSettings
) -> SampledController:
    """The sampled controller of a design: c1, c2 and the split, Tustin part by part.

    Parameters
    ----------
    stage : StageParameters
        The stage model (the controllers and the split are designed on it).
    drive : Drive
        Fixed height, CoR, CoG, hybrid (either form; exported as Fig. 7(d)) or exact.
    loop : LoopSettings
        Poles (Hz), a sample rate (Hz; a continuous loop is refused), nominal model,
        computation delay (samples, recorded only).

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
    resolved = drive.resolved(stage)
    if isinstance(resolved, Hybrid) and resolved.form != "d":
        resolved = dataclasses.replace(resolved, form="d")
    c1, c2 = design_axis_controllers(stage, loop.pole_hz, nominal_model=loop.nominal_model)
    rate = loop.sample_rate_hz
    return SampledController(
        stage, resolved, loop,
        controller_sections(c1, rate, "c1", ("e_x", "f_x", "m", "N")),
        controller_sections(c2, rate, "c2", ("e_theta", "tau_y", "rad", "N m")),
        split_sections(resolved.split(stage), rate),
    )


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
