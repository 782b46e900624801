"""Benchmark: what one change of an ``stagedecouple explore`` control costs on the server.

For each of ``--changes`` control changes (the cutoff stepped through 5-40 Hz,
then the drive kind, the filter order, the payload, the pole frequency), the
explorer of one session (a Bokeh document, no server, no browser) is timed in
three parts:

* compute: :func:`stagedecouple.explore.compute.explore` (the kernel: payload,
  g_ij of the drive beside CoR and CoG, the sampled closed loop, the 0.4 s
  step test at 10 kHz);
* update: the whole server-side callback (compute, plot data, readouts);
* patch: serializing the document changes into the PATCH-DOC message Bokeh
  sends to the browser, and its size.

The round trip through a browser (send, compute, receive, draw) is measured by
``tests/test_explore.py::test_the_page_shows_the_peak_of_step_json``, which
prints it (``pytest -s``). One BLAS thread, as the command line runs. Run by
hand, not in CI::

    python benchmarks/bench_explore.py
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from typing import Any

from stagedecouple._threads import limit_blas_threads


def _changes(n: int) -> list[tuple[str, Any]]:
    steps = [("cutoff", 5.0 + 35.0 * i / max(1, n - 1)) for i in range(n)]
    others = [("drive", "cor"), ("drive", "exact"), ("drive", "hybrid"), ("order", 2),
              ("payload_mass", 1.5), ("payload_height", 20.0), ("pole_hz", 30.0)]
    return steps + others


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--changes", type=int, default=30, help="cutoff steps (then 7 others)")
    args = parser.parse_args()
    limit_blas_threads()
    from bokeh.document import Document
    from bokeh.protocol import Protocol

    from stagedecouple.explore.app import Explorer

    doc = Document()
    explorer = Explorer()
    for root in explorer.roots:
        doc.add_root(root)
    events: list[Any] = []
    doc.on_change(events.append)
    protocol = Protocol()
    compute, update, patch, size = [], [], [], []
    for name, value in _changes(args.changes):
        events.clear()
        start = time.perf_counter()
        widget = explorer.widget(name)
        if name == "order":
            widget.active = int(value) - 1
        else:
            widget.value = value
        middle = time.perf_counter()
        message = protocol.create("PATCH-DOC", events)
        n_bytes = len(message.header_json) + len(message.content_json) + sum(
            len(buffer.to_bytes()) for buffer in message.buffers)
        end = time.perf_counter()
        compute.append(explorer.last_compute_ms)
        update.append((middle - start) * 1e3)
        patch.append((end - middle) * 1e3)
        size.append(n_bytes / 1e3)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{len(compute)} changes, load average {load:.1f} on {os.cpu_count()} cores")
    for label, values, unit in (("compute", compute, "ms"), ("update", update, "ms"),
                                ("patch", patch, "ms"), ("patch size", size, "kB")):
        print(f"  {label:<11} median {statistics.median(values):7.1f} {unit}, "
              f"max {max(values):7.1f} {unit}")


if __name__ == "__main__":
    main()
