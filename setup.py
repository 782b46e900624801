"""Build the four compiled kernels (the metadata is in pyproject.toml).

``stagedecouple.loop._stepkernel`` is the fused step-test kernel
(src/stagedecouple/loop/_stepkernel*.c: C99 and the CPython buffer protocol, no
numpy headers; one body compiled for AVX-512, AVX2 and the baseline, the widest the
CPU has chosen at run time; GCC or clang, ``CC=clang pip install .``, build the same units).
``pip install -e .`` and ``pip install .`` build it with the machine's C compiler; where it cannot be built (no compiler, no Python headers) the
install goes on (``optional=True``) and the pure-numpy kernel gives the same numbers.

``stagedecouple.studies._lag`` is the online estimator's first-order lag
(``y[k] = p y[k-1] + v[k-1]``, scipy.signal.lfilter's section, without importing
scipy.signal); numpy computes it by blocks where it is not built.

``stagedecouple.model._simkernel`` is the loop over the samples of sampled systems from
rest (src/stagedecouple/model/_simkernel*.c: several systems in the lanes of a vector,
baseline and AVX2 units); numpy computes it by blocks of samples where it is not built.

``stagedecouple.loop._freqkernel`` is one stage's frequency responses under N virtual heights
(src/stagedecouple/loop/_freqkernel.c), numpy's numbers bit for bit; numpy computes them
where it is not built.

A unit that does not compile says so in one line on stderr, naming the
extension and that the numpy path will be used; the install goes on. ``stagedecouple
--version`` names the units built and the numpy fallback of the others (pip shows
setup.py's stderr with ``-v`` only, on success).
"""

import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import CCompilerError, CompileError, ExecError, PlatformError


class BuildOptional(build_ext):
    """build_ext whose optional extension, failing to compile, leaves one warning line."""

    def build_extension(self, ext: Extension) -> None:
        try:
            super().build_extension(ext)
        except (CCompilerError, CompileError, ExecError, PlatformError) as exc:
            if not ext.optional:
                raise
            print(f"WARNING: stagedecouple: {ext.name} not built (the C compiler failed: "
                  f"{type(exc).__name__}); the numpy path will be used", file=sys.stderr,
                  flush=True)


setup(
    cmdclass={"build_ext": BuildOptional},
    ext_modules=[
        Extension(
            "stagedecouple.loop._stepkernel",
            sources=[f"src/stagedecouple/loop/_stepkernel{unit}.c"
                     for unit in ("", "_avx2", "_avx512")],  # one unit a vector width
            depends=["src/stagedecouple/loop/_stepkernel.h",
                     "src/stagedecouple/loop/_stepkernel_body.h"],
            extra_compile_args=["-O3", "-Wno-psabi"],
            optional=True,
        ),
        Extension(  # the estimator's first-order lag, without importing scipy.signal
            "stagedecouple.studies._lag",
            sources=["src/stagedecouple/studies/_lag.c"],
            # x + p y rounded twice, as lfilter rounds it: no fused multiply-add (GCC and clang)
            extra_compile_args=["-O3", "-ffp-contract=off"],
            optional=True,
        ),
        Extension(  # one stage's frequency responses, numpy's numbers bit for bit
            "stagedecouple.loop._freqkernel",
            sources=["src/stagedecouple/loop/_freqkernel.c"],
            # only the explicit FMAs fuse; selects, not branches, so that the loop vectorizes
            extra_compile_args=["-O3", "-ffp-contract=off", "-fno-trapping-math"],
            optional=True,
        ),
        Extension(  # the sample loop of simulation.simulate_from_rest
            "stagedecouple.model._simkernel",
            sources=["src/stagedecouple/model/_simkernel.c"],
            depends=["src/stagedecouple/model/_simkernel_body.h"],
            extra_compile_args=["-O3", "-Wno-psabi"],
            optional=True,
        ),
    ]
)
