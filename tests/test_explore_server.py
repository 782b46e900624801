"""Who may use ``stagedecouple explore``'s server, and what a burst of requests costs it.

The server runs in this process, on a thread (``serve(port=0)``), with
``make_document`` counted: a burst of concurrent ``GET /`` must be answered
without one document built, a session page builds one document however often
it is asked for, and no more than ``max_sessions`` live at once. A request
without the printed token, without a session id or with one the server did not
sign is refused. Through a session (Bokeh's own Python client on the page's
websocket, as the browser speaks it) a value no control takes is refused, shown
on the status line, and the next change is computed.
"""

from __future__ import annotations

import asyncio
import re
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

pytest.importorskip("bokeh", reason="the explorer needs the optional extra 'explore' (Bokeh)")

from stagedecouple.explore import server as explore_server
from stagedecouple.explore.app import make_document


@dataclass
class InProcess:
    url: str  # as printed: http://127.0.0.1:PORT/?token=...
    built: list[Any] = field(default_factory=list)  # the documents built
    loop: Any = None

    @property
    def base(self) -> str:
        parts = urlsplit(self.url)
        return f"{parts.scheme}://{parts.netloc}"


def _serving(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
             **options: Any) -> Iterator[InProcess]:
    served = InProcess(url="")

    def counted(doc: Any, stage_path: str = "", stage_dir: Any = None) -> None:
        served.built.append(doc)
        make_document(doc, stage_path=stage_path, stage_dir=stage_dir)

    monkeypatch.setattr(explore_server, "make_document", counted)
    started = threading.Event()

    def ready(url: str) -> None:
        from tornado.ioloop import IOLoop

        served.url, served.loop = url, IOLoop.current()
        started.set()

    def run() -> None:
        asyncio.set_event_loop(asyncio.new_event_loop())
        explore_server.serve(stage_path="", port=0, stage_dir=tmp_path, ready=ready, **options)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    while not started.wait(0.05):
        assert thread.is_alive(), "the explorer did not start"
    try:
        yield served
    finally:
        served.loop.add_callback(served.loop.stop)
        thread.join(60)


@pytest.fixture
def served(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[InProcess]:
    yield from _serving(monkeypatch, tmp_path)


def _get(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=60) as r:
            return r.status, r.read().decode("utf-8")
    except urllib.error.HTTPError as err:
        return err.code, err.read().decode("utf-8", "replace")


def _session_path(index_page: str) -> str:
    found = re.search(r'location\.replace\("(/explore\?bokeh-session-id=[^"]+)"\)', index_page)
    assert found, index_page
    return found.group(1)


async def _burst(base: str, path: str, n: int) -> list[int]:
    """``n`` GETs of ``path`` on connections all open at once; their status codes."""
    host, port = urlsplit(base).hostname, urlsplit(base).port
    streams = [await asyncio.open_connection(host, port) for _ in range(n)]

    async def one(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> int:
        writer.write(f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\n"
                     f"Connection: close\r\n\r\n".encode())
        await writer.drain()
        answer = await reader.read()
        writer.close()
        return int(answer.split(b" ", 2)[1])

    return list(await asyncio.gather(*(one(r, w) for r, w in streams)))


def test_a_request_without_the_token_is_refused(served: InProcess) -> None:
    assert re.fullmatch(r"http://127\.0\.0\.1:\d+/\?token=[\w-]{20,}", served.url)
    for url in (served.base + "/", served.base + "/?token=guess",
                served.url[:-1] + ("A" if served.url[-1] != "A" else "B")):
        code, text = _get(url)
        assert code == 403 and "printed when it started" in text, (url, code, text)
    # the page itself: no id, an id this server did not sign (Bokeh ids are id.signature)
    assert _get(served.base + "/explore")[0] == 403
    status, page = _get(served.url)
    assert status == 200
    forged = re.sub(r"\.[^.&]+$", ".AAAA", _session_path(page))
    assert _get(served.base + forged)[0] == 403
    assert _get(served.base + "/explore?bokeh-session-id=made-up")[0] == 403
    assert served.built == []


def test_a_burst_of_requests_builds_no_document(served: InProcess) -> None:
    path = served.url.removeprefix(served.base)
    codes = asyncio.run(_burst(served.base, path, 100))
    assert codes == [200] * 100
    assert served.built == []  # GET / builds nothing; the page asks for its document
    status, page = _get(served.url)
    session = _session_path(page)
    codes = asyncio.run(_burst(served.base, session, 30))  # one session, asked for 30 times
    assert codes == [200] * 30
    assert len(served.built) == 1
    status, body = _get(served.base + session)
    assert status == 200 and "/static/js/bokeh" in body and len(served.built) == 1


def test_no_more_sessions_than_the_limit(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    for served in _serving(monkeypatch, tmp_path, max_sessions=3):
        sessions = [_session_path(_get(served.url)[1]) for _ in range(5)]  # none built yet
        codes = asyncio.run(_burst(served.base, sessions[0], 1))
        codes += [_get(served.base + s)[0] for s in sessions[1:]]
        assert codes == [200, 200, 200, 503, 503]
        assert len(served.built) == 3
        assert _get(served.base + sessions[1])[0] == 200  # a live session: a reload
        code, text = _get(served.url)
        assert code == 503 and "at most 3 sessions" in text, text
        assert f"ends within {explore_server.SESSION_LINGER_S} s" in text
        assert len(served.built) == 3
    assert explore_server.MAX_SESSIONS == 8


def test_a_malformed_value_through_the_websocket_keeps_the_session(served: InProcess) -> None:
    from bokeh.client.session import ClientSession

    _, page = _get(served.url)
    session_id = _session_path(page).split("=", 1)[1]
    code, body = _get(served.base + _session_path(page))
    token = re.search(r'"token":"([^"]+)"', body)
    assert code == 200 and token, body[-2000:]

    class PageSession(ClientSession):  # the page's token, as BokehJS sends it
        @property
        def token(self) -> str:
            assert token is not None
            return token.group(1)

    client = PageSession(session_id=session_id,
                         websocket_url=served.base.replace("http", "ws") + "/explore/ws")
    client.pull()
    try:
        # the client sends a change as the page does; Bokeh answers OK once the callbacks
        # ran, and a round trip after it; the server's document is what the page shows
        sent, (shown,) = client.document.get_model_by_name, served.built
        model = shown.get_model_by_name
        before = model("peak_theta").text
        sent("form").active = 7  # no such choice
        client.force_roundtrip()
        assert "form: refused 7" in model("status").text, model("status").text
        assert "kept &#x27;Fig. 7(d)&#x27;" in model("status").text
        assert model("form").active == 0 and model("peak_theta").text == before
        sent("stage").value = "../../etc/shadow\x00"
        client.force_roundtrip()
        assert "no such stage file" in model("status").text, model("status").text
        sent("cutoff").value = 20.0  # the next change is computed
        client.force_roundtrip()
        assert "color:#b00020" not in model("status").text, model("status").text
        assert model("peak_theta").text != before and model("cutoff").value == 20.0
    finally:
        client.close()
    assert len(served.built) == 1


def test_the_help_says_the_limit_and_the_token(capsys: pytest.CaptureFixture[str]) -> None:
    from stagedecouple import cli

    try:
        cli.main(["explore", "--help"])
    except SystemExit as exc:
        assert exc.code in (0, None)
    text = " ".join(capsys.readouterr().out.split())
    assert f"at most {explore_server.MAX_SESSIONS} tabs at once" in text
    assert "token" in text and "--stage-dir" in text
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text("utf-8")
    assert f"at most {explore_server.MAX_SESSIONS} sessions (browser tabs)" in readme
