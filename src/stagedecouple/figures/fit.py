"""The measured FRF beside the model fitted to it: a glance says whether to trust the fit.

:func:`fit_figure` draws, for each measured entry g11 … g22, the magnitude of the
measurement (dots) with its ±2σ band (shaded, from the FRF's standard deviations,
``|G| ± 2σ``) and of the fitted model (a line), and below each its relative misfit
``|G_model − G_meas| / |G_meas|`` beside the relative 2σ of the measurement: a fit the
noise explains keeps the misfit inside the band; a delay, a resonance or distortion
shows as misfit rising out of it. The title carries the verdict
(:class:`~stagedecouple.experiment.identify.FitVerdict`).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from stagedecouple.experiment.frf import FRF
from stagedecouple.experiment.identify import Identification, fitted_response
from stagedecouple.figures.base import style_frequency_axis

__all__ = ["fit_figure"]


def fit_figure(frf: FRF, identification: Identification) -> Figure:
    """Measured magnitude with its ±2σ band, the fitted model, and the relative misfit.

    Parameters
    ----------
    frf : FRF
        The measurement that was fitted.
    identification : Identification
        The fit (:func:`~stagedecouple.experiment.identify.identify` on ``frf``).

    Returns
    -------
    matplotlib.figure.Figure
        Two rows a measured entry (magnitude; relative misfit against 2σ), entries side
        by side.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> from stagedecouple.experiment.identify import identify
    >>> from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf
    >>> from stagedecouple.model.parameters import StageParameters
    >>> cfg = MeasurementSettings(f_max_hz=100.0, resolution_hz=2.0, periods=3)
    >>> frf = measure_frf(StageParameters(), FixedHeight("cor"), settings=cfg)
    >>> fig = fit_figure(frf, identify(frf, StageParameters()))
    >>> len(fig.axes)
    8
    """
    model = fitted_response(identification, frf)
    f = frf.frequency_hz
    entries = list(frf.entries)  # in row order
    fig = Figure(figsize=(3.2 * len(entries), 5.2), layout="constrained")
    grid = fig.add_gridspec(2, len(entries), height_ratios=(2.2, 1.0))
    for k, name in enumerate(entries):
        i, j = frf.position(name)
        measured = frf.response[i, j]
        top = fig.add_subplot(grid[0, k])
        bottom = fig.add_subplot(grid[1, k], sharex=top)
        size = np.abs(measured)
        if frf.std is not None:
            band = 2.0 * frf.std[i, j]
            top.fill_between(f, np.maximum(size - band, size * 1e-3), size + band,
                             color="0.8", linewidth=0, label="measured ±2σ")
            bottom.fill_between(f, 1e-6, np.maximum(band / size, 1e-6), color="0.8",
                                linewidth=0, label="2σ / |G|")
        top.plot(f, size, ".", color="C0", markersize=2.5, label="measured")
        top.plot(f, np.abs(model[i, j]), "-", color="k", linewidth=1.0, label="fitted model")
        with np.errstate(all="ignore"):
            misfit = np.abs(model[i, j] - measured) / size
        bottom.plot(f, np.maximum(misfit, 1e-6), "-", color="C3", linewidth=0.8,
                    label="|model − measured| / |G|")
        top.set_title(f"{name} [{frf.unit(name)}]", fontsize=9)
        for ax in (top, bottom):
            ax.set_yscale("log")
            style_frequency_axis(ax)
        bottom.set_xlabel("frequency [Hz]")
        if k == 0:
            top.set_ylabel("magnitude")
            bottom.set_ylabel("relative")
            top.legend(fontsize=7, loc="lower left")
            bottom.legend(fontsize=7, loc="upper left")
    verdict = identification.fit
    if verdict is not None and verdict.consistent is not None:
        state = "consistent" if verdict.consistent else "NOT consistent"
        fig.suptitle(f"fit at L_fx = {1e3 * identification.L_fx:.1f} mm: cost "
                     f"{verdict.ratio:.3g}× the noise floor ({state})", fontsize=10)
    else:
        fig.suptitle(f"fit at L_fx = {1e3 * identification.L_fx:.1f} mm (no noise floor)",
                     fontsize=10)
    return fig
