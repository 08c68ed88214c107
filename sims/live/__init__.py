"""The live page of a run (``gso-run ... live=true``; docs/live.md).

:func:`make_live_callback` starts the page's servers before the loop and returns the run callback
that feeds it. Nothing here is imported by ``gso-run`` unless ``live=true``, and this module
imports viser only inside that function.

The parts: :mod:`sims.live.scene` (the shapes drawn, from the robots' descriptions; numpy only),
:mod:`sims.live.gate` (the one port the browser and the API use; the access token),
:mod:`sims.live.page` (the viser scene and GUI, a ``RunCallback``).
"""

from __future__ import annotations

import contextlib
import errno
import io
import logging
import secrets
from typing import TYPE_CHECKING, Any

from sims.runner.config import ConfigError

if TYPE_CHECKING:
    from .page import LivePage

__all__ = ["make_live_callback", "LiveError"]


class LiveError(ConfigError, ValueError):
    """The page cannot be served (a port in use, a host that cannot be bound): one line (gso-run
    prints only the message, as for a bad config value); the run does not start."""


def _get(cfg: Any, key: str, default: Any) -> Any:
    if isinstance(cfg, dict):
        return cfg.get(key, default)
    return getattr(cfg, key, default)


def make_live_callback(live_cfg: Any, controls: Any, run_dirs: Any = None,
                       *, echo: bool = True) -> LivePage:
    """Start the live page and return its run callback (raises before the loop starts).

    Args:
        live_cfg: ``live.*`` (``host``, ``port``, ``token``, ``update_hz``; a dataclass, a
            DictConfig or a dict). ``port`` 0 takes any free port (tests; the URL says which).
        controls: The run's ``RunControls`` (the page and the API only ``submit`` to it).
        run_dirs: The run's output directories (named in the printed line; optional).
        echo: Print the URL (the first thing the run prints).

    Returns:
        The :class:`~sims.live.page.LivePage` (a ``RunCallback``); ``.url`` is the page's address,
        ``.token`` the access token or None, ``.port`` the bound port.

    Raises:
        LiveError: One line: the port is in use or the host cannot be bound.
    """
    import viser

    from .gate import Gate, is_loopback
    from .page import LivePage

    host = str(_get(live_cfg, "host", "127.0.0.1"))
    port = int(_get(live_cfg, "port", 8080))
    token = _get(live_cfg, "token", None)
    update_hz = float(_get(live_cfg, "update_hz", 20.0))
    if token is None and not is_loopback(host):
        token = secrets.token_urlsafe(18)
    # websockets logs every connection at INFO (Hydra's log level): only its warnings
    logging.getLogger("websockets").setLevel(logging.WARNING)
    # viser itself only on this machine, on a port the OS picks; the gate is the door.
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner names its inner port
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    page = LivePage(server, controls, update_hz)
    try:
        gate = Gate(host, port, server.get_port(), token, controls.submit, page.state)
    except OSError as exc:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        why = "the port is in use" if exc.errno == errno.EADDRINUSE else (
            f"cannot bind it ({exc.strerror or exc})")
        hint = "choose another live.port" if is_loopback(host) else (
            "choose another live.port, or live.host=127.0.0.1")
        raise LiveError(f"gso-run: live.host={host} live.port={port}: {why}; {hint}") from None
    shown = "localhost" if host in ("127.0.0.1", "localhost") else host
    if host in ("0.0.0.0", "::"):
        import socket

        shown = socket.gethostname()
    page.gate = gate
    page.token = token
    page.port = gate.port
    page.url = f"http://{shown}:{gate.port}/" + (f"?token={token}" if token else "")
    if echo:
        where = f" (run: {run_dirs[0]})" if run_dirs else ""
        print(f"gso-run: live page at {page.url}{where}", flush=True)
        if is_loopback(host):
            print(f"gso-run: from another machine: ssh -L {gate.port}:localhost:{gate.port} "
                  f"<this host>, then open http://localhost:{gate.port}/", flush=True)
    return page
