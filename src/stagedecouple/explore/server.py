"""Serving the explorer: a Bokeh server on the loopback interface only, for one person.

The socket is bound to 127.0.0.1 before the server is made, so ``port = 0``
takes any free port and the websocket origins allowed are exactly this
address and ``localhost`` at that port (a page of another site cannot drive
the explorer). No browser is opened unless asked.

Who may connect: the address printed at start carries a random token
(``/?token=…``, new at every start); ``/`` without it is refused (403), so
another user of this machine, who can reach 127.0.0.1 too, gets nothing. With
it, ``/`` answers a small page, built without a document, that sends the
browser on to ``/explore?bokeh-session-id=…``: a session id signed with a key
made at start (Bokeh's signed sessions; ids are never generated for a request
without one, so a forged or missing id is refused by Bokeh). The document of a
session is built when its page is asked for, and at most :data:`MAX_SESSIONS`
sessions live at once (503 beyond, until a closed tab's session ends, at most
:data:`SESSION_LINGER_S` later). So a burst of requests for ``/`` builds no
document at all.

What Bokeh and tornado log while serving (a refused connection, an error)
reaches stderr as one line ``stagedecouple explore: …`` each; tornado's access
log of answered requests (4xx and 5xx included) does not.
"""

from __future__ import annotations

import hmac
import html
import json
import logging
import os
import re
import secrets
import sys
import tempfile
import time
import webbrowser
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any
from urllib.parse import quote

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.server.auth_provider import AuthProvider, User
from bokeh.server.server import BaseServer
from bokeh.server.tornado import BokehTornado
from bokeh.server.util import bind_sockets
from bokeh.util.token import check_session_id_signature, generate_session_id, get_session_id
from tornado.httpserver import HTTPServer
from tornado.httputil import HTTPServerRequest
from tornado.ioloop import IOLoop
from tornado.web import HTTPError, RequestHandler
from tornado.websocket import WebSocketHandler

from stagedecouple.explore.app import make_document

__all__ = ["APP_PATH", "HOST", "MAX_SESSIONS", "SESSION_LINGER_S", "serve"]

HOST = "127.0.0.1"
"""The one address the explorer listens on (loopback)."""

APP_PATH = "/explore"
"""Where a session's page is served (``/`` sends the browser there)."""

MAX_SESSIONS = 8
"""At most this many sessions (browser tabs) at once; each holds a document of a few MiB."""

SESSION_LINGER_S = 20
"""A closed tab's session ends within this many seconds (unused for 15 s, checked every 5 s)."""

_USER = User("explorer")  # the one user: whoever holds the token
_REFUSED = re.compile(r"Refusing websocket connection from Origin '([^']*)'")
_UNSIGNED = re.compile(r"(Session id|Token for session) .* had invalid signature")

INDEX = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>stagedecouple explore</title>
<meta name="referrer" content="no-referrer">
<script>location.replace({target});</script></head>
<body><p style="font: 14px sans-serif"><a href="{link}">Open the explorer</a>
(this page needs JavaScript).</p></body></html>
"""
"""The page ``/`` answers: no document, only where this browser's session will be."""


class _Gate(AuthProvider):
    """Bokeh's authentication hook as a session count: refuses a new session beyond the limit.

    Bokeh asks it before it builds a session's document (the page, ``autoload.js``); a
    request for a session that lives passes, so a reload does not count twice.
    """

    def __init__(self, secret_key: bytes, limit: int) -> None:
        super().__init__()
        self.secret_key, self.limit, self.token = secret_key, limit, secrets.token_urlsafe(24)
        self.sessions: Callable[[], list[Any]] = list  # the server's, once it is made
        self._admitted: dict[str, float] = {}  # ids let through whose session is being built

    @property
    def get_user(self) -> Callable[[HTTPServerRequest], User] | None:
        return self._admit  # Bokeh passes the request handler, not the request

    @property
    def get_login_url(self) -> Callable[[HTTPServerRequest], str] | None:
        return lambda handler: "/"  # never used: _admit refuses by raising, not with None

    def live(self) -> set[str]:
        """The ids of the sessions alive (a document built), and those being built."""
        ids = {str(s.id) for s in self.sessions()}
        now = time.monotonic()
        self._admitted = {k: t for k, t in self._admitted.items()
                          if k not in ids and now - t < 60.0}
        return ids | set(self._admitted)

    def full(self) -> bool:
        """Whether a new session would go beyond the limit."""
        return len(self.live()) >= self.limit

    def _admit(self, handler: Any) -> User:
        if isinstance(handler, WebSocketHandler):
            return _USER  # the page it belongs to was admitted; Bokeh checks its token
        session_id = handler.get_argument("bokeh-session-id", None)
        token = handler.get_argument("bokeh-token", None)
        if session_id is None and token is not None:
            try:
                session_id = get_session_id(token)
            except Exception:  # not a token: Bokeh refuses it
                return _USER
        if session_id is None:
            return _USER  # Bokeh refuses a request without a session id (403)
        if not check_session_id_signature(session_id, self.secret_key, signed=True):
            raise HTTPError(403, reason="a session id this explorer did not issue")
        if session_id in self.live():
            return _USER
        if self.full():
            raise HTTPError(503, reason=_busy(self.limit))
        self._admitted[session_id] = time.monotonic()
        return _USER


def _busy(limit: int) -> str:
    return (f"the explorer serves at most {limit} sessions (browser tabs) at once and all are "
            f"open; close one (its session ends within {SESSION_LINGER_S} s) and reload")


class _Index(RequestHandler):
    """``/``: the token checked, a signed session id made, a page without a document."""

    def initialize(self, gate: _Gate) -> None:
        self.gate = gate

    def set_default_headers(self) -> None:
        self.set_header("Cache-Control", "no-store")
        self.set_header("Content-Type", "text/plain; charset=utf-8")

    def get(self) -> None:
        given = self.get_query_argument("token", "")
        if not hmac.compare_digest(given.encode(), self.gate.token.encode()):
            self.set_status(403)
            self.finish("stagedecouple explore: this page needs the address the explorer "
                        "printed when it started (with its ?token=...)\n")
            return
        if self.gate.full():
            self.set_status(503)
            self.finish(f"stagedecouple explore: {_busy(self.gate.limit)}\n")
            return
        session_id = generate_session_id(secret_key=self.gate.secret_key, signed=True)
        target = f"{APP_PATH}?bokeh-session-id={quote(session_id)}"
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.finish(INDEX.format(target=json.dumps(target), link=html.escape(target)))


class _OneLine(logging.Handler):
    """Bokeh's and tornado's log records as one line each, in the tool's voice."""

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        refused = _REFUSED.match(text)
        if refused:  # Bokeh's advice (--allow-websocket-origin) is not ours to give
            text = (f"refused a websocket from {refused.group(1)}: only the explorer's own "
                    f"page (http://{HOST} or localhost at this port) may connect")
        elif _UNSIGNED.match(text):
            text = "refused a session id this explorer did not issue"
        sys.stderr.write(f"stagedecouple explore: {' '.join(text.split())}\n")


def _open(url: str, folder: str) -> None:
    """Open the page through a file only this user can read: the token is not put in the
    browser's command line, which every user of the machine can list."""
    fd, path = tempfile.mkstemp(suffix=".html", prefix="open-", dir=folder)  # mode 0600
    with os.fdopen(fd, "w", encoding="utf-8") as page:
        page.write(f'<!DOCTYPE html><meta http-equiv="refresh" content="0;url={html.escape(url)}">'
                   f"<title>stagedecouple explore</title>")
    if not webbrowser.open(Path(path).as_uri()):
        sys.stderr.write(f"stagedecouple explore: found no browser to open; open {url}\n")


@contextmanager
def _server_logs() -> Iterator[None]:
    """Route the web stack's warnings and errors through :class:`_OneLine` while serving."""
    handler = _OneLine(logging.WARNING)
    saved = []
    for name, level in (("bokeh", logging.WARNING), ("tornado", logging.WARNING),
                        ("tornado.access", logging.CRITICAL), ("stagedecouple", logging.WARNING)):
        logger = logging.getLogger(name)
        saved.append((logger, logger.handlers[:], logger.level, logger.propagate))
        logger.handlers = [handler] if name != "tornado.access" else []
        logger.setLevel(level)
        logger.propagate = name == "tornado.access"  # its errors go up to "tornado"
    try:
        yield
    finally:
        for logger, handlers, level, propagate in saved:
            logger.handlers, logger.propagate = handlers, propagate
            logger.setLevel(level)


def serve(
    *,
    stage_path: str = "",
    port: int = 5006,
    stage_dir: str | Path | None = None,
    open_browser: bool = False,
    ready: Callable[[str], None] | None = None,
    max_sessions: int = MAX_SESSIONS,
) -> None:
    """Serve the explorer at ``http://127.0.0.1:PORT/?token=…`` until interrupted (Ctrl-C).

    Parameters
    ----------
    stage_path : str
        The stage file every session starts from, a name in ``stage_dir``; empty: Table I.
    port : int
        The TCP port, 0 for any free one.
    stage_dir : str or pathlib.Path, optional
        The only folder the page's stage-file box reads from; the working folder by default.
    open_browser : bool
        Open the page in the system's browser once serving.
    ready : callable, optional
        Called with the page's address (its token included) once the server listens.
    max_sessions : int
        The most sessions (browser tabs) alive at once.

    Examples
    --------
    >>> serve(stage_path="tuned.toml", port=0, ready=print)  # doctest: +SKIP
    http://127.0.0.1:40917/?token=0vUbYb2f3...
    """
    with _server_logs(), tempfile.TemporaryDirectory(prefix="stagedecouple-explore-") as folder:
        _serve(stage_path, port, stage_dir, open_browser, ready, max_sessions, folder)


def _serve(stage_path: str, port: int, stage_dir: str | Path | None, open_browser: bool,
           ready: Callable[[str], None] | None, max_sessions: int, folder: str) -> None:
    sockets, actual = bind_sockets(HOST, port)
    secret_key = secrets.token_bytes(32)  # signs the session ids; new at every start
    gate = _Gate(secret_key, max_sessions)
    url = f"http://{HOST}:{actual}/?token={gate.token}"
    application = Application(FunctionHandler(
        partial(make_document, stage_path=stage_path, stage_dir=stage_dir)))
    tornado_app = BokehTornado(
        {APP_PATH: application},
        extra_patterns=[("/", _Index, {"gate": gate})],
        extra_websocket_origins=[f"{HOST}:{actual}", f"localhost:{actual}"],
        absolute_url=f"http://{HOST}:{actual}",
        secret_key=secret_key,
        sign_sessions=True,
        generate_session_ids=False,
        auth_provider=gate,
        use_index=False,
        check_unused_sessions_milliseconds=5000,
        unused_session_lifetime_milliseconds=(SESSION_LINGER_S - 5) * 1000,
    )
    gate.sessions = partial(tornado_app.get_sessions, APP_PATH)
    http = HTTPServer(tornado_app)
    http.add_sockets(sockets)
    loop = IOLoop.current()
    server = BaseServer(loop, tornado_app, http)
    server.start()
    if ready is not None:
        ready(url)
    if open_browser:
        loop.add_callback(_open, url, folder)
    try:
        loop.start()
    finally:
        server.stop()
        for s in sockets:
            s.close()
