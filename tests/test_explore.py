"""``stagedecouple explore``: the compute function, the Bokeh document, the server, a browser.

The explorer's numbers are ``stagedecouple step --json``'s: the compute function
is checked against it for several designs (exactly: same kernel, same floats),
and the document's readout to the digits it shows. The server is started as
the command line starts it (``--port 0``: a free port), and must listen on
127.0.0.1 only and refuse websockets from other origins. The browser test
drives headless Chromium over its DevTools protocol (``--remote-debugging-port``,
spoken with tornado's websocket client, which Bokeh brings): it picks a drive
in the page's ``<select>`` as a person would, moves the cutoff through BokehJS's
documented ``Bokeh.documents[0].get_model_by_name``, and reads the peak θ_y
error from the rendered page, which must equal ``step --json`` for that design.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("bokeh", reason="the explorer needs the optional extra 'explore' (Bokeh)")

from stagedecouple import cli
from stagedecouple.drive.drives import ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.explore.app import KIND_LABELS, Explorer
from stagedecouple.explore.compute import controls_of, drive_of, explore, shown
from stagedecouple.loop.design_file import LoopSettings, save_design
from stagedecouple.model.parameters import StageParameters, with_payload

# --------------------------------------------------------------------------- helpers


def step_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, Any]:
    """``stagedecouple step ARGV --json`` in-process (exit 1, an unstable loop, is an answer)."""
    try:
        cli.main(["step", *argv, "--json"])
    except SystemExit as exc:
        assert exc.code in (0, 1, None), capsys.readouterr().err
    out = capsys.readouterr().out
    data: dict[str, Any] = json.loads(out)
    return data


def peak_number(text: str) -> str:
    """The number in the peak readout (``peak |θ_y error| <b>15.07</b> µrad``)."""
    found = re.search(r"peak \|θ_y error\|\s*(?:<b>)?([-+0-9.e]+|unstable)", text)
    assert found, text
    return found.group(1)


# --------------------------------------------------------------------------- compute

DESIGNS = [
    (("--drive", "hybrid"), Hybrid(), {}),
    (("--drive", "cor"), FixedHeight("cor"), {}),
    (("--drive", "cog"), FixedHeight("cog"), {}),
    (("--lfx", "-0.033"), FixedHeight(-0.033), {}),
    (("--drive", "exact"), ExactDecoupling(), {}),
    (("--drive", "hybrid", "--cutoff", "20", "--filter-order", "2", "--form", "c",
      "--low", "0.01", "--high", "-0.04"),
     Hybrid(low=0.01, high=-0.04, cutoff_hz=20.0, filter_order=2, form="c"), {}),
    (("--drive", "hybrid", "--pole-hz", "35"), Hybrid(), {"pole_hz": 35.0}),
]


@pytest.mark.parametrize(("argv", "drive", "loop"), DESIGNS,
                         ids=[" ".join(a) for a, _, _ in DESIGNS])
def test_compute_gives_the_numbers_of_step_json(
    capsys: pytest.CaptureFixture[str], argv: tuple[str, ...], drive: Any, loop: dict[str, Any]
) -> None:
    want = step_json(capsys, *argv)
    got = explore(StageParameters(), drive, loop=LoopSettings(**loop))
    data = json.loads(json.dumps(got.to_dict()))
    shown_keys = {k: v for k, v in want.items()  # the explorer shows no margins
                  if k not in ("plant", "margins", "margins_sampled", "delay_samples")}
    assert data == shown_keys
    assert shown(got.step.metrics.peak_theta_error_urad) == shown(want["peak_theta_error_urad"])


def test_compute_with_a_payload_is_step_on_the_stage_carrying_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    loaded = with_payload(StageParameters(), 1.5, 0.02)
    path = save_design(loaded, tmp_path / "loaded.toml")
    want = step_json(capsys, "--stage", str(path), "--drive", "hybrid")
    got = explore(StageParameters(), Hybrid(), payload_mass_kg=1.5, payload_height_m=0.02)
    assert json.loads(json.dumps(got.to_dict())) == {
        k: v for k, v in want.items()
        if k not in ("plant", "margins", "margins_sampled", "delay_samples")}
    # the payload moved the CoG and the break frequency, so the design changed
    plain = explore(StageParameters(), Hybrid())
    assert got.stage.L_g2 > plain.stage.L_g2
    assert got.cutoff_hz != plain.cutoff_hz
    assert got.step.metrics.peak_theta_error_urad != plain.step.metrics.peak_theta_error_urad


def test_compute_shows_the_drive_beside_cor_and_cog(table1: StageParameters) -> None:
    e = explore(table1, FixedHeight("cor"))
    # the drive is the first design; CoR and CoG follow; g12 and g22 do not depend on it
    assert e.frequency.labels == ("CoR", "CoR", "CoG")
    g = e.frequency.response
    assert (g[0] == g[1]).all()
    assert (g[:, :, 1] == g[0, :, 1]).all()
    assert not (g[1, 1, 0] == g[2, 1, 0]).all()


def test_an_unstable_loop_is_said_and_has_no_numbers(capsys: pytest.CaptureFixture[str]) -> None:
    e = Explorer()
    e.widget("pole_hz").value = 1.0
    want = step_json(capsys, "--drive", "hybrid", "--pole-hz", "1")
    assert want["stable"] is False and want["peak_theta_error_urad"] is None
    assert peak_number(e.widget("peak_theta").text) == "unstable"
    assert "UNSTABLE" in e.widget("metrics").text


def test_drive_controls_go_both_ways() -> None:
    for d in (Hybrid(), Hybrid(low=0.0123, high=-0.051, cutoff_hz=16.0, filter_order=3,
                               form="c"), FixedHeight(-0.033), FixedHeight("cog"),
              ExactDecoupling()):
        assert drive_of(**controls_of(d)) == d
    with pytest.raises(InputError, match="high height must be cor, cog or a height in mm"):
        drive_of("hybrid", high="top")
    with pytest.raises(InputError, match="cutoff"):
        drive_of("hybrid", cutoff_hz=-1.0)
    with pytest.raises(InputError, match="drive must be one of"):
        drive_of("magic")
    with pytest.raises(InputError, match="payload mass"):
        explore(StageParameters(), Hybrid(), payload_mass_kg=-1.0)


# --------------------------------------------------------------------------- document


def test_the_document_shows_what_step_prints(capsys: pytest.CaptureFixture[str]) -> None:
    e = Explorer()
    readout = e.widget("peak_theta")
    want = step_json(capsys, "--drive", "hybrid")
    assert peak_number(readout.text) == shown(want["peak_theta_error_urad"])
    assert e.widget("cutoff").value == 13.44 and e.widget("at_break").active
    assert e.widget("lfx").disabled and not e.widget("low").disabled

    e.widget("cutoff").value = 20.0  # moving the cutoff leaves the break frequency
    assert not e.widget("at_break").active
    want = step_json(capsys, "--drive", "hybrid", "--cutoff", "20")
    assert peak_number(readout.text) == shown(want["peak_theta_error_urad"])

    e.widget("order").active = 1
    e.widget("form").active = 1
    e.widget("high").value = "-40"
    want = step_json(capsys, "--drive", "hybrid", "--cutoff", "20", "--filter-order", "2",
                     "--form", "c", "--high", "-0.04")
    assert peak_number(readout.text) == shown(want["peak_theta_error_urad"])

    e.widget("drive").value = "fixed"
    e.widget("lfx").value = "-33"
    e.widget("pole_hz").value = 30.0
    want = step_json(capsys, "--lfx", "-0.033", "--pole-hz", "30")
    assert peak_number(readout.text) == shown(want["peak_theta_error_urad"])
    assert not e.widget("lfx").disabled and e.widget("low").disabled
    assert f"{want['peak_force_n']['f_x1']:.4g} N" in e.widget("metrics").text
    assert e.last_compute_ms > 0.0


def test_the_document_reports_bad_input_and_keeps_the_last_plots(tmp_path: Path) -> None:
    e = Explorer(stage_dir=tmp_path)
    e.widget("drive").value = "fixed"
    before = e.widget("peak_theta").text
    e.widget("lfx").value = "high"
    assert "L_fx must be cor, cog or a height in mm, got &#x27;high&#x27;" in (
        e.widget("status").text)
    assert e.widget("peak_theta").text == before
    e.widget("stage").value = "missing.toml"
    assert "missing.toml" in e.widget("status").text
    e.widget("lfx").value = "-33"  # fixed again: the readout follows
    assert e.widget("peak_theta").text != before


def test_the_document_takes_a_stage_file_with_its_design(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    stage = StageParameters().replace(M_x2=6.0, L_g2=-0.045)
    drive = Hybrid(high=-0.045, cutoff_hz=11.0, filter_order=2)
    path = save_design(stage, tmp_path / "tuned.toml", drive=drive, loop=LoopSettings(pole_hz=25.0))
    e = Explorer(stage_dir=tmp_path)  # the box reads from that folder only
    e.widget("stage").value = "tuned.toml"
    assert e.widget("drive").value == "hybrid"
    assert e.widget("high").value == "-45"
    assert e.widget("cutoff").value == 11.0 and not e.widget("at_break").active
    assert e.widget("order").active == 1 and e.widget("pole_hz").value == 25.0
    want = step_json(capsys, "--stage", str(path))
    assert peak_number(e.widget("peak_theta").text) == shown(want["peak_theta_error_urad"])
    assert Explorer(stage_path="tuned.toml", stage_dir=tmp_path).widget("peak_theta").text == (
        e.widget("peak_theta").text)
    e.widget("stage").value = str(path)  # an absolute path inside the folder is that file
    assert "color:#b00020" not in e.widget("status").text
    path.unlink()  # gone since the server started: the page says so and shows Table I
    gone = Explorer(stage_path="tuned.toml", stage_dir=tmp_path)
    assert "tuned.toml" in gone.widget("status").text and "Table I" in gone.widget("status").text
    assert gone.widget("peak_theta").text == Explorer().widget("peak_theta").text


def test_the_plots_draw_as_the_figures_do(tmp_path: Path) -> None:
    """One curve a phase (the hybrid's ∠g21 fell into three pieces); the drive in its figure
    style; the CoR named so; a fitted height shown to 0.1 µm, not to twelve digits."""
    e = Explorer(stage_dir=tmp_path)  # the box reads from that folder only
    phase = np.asarray(e._freq.data["g21_phase"], dtype=float)
    assert -180.0 < phase[0] <= 180.0 and np.all(np.isfinite(phase))
    assert np.max(np.abs(np.diff(phase))) < 180.0 and phase.min() < -400.0  # it turns
    plot = e._phase_plots["g21"]
    assert plot.y_range.start <= phase.min() and plot.y_range.end >= phase.max()
    line = e._drive_lines[0].glyph
    assert (line.line_color, line.line_dash) == ("#000000", [6])  # black dashed, as Fig. 8
    assert "hybrid (0.0 mm, -51.0 mm, 13.44 Hz)" in e.widget("metrics").text
    e.widget("drive").value = "cor"
    assert "<td>CoR</td>" in e.widget("metrics").text  # not "L_fx = 0.0 mm"
    assert e._drive_lines[0].glyph.line_color == "#1f77b4"  # the CoR's blue of every figure
    fitted = StageParameters().replace(L_g2=-0.0509987375523)
    path = save_design(fitted, tmp_path / "fitted.toml", drive=Hybrid(high=fitted.L_g2), loop=None)
    e.widget("stage").value = path.name
    assert e.widget("high").value == "-50.9987"


# --------------------------------------------------------------------------- command line


def test_help_does_not_import_the_web_stack() -> None:
    probe = (
        "import json, sys\n"
        "from stagedecouple.cli.app import main\n"
        "for argv in (['--help'], ['explore', '--help']):\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(json.dumps(sorted(m for m in ('bokeh', 'tornado', 'jinja2') if m in sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout
    assert "stagedecouple explore" in out  # the example paragraph of explore --help
    assert json.loads(out.strip().splitlines()[-1]) == []


def _fails(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    with pytest.raises(SystemExit) as exc:
        cli.main(list(argv))
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == "", (exc.value.code, out, err)
    assert len(err.splitlines()) == 1, err
    return err


def test_explore_refuses_bad_options_before_serving(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert "--port" in _fails(capsys, "explore", "--port", "70000")
    assert "missing.toml" in _fails(capsys, "explore", "--stage", str(tmp_path / "missing.toml"))
    # without Bokeh: one line naming the extra
    for name in [m for m in sys.modules if m == "bokeh" or m.startswith("bokeh.")]:
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.delitem(sys.modules, "stagedecouple.explore.server", raising=False)
    monkeypatch.delitem(sys.modules, "stagedecouple.explore.app", raising=False)
    assert "pip install 'stagedecouple[explore]'" in _fails(capsys, "explore", "--port", "0")


# --------------------------------------------------------------------------- server


@dataclass(frozen=True)
class Served:
    process: subprocess.Popen[bytes]
    url: str
    port: int
    log: Path


def _start_server(log: Path, *argv: str, env: dict[str, str] | None = None) -> Served:
    with log.open("wb") as sink:
        process = subprocess.Popen(
            [sys.executable, "-m", "stagedecouple", "explore", "--port", "0", *argv],
            stdin=subprocess.DEVNULL, stdout=sink, stderr=sink,
            env=None if env is None else {**os.environ, **env})
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline:
        found = re.search(r"serving (http://127\.0\.0\.1:(\d+)/\?token=[\w-]+) ",
                          log.read_text("utf-8"))
        if found:
            return Served(process, found.group(1), int(found.group(2)), log)
        if process.poll() is not None:
            break
        time.sleep(0.05)
    process.kill()
    process.wait()
    pytest.fail(f"the explorer did not start: {log.read_text('utf-8')[-2000:]}")


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    served = _start_server(tmp_path_factory.mktemp("explore") / "server.log")
    yield served
    if served.process.poll() is None:
        served.process.send_signal(signal.SIGINT)  # Ctrl-C
        try:
            served.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            served.process.kill()
            served.process.wait()


def test_a_port_in_use_is_one_line(tmp_path: Path) -> None:
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        r = subprocess.run([sys.executable, "-m", "stagedecouple", "explore", "--port", str(port)],
                           capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 2 and r.stdout == "", r
    assert r.stderr.splitlines() == [f"stagedecouple: error: --port {port}: Address already "
                                     f"in use"], r.stderr


def test_the_server_answers_on_localhost_only(server: Served) -> None:
    import psutil

    with urllib.request.urlopen(server.url, timeout=30) as page:
        assert page.status == 200
        body = page.read().decode("utf-8")
    assert "<title>stagedecouple explore</title>" in body
    found = re.search(r'location\.replace\("(/explore\?bokeh-session-id=[^"]+)"\)', body)
    assert found, body  # the browser goes on to its session's page
    with urllib.request.urlopen(f"http://127.0.0.1:{server.port}{found.group(1)}",
                                timeout=30) as page:
        body = page.read().decode("utf-8")
    assert "<title>stagedecouple explore</title>" in body
    assert "/static/js/bokeh" in body  # BokehJS from this server, not from a CDN
    process = psutil.Process(server.process.pid)
    connections = getattr(process, "net_connections", None) or process.connections  # psutil < 6
    listening = [c for c in connections(kind="inet") if c.status == psutil.CONN_LISTEN]
    assert listening, "no listening socket"
    assert {(c.laddr.ip, c.laddr.port) for c in listening} == {("127.0.0.1", server.port)}


def test_the_server_refuses_websockets_from_other_sites(server: Served) -> None:
    from tornado.httpclient import HTTPClientError, HTTPRequest
    from tornado.websocket import websocket_connect

    async def connect(origin: str) -> int:
        request = HTTPRequest(f"ws://127.0.0.1:{server.port}/explore/ws",
                              headers={"Origin": origin},
                              request_timeout=30)
        try:
            (await websocket_connect(request)).close()
        except HTTPClientError as err:
            return err.code
        return 101

    assert asyncio.run(connect("http://example.org")) == 403
    said = "stagedecouple explore: refused a websocket from http://example.org"
    deadline = time.monotonic() + 30.0
    while said not in server.log.read_text("utf-8") and time.monotonic() < deadline:
        time.sleep(0.05)
    log = server.log.read_text("utf-8")
    assert said in log, log
    assert "allow-websocket-origin" not in log and "GET /ws" not in log, log  # one line, ours


def test_open_asks_for_a_browser_and_ctrl_c_stops_with_one_line(
    server: Served, tmp_path: Path
) -> None:
    # BROWSER names the program webbrowser runs; `false` is a browser that fails
    served = _start_server(tmp_path / "server.log", "--open", env={"BROWSER": "false"})
    said = f"stagedecouple explore: found no browser to open; open {served.url}"
    deadline = time.monotonic() + 60.0
    while said not in served.log.read_text("utf-8") and time.monotonic() < deadline:
        time.sleep(0.05)
    served.process.send_signal(signal.SIGINT)
    assert served.process.wait(timeout=60) == 130
    lines = served.log.read_text("utf-8").splitlines()
    assert said in lines, lines
    assert lines[-1] == "stagedecouple: error: interrupted", lines
    assert "browser" not in server.log.read_text("utf-8")  # without --open, none is asked for


# --------------------------------------------------------------------------- browser

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

PAGE_HOOKS = r"""
window.__sd = (() => {
  const sleep = ms => new Promise(r => setTimeout(r, ms));
  const roots = (root, out) => {
    out.push(root);
    for (const el of root.querySelectorAll("*")) if (el.shadowRoot) roots(el.shadowRoot, out);
    return out;
  };
  // the peak as the page shows it: the rendered text, inside Bokeh's shadow roots
  const shownPeak = () => {
    for (const r of roots(document, [])) {
      const walk = document.createTreeWalker(r, NodeFilter.SHOW_TEXT);
      let n;
      while ((n = walk.nextNode())) {
        if (n.textContent.includes("peak |θ_y error|")) return n.parentElement.textContent;
      }
    }
    return null;
  };
  const ready = async () => {
    for (let i = 0; i < 1200; i++) {
      if (window.Bokeh && Bokeh.documents.length && shownPeak() !== null) return shownPeak();
      await sleep(50);
    }
    return null;
  };
  const model = name => Bokeh.documents[0].get_model_by_name(name);
  // choose an option of a <select> by its label, as a person does: set it, fire "change"
  const choose = label => {
    for (const r of roots(document, [])) {
      for (const s of r.querySelectorAll("select")) {
        const option = [...s.options].find(o => o.textContent === label);
        if (option) {
          s.value = option.value;
          s.dispatchEvent(new Event("change", {bubbles: true}));
          return true;
        }
      }
    }
    return false;
  };
  // do something, then wait for the page's own round trip (control → answer drawn)
  // and for the shown peak to change; both are returned
  const change = async action => {
    const before = shownPeak();
    const trips = (window.__sdRoundTrips || []).length;
    const t0 = performance.now();
    if (action() === false) return {text: before, ms: null, error: "no such control"};
    while (performance.now() - t0 < 30000) {
      const now = shownPeak();
      const done = (window.__sdRoundTrips || []).length > trips;
      if (done && now !== null && now !== before) {
        return {text: now, ms: window.__sdRoundTrips[window.__sdRoundTrips.length - 1],
                polled_ms: performance.now() - t0};
      }
      await sleep(1);
    }
    return {text: shownPeak(), ms: null, error: "the page did not change"};
  };
  const status = () => model("status").text;
  const roundTripShown = () => {
    const el = document.getElementById("sd-round-trip");
    return el ? el.textContent : null;
  };
  return {ready, model, choose, change, status, roundTripShown};
})();
"""


def _browser() -> str:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip(f"no headless Chromium on PATH (looked for {', '.join(BROWSERS)}; "
                f"apt-get install -y chromium)")


class DevTools:
    """A headless Chromium and one page of it, spoken to over the DevTools protocol."""

    def __init__(self, binary: str, profile: Path) -> None:
        self.log = profile.with_suffix(".log")
        with self.log.open("wb") as sink:
            self.process = subprocess.Popen(
                [binary, "--headless=new", "--no-sandbox", "--disable-gpu",
                 "--disable-dev-shm-usage", "--no-first-run", "--disable-extensions",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--remote-debugging-address=127.0.0.1",
                 "--remote-debugging-port=0", f"--user-data-dir={profile}",
                 "--window-size=1400,1700", "about:blank"],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=sink)
        self._next = 0
        self._socket: Any = None

    async def open(self) -> None:
        from tornado.websocket import websocket_connect

        deadline = time.monotonic() + 60.0
        port = None
        while port is None and time.monotonic() < deadline:
            found = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/",
                              self.log.read_text("utf-8", errors="replace"))
            port = found.group(1) if found else None
            if port is None:
                assert self.process.poll() is None, self.log.read_text("utf-8", "replace")
                await asyncio.sleep(0.05)
        assert port is not None, "Chromium did not open its DevTools port"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=30) as r:
            pages = [t for t in json.load(r) if t["type"] == "page"]
        self._socket = await websocket_connect(pages[0]["webSocketDebuggerUrl"],
                                               max_message_size=1 << 28)

    async def call(self, method: str, **params: Any) -> Any:
        self._next += 1
        me = self._next
        await self._socket.write_message(json.dumps({"id": me, "method": method,
                                                     "params": params}))
        while True:
            raw = await asyncio.wait_for(self._socket.read_message(), timeout=120)
            assert raw is not None, "Chromium closed the DevTools socket"
            message = json.loads(raw)
            if message.get("id") == me:
                assert "error" not in message, message
                return message["result"]

    async def navigate(self, url: str, landing: str) -> str:
        """Open ``url`` and wait until the page it sends the browser to, an address starting
        with ``landing``, has loaded; that address."""
        await self.call("Page.navigate", url=url)
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            result = await self.call("Runtime.evaluate", returnByValue=True,
                                     expression="[location.href, document.readyState]")
            href, state = result["result"].get("value") or ["", ""]
            if href.startswith(landing) and state == "complete":
                return str(href)
            await asyncio.sleep(0.05)
        pytest.fail(f"Chromium did not load {url}")

    async def js(self, expression: str) -> Any:
        result = await self.call("Runtime.evaluate", expression=expression, awaitPromise=True,
                                 returnByValue=True)
        assert "exceptionDetails" not in result, result["exceptionDetails"]
        return result["result"].get("value")

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
        self.process.terminate()
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


@pytest.mark.browser
def test_the_page_shows_the_peak_of_step_json(
    server: Served, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    record_property: Any,
) -> None:
    binary = _browser()
    cutoffs = (10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 22.0, 24.0)
    want = {
        "hybrid": shown(step_json(capsys, "--drive", "hybrid")["peak_theta_error_urad"]),
        "cor": shown(step_json(capsys, "--drive", "cor")["peak_theta_error_urad"]),
        **{c: shown(step_json(capsys, "--drive", "hybrid", "--cutoff", f"{c:g}")
                    ["peak_theta_error_urad"]) for c in cutoffs},
    }
    assert len(set(want.values())) == len(want)  # every change shows a new number

    async def scenario() -> dict[str, Any]:
        browser = DevTools(binary, tmp_path / "profile")
        try:
            await browser.open()
            landed = await browser.navigate(
                server.url, f"http://127.0.0.1:{server.port}/explore?bokeh-session-id=")
            assert "token" not in landed  # the token is not kept in the page's address
            first = await browser.js(
                "(async () => { for (let i = 0; i < 1200 && typeof Bokeh === 'undefined'; i++)"
                " await new Promise(r => setTimeout(r, 50));"
                + PAGE_HOOKS + " return await window.__sd.ready(); })()")
            to_cor, back = [await browser.js(
                f"window.__sd.change(() => window.__sd.choose({json.dumps(KIND_LABELS[k])}))")
                for k in ("cor", "hybrid")]
            moved = [await browser.js(
                f"window.__sd.change(() => {{ window.__sd.model('cutoff').value = {c}; }})")
                for c in cutoffs]
            at_break = await browser.js("window.__sd.model('at_break').active")
            status = await browser.js("window.__sd.status()")
            readout = await browser.js("window.__sd.roundTripShown()")
            return {"first": first, "cor": to_cor, "back": back, "moved": moved,
                    "at_break": at_break, "status": status, "readout": readout}
        finally:
            browser.close()

    seen = asyncio.run(scenario())
    assert seen["first"] is not None, "the page never showed a peak"
    assert peak_number(seen["first"]) == want["hybrid"]
    assert peak_number(seen["cor"]["text"]) == want["cor"], seen["cor"]
    assert peak_number(seen["back"]["text"]) == want["hybrid"], seen["back"]
    for c, m in zip(cutoffs, seen["moved"], strict=True):
        assert peak_number(m["text"]) == want[c], (c, m)
    assert seen["at_break"] is False  # the server unticked "at the break frequency"
    assert "computed in" in seen["status"] and "color:#b00020" not in seen["status"]
    changes = [seen["cor"], seen["back"], *seen["moved"]]
    assert all(c["ms"] is not None and 0.0 < c["ms"] <= c["polled_ms"] + 50.0 for c in changes)
    last = re.fullmatch(r"last change: (\d+) ms from the control to the page drawn again "
                        r"\(round trip\)", seen["readout"] or "")
    # the page writes ms.toFixed(0), which takes a half up (160.5 -> 161) where round() goes to even
    assert last and abs(int(last.group(1)) - changes[-1]["ms"]) <= 0.5, seen["readout"]

    trips = [c["ms"] for c in changes]
    record_property("round_trip_ms", trips)
    load = os.getloadavg()[0]
    with capsys.disabled():
        print(f"\nexplore round trip per change, control to page drawn (ms): "
              f"{', '.join(f'{t:.0f}' for t in trips)} (load average {load:.1f}); server: "
              f"{re.sub('<[^>]+>', '', seen['status'])}")


OVERLAPS_JS = r"""
(() => {
  const roots = (root, out) => {
    out.push(root);
    for (const el of root.querySelectorAll("*")) if (el.shadowRoot) roots(el.shadowRoot, out);
    return out;
  };
  // inside a box of its own that scrolls (a wide table): shown by scrolling that box
  const scrolls = el => {
    for (let e = el; e && e !== document.body; e = e.parentElement || e.getRootNode().host) {
      if (["auto", "scroll"].includes(getComputedStyle(e).overflowX)) return true;
    }
    return false;
  };
  const boxes = [];
  for (const r of roots(document, [])) {
    const walk = document.createTreeWalker(r, NodeFilter.SHOW_TEXT);
    let n;
    while ((n = walk.nextNode())) {
      const owner = n.parentElement;
      if (!n.textContent.trim() || !owner || owner.closest("select, script, style")) continue;
      const range = document.createRange();
      range.selectNodeContents(n);
      for (const b of range.getClientRects()) {
        if (b.width > 0 && b.height > 0) boxes.push({text: n.textContent.trim().slice(0, 40),
          left: b.left, right: b.right, top: b.top, bottom: b.bottom, scrolls: scrolls(owner)});
      }
    }
  }
  const overlaps = [];
  for (let i = 0; i < boxes.length; i++) {
    for (let j = i + 1; j < boxes.length; j++) {
      const a = boxes[i], b = boxes[j];
      if (Math.min(a.right, b.right) - Math.max(a.left, b.left) > 1
          && Math.min(a.bottom, b.bottom) - Math.max(a.top, b.top) > 1
          && a.text !== b.text) overlaps.push([a.text, b.text]);
    }
  }
  const cut = boxes.filter(b => b.right > document.documentElement.clientWidth + 1
                               && !b.scrolls).map(b => b.text);
  return {count: boxes.length, overlaps, cut};
})()
"""
"""Every piece of text of the page (the controls' labels, the readouts; inside Bokeh's shadow
roots too): the pairs whose boxes overlap, and those that run past the window's right edge
(not inside a box that scrolls). The plots draw their own text on canvases, laid out by Bokeh."""


@pytest.mark.browser
def test_no_text_of_the_page_covers_other_text(server: Served, tmp_path: Path) -> None:
    """A control's label wider than its column ran over the readouts (issue 24): in a window
    as wide as the page's plots, no two pieces of text overlap and none is cut off."""
    binary = _browser()

    async def scenario() -> Any:
        browser = DevTools(binary, tmp_path / "profile")
        try:
            await browser.open()
            await browser.navigate(
                server.url, f"http://127.0.0.1:{server.port}/explore?bokeh-session-id=")
            first = await browser.js(
                "(async () => { for (let i = 0; i < 1200 && typeof Bokeh === 'undefined'; i++)"
                " await new Promise(r => setTimeout(r, 50));"
                + PAGE_HOOKS + " return await window.__sd.ready(); })()")
            assert first is not None, "the page never showed a peak"
            return await browser.js(OVERLAPS_JS)
        finally:
            browser.close()

    seen = asyncio.run(scenario())
    assert seen["count"] > 20, seen  # the labels and the readouts were found
    assert seen["overlaps"] == [] and seen["cut"] == [], seen
