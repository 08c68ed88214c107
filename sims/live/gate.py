"""The live page's front door: one port for the page, its websocket and the HTTP API.

The viser server listens on an ephemeral port of 127.0.0.1 only; :class:`Gate` binds
``live.host:live.port``, checks the access token on the first request of every connection (when
one is required), answers ``/api/*`` itself and pipes everything else, bytes as they come, to
viser. Hence one port to forward over SSH, and a token that viser (which has no notion of one)
never needs to know about.

Token: given as ``?token=...`` (the printed URL; the page then redirects to itself with a cookie,
so the assets and the websocket carry it), the cookie ``gso_live_token``, or the header
``X-Live-Token``. A request without it gets ``403`` and changes nothing. Always refused: a
request whose ``Origin`` is another site (a web page steering the run through the user's
browser), and, on a loopback bind, one whose ``Host`` is not this machine (DNS rebinding).

API (JSON):

- ``GET /api/state``: the run's latest snapshot (step, t, gammas, k, teacher, pause, speed, ...).
- ``POST /api/event`` with ``{"key": ..., "value": ...}``: ``controls.submit(key, value)``, applied
  by the loop at the next control step; ``400`` with the one-line error for a bad key or value.
"""

from __future__ import annotations

import hmac
import json
import socket
import socketserver
import threading
from collections.abc import Callable
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

__all__ = ["Gate", "COOKIE", "is_loopback"]

#: The cookie the page carries the token in after the first visit.
COOKIE = "gso_live_token"

#: Largest request head or API body the gate reads, bytes.
_MAX_HEAD = 64 * 1024


def is_loopback(host: str) -> bool:
    """True for a host that only this machine can reach (127.0.0.0/8, ::1, localhost)."""
    return host in ("localhost", "::1") or host.startswith("127.")


class _Request:
    """The parsed head of one HTTP request (method, path, query, headers) and its raw bytes."""

    def __init__(self, raw: bytes) -> None:
        self.raw = raw
        head = raw.split(b"\r\n\r\n", 1)[0].decode("latin-1")
        lines = head.split("\r\n")
        parts = lines[0].split(" ")
        self.method = parts[0] if parts else ""
        target = parts[1] if len(parts) > 1 else "/"
        split = urlsplit(target)
        self.path = split.path
        self.query = parse_qs(split.query)
        self.headers: dict[str, str] = {}
        for line in lines[1:]:
            name, _, value = line.partition(":")
            self.headers[name.strip().lower()] = value.strip()

    def token(self) -> str | None:
        """The token this request carries (query, header or cookie), or None."""
        if "token" in self.query:
            return self.query["token"][0]
        if "x-live-token" in self.headers:
            return self.headers["x-live-token"]
        cookie = SimpleCookie()
        try:
            cookie.load(self.headers.get("cookie", ""))
        except Exception:
            return None
        morsel = cookie.get(COOKIE)
        return morsel.value if morsel is not None else None


def _response(status: str, body: bytes, content_type: str, extra: str = "") -> bytes:
    return (
        f"HTTP/1.1 {status}\r\nContent-Type: {content_type}\r\nContent-Length: {len(body)}\r\n"
        f"Cache-Control: no-store\r\nConnection: close\r\n{extra}\r\n"
    ).encode("latin-1") + body


def _json(status: str, obj: Any) -> bytes:
    return _response(status, json.dumps(obj).encode(), "application/json")


class Gate:
    """The front server (its own threads; :meth:`close` stops it).

    Args:
        host: Interface to bind (``live.host``).
        port: Port to bind (``live.port``; 0: any free port, for tests).
        upstream_port: The viser server's port on 127.0.0.1.
        token: The access token, or None when none is required (a loopback host).
        submit: ``controls.submit(key, value)``; raises ValueError (one line) on bad input.
        state: Returns the latest snapshot as a JSON-able dict.

    Raises:
        OSError: The host cannot be bound or the port is in use (the caller words the line).
    """

    def __init__(
        self,
        host: str,
        port: int,
        upstream_port: int,
        token: str | None,
        submit: Callable[[str, Any], None],
        state: Callable[[], dict[str, Any]],
    ) -> None:
        self.upstream_port = upstream_port
        self.token = token
        self.loopback = is_loopback(host)
        self._submit = submit
        self._state = state
        self._count_lock = threading.Lock()
        #: Open websocket connections piped to viser: the browsers (tabs) watching now.
        self.viewers = 0
        gate = self

        class Handler(socketserver.BaseRequestHandler):
            def handle(self) -> None:
                gate._handle(self.request)

        class Server(socketserver.ThreadingTCPServer):
            daemon_threads = True
            allow_reuse_address = True
            address_family = socket.AF_INET6 if ":" in host else socket.AF_INET

        self._server = Server((host, port), Handler)
        self.port: int = self._server.server_address[1]
        self._thread = threading.Thread(
            target=self._server.serve_forever, name="gso-live-gate", daemon=True
        )
        self._thread.start()

    # ------------------------------------------------------------------ one connection
    def _handle(self, conn: socket.socket) -> None:
        raw = b""
        while b"\r\n\r\n" not in raw:
            chunk = conn.recv(65536)
            if not chunk:
                return
            raw += chunk
            if len(raw) > _MAX_HEAD:
                conn.sendall(_response("431 Request Header Fields Too Large", b"", "text/plain"))
                return
        req = _Request(raw)
        if not self._same_origin(req):
            conn.sendall(_response(
                "403 Forbidden", b"gso-torch live: requests from other sites are refused\n",
                "text/plain; charset=utf-8"))
            return
        if self.token is not None and not self._authorised(req):
            conn.sendall(
                _response(
                    "403 Forbidden",
                    b"gso-torch live: this page needs the access token printed with its URL\n",
                    "text/plain; charset=utf-8",
                )
            )
            return
        if req.path.startswith("/api/"):
            conn.sendall(self._api(conn, req))
            return
        if self.token is not None and "token" in req.query and req.headers.get("upgrade") is None:
            # Trade the URL's token for a cookie, so the page's assets and websocket carry it.
            extra = f"Set-Cookie: {COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict\r\n"
            extra += f"Location: {req.path or '/'}\r\n"
            conn.sendall(_response("303 See Other", b"", "text/plain", extra))
            return
        self._pipe(conn, raw)

    def _same_origin(self, req: _Request) -> bool:
        """Refuse what another web site makes a browser send (a cross-site POST or websocket:
        its ``Origin`` is not this page), and, on a loopback bind, a ``Host`` that is not this
        machine (DNS rebinding)."""
        host = req.headers.get("host", "")
        origin = req.headers.get("origin")
        if origin is not None and origin != "null" and urlsplit(origin).netloc != host:
            return False
        if self.loopback:
            name = urlsplit(f"//{host}").hostname or ""
            return name in ("localhost", "127.0.0.1", "::1") or name.startswith("127.")
        return True

    def _authorised(self, req: _Request) -> bool:
        given = req.token()
        return given is not None and self.token is not None and hmac.compare_digest(
            given.encode(), self.token.encode()
        )

    def _api(self, conn: socket.socket, req: _Request) -> bytes:
        if req.path == "/api/state" and req.method == "GET":
            return _json("200 OK", self._state())
        if req.path != "/api/event":
            return _json("404 Not Found", {"error": f"no such endpoint {req.path}"})
        if req.method != "POST":
            return _json("405 Method Not Allowed", {"error": "POST /api/event"})
        body = req.raw.split(b"\r\n\r\n", 1)[1]
        try:
            length = int(req.headers.get("content-length", "0"))
        except ValueError:
            length = 0
        if length > _MAX_HEAD:
            return _json("413 Payload Too Large", {"error": "body too large"})
        while len(body) < length:
            chunk = conn.recv(65536)
            if not chunk:
                break
            body += chunk
        try:
            event = json.loads(body[:length] or b"{}")
            if not isinstance(event, dict) or "key" not in event:
                raise ValueError('the body must be a JSON object {"key": ..., "value": ...}')
            self._submit(str(event["key"]), event.get("value"))
        except ValueError as exc:  # json.JSONDecodeError is a ValueError
            return _json("400 Bad Request", {"error": str(exc).splitlines()[0]})
        return _json("200 OK", {"ok": True, "key": event["key"], "value": event.get("value")})

    def _pipe(self, conn: socket.socket, head: bytes) -> None:
        """Forward this connection to viser and back until either side closes."""
        try:
            up = socket.create_connection(("127.0.0.1", self.upstream_port), timeout=5)
        except OSError:
            conn.sendall(_response("502 Bad Gateway", b"viser is not up\n", "text/plain"))
            return
        up.settimeout(None)
        up.sendall(head)
        ws = head.lower().find(b"upgrade: websocket") >= 0
        if ws:
            with self._count_lock:
                self.viewers += 1

        def back() -> None:
            try:
                while chunk := up.recv(65536):
                    conn.sendall(chunk)
            except OSError:
                pass
            finally:
                _shut(conn)

        t = threading.Thread(target=back, name="gso-live-pipe", daemon=True)
        t.start()
        try:
            while chunk := conn.recv(65536):
                up.sendall(chunk)
        except OSError:
            pass
        finally:
            _shut(up)
            t.join(timeout=5)
            up.close()
            if ws:
                with self._count_lock:
                    self.viewers -= 1

    def close(self) -> None:
        """Stop accepting connections (open ones end with their peers)."""
        self._server.shutdown()
        self._server.server_close()


def _shut(sock: socket.socket) -> None:
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
