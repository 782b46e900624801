"""Build the one compiled kernel (the metadata is in pyproject.toml).

``stagedecouple.loop._stepkernel`` is the fused step-test kernel
(src/stagedecouple/loop/_stepkernel.c: C99 and the CPython buffer protocol, no
numpy headers). ``pip install -e .`` and ``pip install .`` build it with the
machine's C compiler; where it cannot be built (no compiler, no Python headers) the
install goes on (``optional=True``) and the pure-numpy kernel gives the same numbers.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "stagedecouple.loop._stepkernel",
            sources=["src/stagedecouple/loop/_stepkernel.c"],
            extra_compile_args=["-O3", "-Wno-psabi"],
            optional=True,
        )
    ]
)
