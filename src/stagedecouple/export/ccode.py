r"""The sampled controller as C99: ``stagedecouple_controller.h`` and ``.c``.

The generated code has no dynamic allocation and no global state: the filter
states, the last outputs and the fault word live in a caller-owned
``sd_controller_state``, the coefficients are ``static const`` tables. The API::

    size_t   sd_controller_state_size(void);
    void     sd_controller_reset(sd_controller_state *s);
    void     sd_controller_init(sd_controller_state *s, sd_real x_m, sd_real theta_y,
                                sd_real f_x1, sd_real f_x2, sd_real tau_y);
    /* in  = {x_ref [m], theta_ref [rad], x_m [m], theta_y [rad], r_fx [N], r_tau [N m]}
       out = {f_x1 [N], f_x2 [N], tau_y [N m]}; once per sample at SD_SAMPLE_RATE_HZ */
    void     sd_controller_step(sd_controller_state *s, const sd_real in[6], sd_real out[3]);
    unsigned sd_controller_fault(const sd_controller_state *s);

``SD_REAL`` (``double`` unless defined, e.g. ``-DSD_REAL=float``) is the type of
the interface (``sd_real``), the coefficients, the states and the arithmetic: a
float build calls no double-precision helper (every constant is cast to
``SD_REAL``, a limit is written as the float it rounds to toward zero, and ``isfinite``
is the type-generic macro; it compiles with ``-Wall -Wextra -Wpedantic -Wconversion
-Wdouble-promotion -Werror``). In ``float`` the positions
are rounded where the caller forms them (24 bits, about 7 digits), so on such a
target give x_ref and x_m from a nearby origin.

Each sample (``controller.json``'s ``structure``): a non-finite
input holds the last outputs and sets its bit of the fault word; otherwise the
controllers' outputs are formed first, the excitations r_fx, r_tau are added to
f_x* and τ_y* *before* the split, the force limit scales f_x* by the largest
factor k in [0, 1] that keeps both motors within it (the split is affine in its
input, ``split(u) = gain·u + split(0)``, so the factor is solved for, and the
split runs on the scaled f_x*), the torque limit clips τ_y (a factor k = clipped /
demanded), and then the states are updated, each controller with its realizable
error: the error that would have made it write k·v, its own share of what was
applied, so an excitation larger than a limit is not charged to it; it is formed as
``(k·v − c(0)) / gain`` (``c(0)``: the output at zero error), which a huge error does
not cancel to its rounding. The new states
are formed on a copy and kept only if they, the errors and the outputs are all
finite: finite inputs that overflow (a reading of 1e303, or 1e37 in float) hold the
last outputs and set ``SD_FAULT_OVERFLOW`` instead of writing NaN. Without a limit
hit that is today's computation, operation for operation. The filters run as
second-order sections in ``ρ = z − 1`` (:mod:`stagedecouple.export.sos`), which keep
their accuracy in single precision at high sample rates; the accumulators are
Kahan-compensated, so a state close to an integrator does not drift by its own
roundings (in ``float``, the largest
deviation of θ_y from the double simulation over a 2 s step falls from 1.1e-10 rad to
6e-12 rad for the exact drive, from 1.3e-10 to 3e-12 rad for the hybrid). Do not build
with ``-ffast-math``, which may remove the compensation and the finiteness tests.
Coefficients are printed with 17 significant digits, so a double build has exactly the
numbers of ``controller.json``.
"""

from __future__ import annotations

from stagedecouple.export.controller import (
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    FAULT_INIT,
    FAULT_OVERFLOW,
    SampledController,
)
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
    loop, limits = controller.loop, controller.limits
    force = ("no force limit" if limits.force_max_n is None
             else f"motor forces within +-{limits.force_max_n:g} N")
    torque = ("no torque limit" if limits.torque_max_nm is None
              else f"tau_y within +-{limits.torque_max_nm:g} N m")
    return (f" * Drive: {controller.drive.label}; poles at {loop.pole_hz:g} Hz "
            f"({loop.nominal_model} nominal model); sampled at {controller.sample_rate_hz:g} Hz.\n"
            f" * Limits: {force}, {torque}.\n"
            f" * The loop was analysed with a computation delay of {loop.delay_samples} "
            f"sample(s): that delay is the\n"
            f" * target's own (from reading the sensors to writing the actuators); "
            f"this code adds none.\n")


def _limit_macros(controller: SampledController) -> str:
    limits = controller.limits
    lines = []
    for name, value, unit in (("SD_FORCE_MAX_N", limits.force_max_n, "N, each x motor"),
                              ("SD_TORQUE_MAX_NM", limits.torque_max_nm, "N m, tau_y")):
        lines.append(f"/* {name}: no limit */\n" if value is None else
                     f"#define {name} {_number(value)} /* {unit} */\n")
    return "".join(lines)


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
    n_in, n_out = len(CONTROLLER_INPUTS), len(CONTROLLER_OUTPUTS)
    return f"""/* {C_BASENAME}.h: the sampled controller of Fig. 9, by stagedecouple {__version__}.
 *
{_describe(controller)} *
 * C99, no dynamic allocation, no global state. SD_REAL (double unless defined, e.g.
 * -DSD_REAL=float) is the type of the interface (sd_real), the coefficients, the states
 * and the arithmetic: a float build calls no double-precision code. In float, give the
 * positions from a nearby origin (24 bits, about 7 digits).
 */
#ifndef {_GUARD}
#define {_GUARD}

#include <stddef.h>

#ifndef SD_REAL
#define SD_REAL double
#endif

typedef SD_REAL sd_real;

#define SD_SAMPLE_RATE_HZ {_number(controller.sample_rate_hz)}
#define SD_INPUTS {n_in}
#define SD_OUTPUTS {n_out}
{_limit_macros(controller)}{sizes}
/* Bits of the fault word (sd_controller_fault), each latched until reset or init:
 * SD_FAULT_INPUT(i): in[i] was not finite (NaN, +-inf) in a step;
 * SD_FAULT_INIT: init was given a value that is not finite, or one whose states are not;
 * SD_FAULT_OVERFLOW: finite inputs overflowed (an error, f_x*, f_x1, f_x2, tau_y or a new
 * state was not finite, e.g. a sensor reading of 1e303): the step held the last outputs
 * and entered no state, as for a non-finite input. */
#define SD_FAULT_INPUT(i) (1u << (i))
#define SD_FAULT_INIT (1u << {FAULT_INIT.bit_length() - 1})
#define SD_FAULT_OVERFLOW (1u << {FAULT_OVERFLOW.bit_length() - 1})

#ifdef __cplusplus
extern "C" {{
#endif

/* All filter states: a second-order section has two accumulators and their
 * compensations (Kahan summation), {{w0, w1, c0, c1}}; the outputs of the last step
 * (held while an input is not finite) and the fault word. */
typedef struct {{
{members}    sd_real last[{n_out}];
    unsigned fault;
}} sd_controller_state;

/* sizeof(sd_controller_state), for callers that allocate it themselves. */
size_t sd_controller_state_size(void);

/* Zero every state, the last outputs and the fault word. */
void sd_controller_reset(sd_controller_state *s);

/* A bumpless start: the states that hold the forces applied now (f_x1, f_x2 [N], tau_y
 * [N m], scaled into the limits as a step would) at zero error, so that the first step
 * with the references at the current position (x_ref = x_m [m], theta_ref = theta_y
 * [rad]) writes them: the integrators carry f_x1 + f_x2 and tau_y; a dynamic split
 * starts at the given f_x1 and relaxes to its own ratio at its own rate (a fixed height's
 * split has no state: the forces take its ratio). Clears the fault word; a value that is
 * not finite, or one whose states overflow, leaves the states at zero and sets
 * SD_FAULT_INIT. */
void sd_controller_init(sd_controller_state *s, sd_real x_m, sd_real theta_y,
                        sd_real f_x1, sd_real f_x2, sd_real tau_y);

/* One sample: in = {{{ins}}};
 * out = {{{outs}}}. Call once per sample, at SD_SAMPLE_RATE_HZ.
 * r_fx and r_tau (an FRF measurement's excitation, else 0) are added to f_x* and tau_y*
 * before the split and the limits (a limit scales the sum; the anti-windup charges c1 and
 * c2 only for the share of their own output it cut, not for the excitation's). An input
 * that is not finite holds the last outputs, enters no state and sets SD_FAULT_INPUT(i);
 * finite inputs that overflow do the same and set SD_FAULT_OVERFLOW. */
void sd_controller_step(sd_controller_state *s, const sd_real in[{n_in}], sd_real out[{n_out}]);

/* The fault word: nonzero once a step or init was refused (SD_FAULT_*), until reset or
 * init. */
unsigned sd_controller_fault(const sd_controller_state *s);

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


def _hold_table(f: Sections, hold: object, per: str) -> str:
    import numpy as np

    values = np.asarray(hold, dtype=float)
    rows = ",\n".join("    {" + ", ".join(f"SD_C({_number(v)})" for v in row) + "}"
                      for row in values)
    return (f"/* {f.name} at rest, {{w0, w1}} per {per} */\n"
            f"static const SD_REAL sd_{f.name}_hold[{_macro(f)}][2] = {{\n{rows}\n}};\n")


def _force_limit(controller: SampledController) -> str:
    if controller.limits.force_max_n is None:
        return ""
    n, n1 = _macro(controller.split), _macro(controller.c1)
    return f"""    if (sd_outside(f_x1, sd_force_max)
        || sd_outside(f_x2, sd_force_max)) {{
        /* f_x1 = g u + h and f_x2 = (1 - g) u - h at the split's input u = k f_x */
        const SD_REAL h = sd_output(sd_split, s->split, {n}, SD_C(0.0));
        SD_REAL k = SD_C(1.0);
        sd_bound(&k, SD_SPLIT_GAIN * f_x, h, sd_force_max);
        sd_bound(&k, (SD_C(1.0) - SD_SPLIT_GAIN) * f_x, -h, sd_force_max);
        k = k > SD_C(0.0) ? k : SD_C(0.0);
        f_x = k * f_x;
        f_x1 = sd_clip(sd_output(sd_split, s->split, {n}, f_x), sd_force_max);
        f_x2 = sd_clip(f_x - f_x1, sd_force_max);
        /* the realizable error, the e_x that makes c1 write k v, its share of the applied
         * k (v + r_fx) (the excitation's excess is not charged to it): v = gain e_x + c1(0),
         * so e_x + (k - 1) v / gain = (k v - c1(0)) / gain, which does not cancel a huge e_x */
        e_x = (k * v - sd_output(sd_c1, s->c1, {n1}, SD_C(0.0))) * SD_C1_INVERSE_GAIN;
    }}
"""


def _torque_limit(controller: SampledController) -> str:
    if controller.limits.torque_max_nm is None:
        return ""
    n = _macro(controller.c2)
    return f"""    if (sd_outside(tau_y, sd_torque_max)) {{
        /* the applied t = k (v + r_tau): the realizable error makes c2 write k v */
        const SD_REAL t = sd_clip(tau_y, sd_torque_max);
        e_theta = (t / tau_y * v - sd_output(sd_c2, s->c2, {n}, SD_C(0.0)))
                  * SD_C2_INVERSE_GAIN;
        tau_y = t;
    }}
"""


def _limit_constants(controller: SampledController) -> str:
    import numpy as np

    out = ""
    for name, macro, value in (("sd_force_max", "SD_FORCE_MAX_N", controller.limits.force_max_n),
                               ("sd_torque_max", "SD_TORQUE_MAX_NM",
                                controller.limits.torque_max_nm)):
        if value is None:
            continue
        single = np.float32(value)
        below = single if float(single) <= value else np.nextafter(single, np.float32(0.0))
        out += (f"static const SD_REAL {name} =\n"
                f"    sizeof(SD_REAL) < sizeof(double) ? SD_C({_number(float(below))})"
                f" : SD_C({macro});\n")
    if out:
        out = ("\n/* The limits as SD_REAL: in float, the limit rounded toward zero to a float "
               "(exact as\n * written, so no comparison of float with double) */\n" + out)
    return out


def _helpers(controller: SampledController) -> str:
    limits = controller.limits
    out = _limit_constants(controller)
    if limits.force_max_n is not None or limits.torque_max_nm is not None:
        out += """
static int sd_outside(SD_REAL x, SD_REAL m)
{
    return x > m || x < -m;
}

static SD_REAL sd_clip(SD_REAL x, SD_REAL m)
{
    return x > m ? m : (x < -m ? -m : x);
}
"""
    if limits.force_max_n is not None:
        out += """
/* *k = the smaller of *k and the largest k with |a k + b| <= m (for |b| <= m). */
static void sd_bound(SD_REAL *k, SD_REAL a, SD_REAL b, SD_REAL m)
{
    SD_REAL u;
    if (a > SD_C(0.0)) {
        u = (m - b) / a;
    } else if (a < SD_C(0.0)) {
        u = (-m - b) / a;
    } else {
        return;
    }
    if (u < *k) {
        *k = u;
    }
}
"""
    return out


def _init_limits(controller: SampledController) -> str:
    limits = controller.limits
    out = ""
    if limits.force_max_n is not None:
        out += """    {
        SD_REAL k = SD_C(1.0);
        sd_bound(&k, f_x1, SD_C(0.0), sd_force_max);
        sd_bound(&k, f_x2, SD_C(0.0), sd_force_max);
        f_x1 = k * f_x1;
        f_x2 = k * f_x2;
    }
"""
    if limits.torque_max_nm is not None:
        out += "    tau_y = sd_clip(tau_y, sd_torque_max);\n"
    return out


def _init_offset(controller: SampledController) -> str:
    offset = controller.split_offset()
    n = _macro(controller.split)
    if offset is None:
        return ("    /* the split has no state: the forces take its ratio */\n"
                f"    f_x1 = sd_output(sd_split, s->split, {n}, f_x);\n")
    section, scale = offset
    return (f"    /* the first f_x1 is the one given; it relaxes to the split's ratio */\n"
            f"    s->split[{section}][0] += (f_x1 - sd_output(sd_split, s->split, {n}, f_x))"
            f" * SD_C({_number(scale)});\n"
            f"    f_x1 = sd_output(sd_split, s->split, {n}, f_x);\n")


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

    c1, split, c2 = controller.filters
    hold_c1, hold_split, hold_c2 = controller.hold()
    tables = "\n".join(_table(f) for f in controller.filters)
    holds = "\n".join(_hold_table(f, h, per) for f, h, per in (
        (c1, hold_c1, "N of f_x held"), (split, hold_split, "N of f_x"),
        (c2, hold_c2, "N m of tau_y held")))
    resets = "".join(f"    for (i = 0; i < {_macro(f)}; ++i) {{\n"
                     f"        for (j = 0; j < 4; ++j) {{\n"
                     f"            s->{f.name}[i][j] = 0;\n        }}\n    }}\n"
                     for f in controller.filters)
    inits = "".join(f"    for (i = 0; i < {_macro(f)}; ++i) {{\n"
                    f"        s->{f.name}[i][0] = sd_{f.name}_hold[i][0] * {value};\n"
                    f"        s->{f.name}[i][1] = sd_{f.name}_hold[i][1] * {value};\n    }}\n"
                    for f, value in ((c1, "f_x"), (split, "f_x"), (c2, "tau_y")))
    gains = (f"#define SD_SPLIT_GAIN SD_C({_number(split.gain)})  /* split(u) = gain u + "
             f"split(0) */\n"
             f"#define SD_C1_INVERSE_GAIN SD_C({_number(1.0 / c1.gain)})\n"
             f"#define SD_C2_INVERSE_GAIN SD_C({_number(1.0 / c2.gain)})\n")
    finite_states = "\n        && ".join(f"sd_finite(s->{f.name}, {_macro(f)})"
                                         for f in controller.filters)
    n_in, n_out = len(CONTROLLER_INPUTS), len(CONTROLLER_OUTPUTS)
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
 * A step forms the outputs first (sd_output), applies the limits, and then updates the
 * states (sd_cascade) with what was applied: the split with the applied f_x, c1 and c2
 * with the realizable error (k v - c(0)) / gain = e + (k - 1) v / gain (c(0): the
 * output at zero input), the input that would have made them write k v, their share of
 * the applied k (v + r) (no windup; the excitation's excess is not theirs). The new
 * states are formed on a copy and kept only if they, the errors and the outputs are
 * finite (else the last outputs are held: SD_FAULT_OVERFLOW). Without a limit hit this
 * is the linear controller, operation for operation.
 * Do not compile with -ffast-math (it may remove the compensation and the isfinite tests).
 */
#include "{C_BASENAME}.h"

#include <math.h>

#define SD_C(x) ((SD_REAL)(x))
{gains}
{tables}
{holds}
/* *w += inc with Kahan's compensation *c (the part of the sums lost so far, negated). */
static void sd_accumulate(SD_REAL *w, SD_REAL *c, SD_REAL inc)
{{
    const SD_REAL y = inc - *c;
    const SD_REAL t = *w + y;
    *c = (t - *w) - y;
    *w = t;
}}

/* The cascade's output for the input x, the states left as they are. */
static SD_REAL sd_output(const SD_REAL (*k)[5], SD_REAL (*w)[4], int n, SD_REAL x)
{{
    int i;
    for (i = 0; i < n; ++i) {{
        x = k[i][0] * x + w[i][0];
    }}
    return x;
}}

/* The cascade's output for the input x, and its states advanced by one sample. */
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

/* Whether the n sections' states (accumulators and compensations) are all finite. */
static int sd_finite(const SD_REAL (*w)[4], int n)
{{
    int i, j;
    for (i = 0; i < n; ++i) {{
        for (j = 0; j < 4; ++j) {{
            if (!isfinite(w[i][j])) {{
                return 0;
            }}
        }}
    }}
    return 1;
}}

/* Whether every state and the last outputs are finite. */
static int sd_state_finite(const sd_controller_state *s)
{{
    return {finite_states}
        && isfinite(s->last[0]) && isfinite(s->last[1]) && isfinite(s->last[2]);
}}
{_helpers(controller)}
size_t sd_controller_state_size(void)
{{
    return sizeof(sd_controller_state);
}}

void sd_controller_reset(sd_controller_state *s)
{{
    int i, j;
{resets}    for (i = 0; i < {n_out}; ++i) {{
        s->last[i] = 0;
    }}
    s->fault = 0u;
}}

void sd_controller_init(sd_controller_state *s, sd_real x_m, sd_real theta_y,
                        sd_real f_x1, sd_real f_x2, sd_real tau_y)
{{
    SD_REAL f_x;
    int i;
    sd_controller_reset(s);
    if (!(isfinite(x_m) && isfinite(theta_y) && isfinite(f_x1) && isfinite(f_x2)
          && isfinite(tau_y))) {{
        s->fault = SD_FAULT_INIT;
        return;
    }}
{_init_limits(controller)}    f_x = f_x1 + f_x2;
{inits}{_init_offset(controller)}    s->last[0] = f_x1;
    s->last[1] = f_x - f_x1;
    s->last[2] = tau_y;
    if (!sd_state_finite(s)) {{   /* finite values whose states overflow */
        sd_controller_reset(s);
        s->fault = SD_FAULT_INIT;
    }}
}}

void sd_controller_step(sd_controller_state *s, const sd_real in[{n_in}], sd_real out[{n_out}])
{{
    sd_controller_state next;
    unsigned bad = 0u;
    int i;
    SD_REAL e_x, e_theta, v, f_x, f_x1, f_x2, tau_y;
    for (i = 0; i < {n_in}; ++i) {{
        if (!isfinite(in[i])) {{
            bad |= SD_FAULT_INPUT(i);
        }}
    }}
    if (bad) {{
        s->fault |= bad;
        for (i = 0; i < {n_out}; ++i) {{
            out[i] = s->last[i];
        }}
        return;
    }}
    e_x = in[0] - in[2];
    e_theta = in[1] - in[3];
    v = sd_output(sd_c1, s->c1, {_macro(c1)}, e_x);
    f_x = v + in[4];
    f_x1 = sd_output(sd_split, s->split, {_macro(split)}, f_x);
    f_x2 = f_x - f_x1;
{_force_limit(controller)}    v = sd_output(sd_c2, s->c2, {_macro(c2)}, e_theta);
    tau_y = v + in[5];
{_torque_limit(controller)}    /* new states on a copy, kept if they and all above are finite */
    next = *s;
    (void)sd_cascade(sd_c1, next.c1, {_macro(c1)}, e_x);
    (void)sd_cascade(sd_split, next.split, {_macro(split)}, f_x);
    (void)sd_cascade(sd_c2, next.c2, {_macro(c2)}, e_theta);
    next.last[0] = f_x1;
    next.last[1] = f_x2;
    next.last[2] = tau_y;
    if (!(isfinite(e_x) && isfinite(e_theta) && isfinite(f_x) && sd_state_finite(&next))) {{
        s->fault |= SD_FAULT_OVERFLOW;   /* a finite input overflowed: hold, enter no state */
        for (i = 0; i < {n_out}; ++i) {{
            out[i] = s->last[i];
        }}
        return;
    }}
    *s = next;
    for (i = 0; i < {n_out}; ++i) {{
        out[i] = s->last[i];
    }}
}}

unsigned sd_controller_fault(const sd_controller_state *s)
{{
    return s->fault;
}}
"""
