r"""The sampled controller as C99: ``stagedecouple_controller.h`` and ``.c``.

The generated code has no dynamic allocation and no global state: the filter
states live in a caller-owned ``sd_controller_state``, the coefficients are
``static const`` tables. The API::

    size_t sd_controller_state_size(void);
    void   sd_controller_reset(sd_controller_state *s);
    /* in  = {x_ref [m], theta_ref [rad], x_m [m], theta_y [rad]}
       out = {f_x1 [N], f_x2 [N], tau_y [N m]}; once per sample at SD_SAMPLE_RATE_HZ */
    void   sd_controller_step(sd_controller_state *s, const double in[4], double out[3]);

``SD_REAL`` (``double`` unless defined, e.g. ``-DSD_REAL=float``) is the type of
the coefficients, the states and the arithmetic; the interface stays ``double``
in both builds (the errors ``x_ref − x_m``, ``θ_ref − θ_y`` are formed in double
and then rounded, so a float build loses nothing to the large absolute
positions). The filters run as second-order sections in ``ρ = z − 1``
(:mod:`stagedecouple.export.sos`), which keep their accuracy in single precision
at high sample rates; the accumulators are Kahan-compensated, so a state close to an
integrator does not drift by its own roundings (in ``float``, the largest deviation of
θ_y from the double simulation over a 2 s step falls from 1.1e-10 rad to 6e-12 rad for
the exact drive, from 1.3e-10 to 3e-12 rad for the hybrid). Do not build with
``-ffast-math``, which may remove the compensation. Coefficients are printed with 17
significant digits, so a double build has exactly the numbers of ``controller.json``.
"""

from __future__ import annotations

from stagedecouple.export.controller import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, SampledController
from stagedecouple.export.sos import Sections

__all__ = ["C_BASENAME", "c_header", "c_source"]

C_BASENAME = "stagedecouple_controller"
"""The stem of the generated files."""

_GUARD = "STAGEDECOUPLE_CONTROLLER_H"


def _number(x: float) -> str:
    text = repr(float(x))
    return text if ("e" in text or "." in text or "inf" in text or "nan" in text) else text + ".0"


def _macro(f: Sections) -> str:
    return f"SD_{f.name.upper()}_SECTIONS"


def _describe(controller: SampledController) -> str:
    loop = controller.loop
    return (f" * Drive: {controller.drive.label}; poles at {loop.pole_hz:g} Hz "
            f"({loop.nominal_model} nominal model); sampled at {controller.sample_rate_hz:g} Hz.\n"
            f" * The loop was analysed with a computation delay of {loop.delay_samples} "
            f"sample(s): that delay is the\n"
            f" * target's own (from reading the sensors to writing the actuators); "
            f"this code adds none.\n")


def c_header(controller: SampledController) -> str:
    """The header ``stagedecouple_controller.h``.

    Parameters
    ----------
    controller : SampledController
        The controller.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> from stagedecouple.export.controller import sampled_controller
    >>> from stagedecouple.loop.design_file import LoopSettings
    >>> from stagedecouple.model.parameters import StageParameters
    >>> h = c_header(sampled_controller(StageParameters(), Hybrid(), LoopSettings()))
    >>> [line for line in h.splitlines() if "SAMPLE_RATE" in line][0]
    '#define SD_SAMPLE_RATE_HZ 10000.0'
    """
    from stagedecouple import __version__

    ins = ", ".join(f"{n} [{u}]" for n, u in CONTROLLER_INPUTS)
    outs = ", ".join(f"{n} [{u}]" for n, u in CONTROLLER_OUTPUTS)
    sizes = "".join(f"#define {_macro(f)} {f.n_sections}\n" for f in controller.filters)
    members = "".join(f"    SD_REAL {f.name}[{_macro(f)}][4]; /* {f.input} -> {f.output} */\n"
                      for f in controller.filters)
    return f"""/* {C_BASENAME}.h: the sampled controller of Fig. 9, by stagedecouple {__version__}.
 *
{_describe(controller)} *
 * C99, no dynamic allocation, no global state. SD_REAL (double unless defined, e.g.
 * -DSD_REAL=float) is the type of the coefficients, states and arithmetic; the
 * interface is double in every build.
 */
#ifndef {_GUARD}
#define {_GUARD}

#include <stddef.h>

#ifndef SD_REAL
#define SD_REAL double
#endif

#define SD_SAMPLE_RATE_HZ {_number(controller.sample_rate_hz)}
{sizes}
#ifdef __cplusplus
extern "C" {{
#endif

/* All filter states: a second-order section has two accumulators and their
 * compensations (Kahan summation), {{w0, w1, c0, c1}}. */
typedef struct {{
{members}}} sd_controller_state;

/* sizeof(sd_controller_state), for callers that allocate it themselves. */
size_t sd_controller_state_size(void);

/* Zero every state (call before the first step and after any interruption). */
void sd_controller_reset(sd_controller_state *s);

/* One sample: in = {{{ins}}};
 * out = {{{outs}}}. Call once per sample, at SD_SAMPLE_RATE_HZ. */
void sd_controller_step(sd_controller_state *s, const double in[4], double out[3]);

#ifdef __cplusplus
}}
#endif

#endif /* {_GUARD} */
"""


def _table(f: Sections) -> str:
    rows = ",\n".join("    {" + ", ".join(f"SD_C({_number(r[j])})" for j in (0, 1, 2, 4, 5))
                      + "}" for r in f.delta)
    return (f"/* {f.name}: {f.input} [{f.input_unit}] -> {f.output} [{f.output_unit}] */\n"
            f"static const SD_REAL sd_{f.name}[{_macro(f)}][5] = {{\n{rows}\n}};\n")


def c_source(controller: SampledController) -> str:
    """The implementation ``stagedecouple_controller.c``.

    Parameters
    ----------
    controller : SampledController
        The controller.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> from stagedecouple.export.controller import sampled_controller
    >>> from stagedecouple.loop.design_file import LoopSettings
    >>> from stagedecouple.model.parameters import StageParameters
    >>> c = c_source(sampled_controller(StageParameters(), FixedHeight("cog"), LoopSettings()))
    >>> "void sd_controller_step(" in c, "malloc" in c
    (True, False)
    """
    from stagedecouple import __version__

    tables = "\n".join(_table(f) for f in controller.filters)
    resets = "".join(f"    for (i = 0; i < {_macro(f)}; ++i) {{\n"
                     f"        for (j = 0; j < 4; ++j) {{\n"
                     f"            s->{f.name}[i][j] = 0;\n        }}\n    }}\n"
                     for f in controller.filters)
    return f"""/* {C_BASENAME}.c: generated by stagedecouple {__version__}; see {C_BASENAME}.h.
 *
{_describe(controller)} *
 * Each filter is a cascade of second-order sections in rho = z - 1, rows
 * {{beta0, beta1, beta2, alpha1, alpha2}} of (beta0 rho^2 + beta1 rho + beta2) /
 * (rho^2 + alpha1 rho + alpha2), in direct form II transposed with every delay
 * replaced by an accumulator (controller.json has the same sections in z^-1 too):
 *     y = beta0 x + w0;  w0 += beta1 x - alpha1 y + w1;  w1 += beta2 x - alpha2 y.
 * The accumulations are compensated (Kahan): the rounding of each sum is carried to the
 * next, so a state close to an integrator does not drift by its roundings (in float,
 * the exact drive's split otherwise wanders by 1e-6 N at low frequency).
 * Do not compile with -ffast-math (it may remove the compensation).
 */
#include "{C_BASENAME}.h"

#define SD_C(x) ((SD_REAL)(x))

{tables}
/* *w += inc with Kahan's compensation *c (the part of the sums lost so far, negated). */
static void sd_accumulate(SD_REAL *w, SD_REAL *c, SD_REAL inc)
{{
    const SD_REAL y = inc - *c;
    const SD_REAL t = *w + y;
    *c = (t - *w) - y;
    *w = t;
}}

static SD_REAL sd_cascade(const SD_REAL (*k)[5], SD_REAL (*w)[4], int n, SD_REAL x)
{{
    int i;
    for (i = 0; i < n; ++i) {{
        const SD_REAL y = k[i][0] * x + w[i][0];
        const SD_REAL inc0 = k[i][1] * x - k[i][3] * y + w[i][1];
        const SD_REAL inc1 = k[i][2] * x - k[i][4] * y;
        sd_accumulate(&w[i][0], &w[i][2], inc0);
        sd_accumulate(&w[i][1], &w[i][3], inc1);
        x = y;
    }}
    return x;
}}

size_t sd_controller_state_size(void)
{{
    return sizeof(sd_controller_state);
}}

void sd_controller_reset(sd_controller_state *s)
{{
    int i, j;
{resets}}}

void sd_controller_step(sd_controller_state *s, const double in[4], double out[3])
{{
    const SD_REAL e_x = (SD_REAL)(in[0] - in[2]);
    const SD_REAL e_theta = (SD_REAL)(in[1] - in[3]);
    const SD_REAL f_x = sd_cascade(sd_c1, s->c1, {_macro(controller.c1)}, e_x);
    const SD_REAL f_x1 = sd_cascade(sd_split, s->split, {_macro(controller.split)}, f_x);
    const SD_REAL tau_y = sd_cascade(sd_c2, s->c2, {_macro(controller.c2)}, e_theta);
    out[0] = (double)f_x1;
    out[1] = (double)(f_x - f_x1);
    out[2] = (double)tau_y;
}}
"""
