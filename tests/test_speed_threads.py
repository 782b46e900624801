"""One BLAS thread per process by default (the CLI entry), overridable."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from stagedecouple._threads import BLAS_VARIABLES, ENV, requested_threads

PROBE = (
    "import json\n"
    "{first}\n"
    "from stagedecouple._threads import limit_blas_threads\n"
    "limit_blas_threads()\n"
    "import numpy\n"
    "from threadpoolctl import threadpool_info\n"
    "print(json.dumps([p['num_threads'] for p in threadpool_info() if p['user_api'] == 'blas']))\n"
)


def blas_threads(env: dict[str, str], numpy_first: bool = True) -> list[int]:
    # in-process CLI tests of this worker may have set them (limit_blas_threads does)
    clean = {k: v for k, v in os.environ.items() if k not in (*BLAS_VARIABLES, ENV)}
    code = PROBE.format(first="import numpy" if numpy_first else "")
    out = subprocess.run([sys.executable, "-c", code], env={**clean, **env},
                         capture_output=True, text=True, check=True).stdout
    return list(json.loads(out))


@pytest.mark.parametrize("numpy_first", [True, False], ids=["loaded", "not-yet-loaded"])
def test_one_blas_thread_by_default(numpy_first: bool) -> None:
    threads = blas_threads({}, numpy_first)
    assert threads and set(threads) == {1}


def test_the_variable_overrides_it() -> None:
    assert set(blas_threads({"STAGEDECOUPLE_THREADS": "2"})) == {2}


@pytest.mark.parametrize("text", ["two", "-1", "1.5"])
def test_a_bad_value_is_refused(text: str) -> None:
    with pytest.raises(ValueError, match="STAGEDECOUPLE_THREADS"):
        requested_threads({"STAGEDECOUPLE_THREADS": text})
