"""The live page's server without a browser (sims.live; docs/live.md): its HTTP API, the access
token, the one-line errors, and a run steered through the API rerun bit for bit by ``replay=``.

The browser itself is tests/test_live_browser.py; that ``live=false`` imports nothing of
sims.live is tests/test_events.py's.
"""

from __future__ import annotations

import json
import socket
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("viser", reason="the live page needs viser (pip install -e '.[test]')")

from sims.live import LiveError, make_live_callback  # noqa: E402
from sims.live.scene import arena_shapes, link_shapes  # noqa: E402
from sims.runner.events import RunControls  # noqa: E402


def _request(url: str, body: dict[str, Any] | None = None,
             headers: dict[str, str] | None = None) -> tuple[int, bytes, Any]:
    """(status, body, response headers) of one request; an HTTP error is a status, not a raise."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers=headers or {},
                                 method="GET" if body is None else "POST")
    opener = urllib.request.build_opener(_NoRedirect)
    try:
        with opener.open(req, timeout=10) as r:
            return r.status, r.read(), r.headers
    except urllib.error.HTTPError as e:
        return e.code, e.read(), e.headers


class _NoRedirect(urllib.request.HTTPRedirectHandler):
    def redirect_request(self, *args: Any, **kwargs: Any) -> None:
        return None


def _page(controls: RunControls, host: str = "127.0.0.1", port: int = 0,
          token: str | None = None) -> Any:
    return make_live_callback({"host": host, "port": port, "token": token, "update_hz": 20.0},
                              controls, echo=False)


def test_api_submits_events_and_refuses_bad_ones() -> None:
    controls = RunControls(batch_size=2)
    page = _page(controls)
    try:
        base = f"http://127.0.0.1:{page.port}"
        assert page.token is None and page.url == f"http://localhost:{page.port}/"
        status, body, _ = _request(base + "/api/event", {"key": "guidance.gamma", "value": 0.003})
        assert status == 200 and json.loads(body)["ok"] is True
        status, _, _ = _request(base + "/api/event",
                                {"key": "guidance.gamma", "value": {"robot": 1, "value": 0.01}})
        assert status == 200
        status, body, _ = _request(base + "/api/event", {"key": "guidance.gamma", "value": -1})
        assert status == 400
        err = json.loads(body)["error"]
        assert "guidance.gamma must be" in err and "\n" not in err
        status, body, _ = _request(base + "/api/event", {"key": "no.such", "value": 1})
        assert status == 400 and "the event key must be one of" in json.loads(body)["error"]
        assert controls.take() == [("guidance.gamma", 0.003),
                                   ("guidance.gamma", {"robot": 1, "value": 0.01})]
        status, body, _ = _request(base + "/api/state")
        assert status == 200 and json.loads(body) == {}  # no run started yet
    finally:
        page.close_servers()


def test_token_required_off_localhost_and_a_request_without_it_changes_nothing() -> None:
    controls = RunControls(batch_size=1)
    page = _page(controls, host="0.0.0.0")
    try:
        token = page.token
        assert token and len(token) >= 20 and f"?token={token}" in page.url
        base = f"http://127.0.0.1:{page.port}"
        for headers in ({}, {"X-Live-Token": "wrong"}, {"Cookie": "gso_live_token=wrong"}):
            status, _, _ = _request(base + "/api/event", {"key": "teacher.enabled", "value": False},
                                    headers)
            assert status == 403
        assert _request(base + "/")[0] == 403  # the page itself
        assert _request(base + "/api/state")[0] == 403
        assert not controls.pending() and controls.take() == []
        status, _, _ = _request(base + "/api/event", {"key": "teacher.enabled", "value": False},
                                {"X-Live-Token": token})
        assert status == 200 and controls.take() == [("teacher.enabled", False)]
        # The printed URL trades its token for a cookie (the page's assets and websocket).
        status, _, headers = _request(base + f"/?token={token}")
        assert status == 303 and f"gso_live_token={token}" in headers["Set-Cookie"]
        status, body, _ = _request(base + "/", headers={"Cookie": f"gso_live_token={token}"})
        assert status == 200 and b"<html" in body.lower()
    finally:
        page.close_servers()


def test_other_sites_and_foreign_hosts_are_refused() -> None:
    controls = RunControls(batch_size=1)
    page = _page(controls)
    try:
        base = f"http://127.0.0.1:{page.port}"
        ev = {"key": "run.pause", "value": True}
        assert _request(base + "/api/event", ev, {"Origin": "http://evil.example"})[0] == 403
        assert _request(base + "/api/event", ev, {"Host": "evil.example"})[0] == 403  # rebinding
        assert _request(base + "/", headers={"Host": "evil.example:80"})[0] == 403
        assert controls.take() == []
        same = {"Origin": f"http://127.0.0.1:{page.port}"}
        assert _request(base + "/api/event", ev, same)[0] == 200
        assert controls.take() == [("run.pause", True)]
    finally:
        page.close_servers()


def test_a_given_token_is_required_on_localhost_too() -> None:
    controls = RunControls(batch_size=1)
    page = _page(controls, token="s3cret-s3cret-s3cret")
    try:
        base = f"http://127.0.0.1:{page.port}"
        assert _request(base + "/api/event", {"key": "run.pause", "value": True})[0] == 403
        assert controls.take() == []
    finally:
        page.close_servers()


def test_port_in_use_and_unbindable_host_are_one_line() -> None:
    controls = RunControls(batch_size=1)
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    try:
        port = busy.getsockname()[1]
        with pytest.raises(LiveError) as e:
            _page(controls, port=port)
        msg = str(e.value)
        assert "\n" not in msg and f"live.port={port}" in msg and "in use" in msg
    finally:
        busy.close()
    with pytest.raises(LiveError) as e:
        _page(controls, host="192.0.2.77", port=8765)  # TEST-NET-1: no interface has it
    msg = str(e.value)
    assert "\n" not in msg and "live.host=192.0.2.77" in msg and "cannot bind" in msg


def test_shapes_from_the_descriptions() -> None:
    from sims.robots.arena import ArenaSpec
    from sims.robots.description import armband_description, twowheeled_description

    arm = link_shapes(armband_description(13))
    assert len(arm) == 13 and {s.kind for s in arm} == {"box"}
    assert arm[0].size == (0.3, 1.6, 0.1) and arm[0].rgba != arm[1].rgba
    tw = link_shapes(twowheeled_description())
    assert [s.kind for s in tw] == ["capsule", "cylinder", "cylinder"] and [s.link for s in tw] == [0, 1, 2]
    walls = arena_shapes(ArenaSpec(n_obstacles=3))
    assert len(walls) == 4 + 3 and all(s.kind == "box" for s in walls)
    assert arena_shapes(None) == [] and arena_shapes(ArenaSpec(kind="plane")) == []
    with pytest.raises(ValueError, match="the live page draws"):
        link_shapes(object())


def test_an_api_event_lands_in_events_jsonl_and_replay_reruns_the_run_bit_for_bit(
        tmp_path: Path) -> None:
    from _live_run import LiveRun, compose_run, events, series

    cfg = compose_run("duration=2.5", "seed=3")
    steered = LiveRun(cfg, tmp_path / "steered").start()
    steered.event("run.speed", "realtime")  # slow enough to steer it by hand, as a user would
    steered.wait_step(60)
    steered.event("guidance.gamma", 0.01)
    steered.wait_step(120)
    steered.event("teacher.k", -1)
    steered.event("run.speed", "fast")
    steered.join()
    ev = events(tmp_path / "steered")
    by_key = {e["key"]: e for e in ev}
    assert set(by_key) == {"run.speed", "guidance.gamma", "teacher.k"}
    n = by_key["guidance.gamma"]["step"]
    assert 60 <= n < by_key["teacher.k"]["step"] < 250
    g = steered.log.gammas
    assert set(g[:n]) == {0.0} and set(g[n:]) == {0.01}  # from that control step on

    replayed = LiveRun(cfg, tmp_path / "replayed", live=False, replay=tmp_path / "steered").start()
    replayed.join()
    assert replayed.log.gammas == g
    a, b = series(tmp_path / "steered"), series(tmp_path / "replayed")
    assert a.keys() == b.keys() and "v" in a
    for key in a:
        assert np.array_equal(a[key], b[key]), key  # bit for bit
    plain = LiveRun(cfg, tmp_path / "plain", live=False).start()
    plain.join()
    assert not np.array_equal(series(tmp_path / "plain")["k"], a["k"])  # the events mattered
