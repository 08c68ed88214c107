"""The live page: a viser scene and GUI fed by a run callback, steering through ``RunControls``.

Threads: the loop calls :meth:`LivePage.on_step` after every control step; that costs a clock
read, and, every ``1 / update_hz`` s of wall time, a copy of what the page shows (a few small
arrays) into a one-slot mailbox. A publisher thread of its own turns the latest copy into viser
messages (only while a browser is connected), so the loop never waits for the network. The
controls' callbacks run on viser's threads and only call ``controls.submit`` (validated there,
applied by the loop at the next control-step boundary, recorded in ``events.jsonl``).

Every browser tab sees the same scene and GUI (one run, one state); a batch lets the page pick
the robot it follows.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sims import metrics as M
from sims.runner.callbacks import RunCallback, RunView

from .scene import Shape, arena_shapes, link_shapes, quat_xyzw_to_wxyz

__all__ = ["LivePage", "Snapshot", "GAMMA_LOG_MIN", "gamma_from_slider", "slider_from_gamma"]

#: The γ slider runs over log10 γ from this value (its lowest position, which means γ = 0) …
GAMMA_LOG_MIN = -5.0
#: … to this one (γ = 0.1).
GAMMA_LOG_MAX = -1.0
#: Trailing window of the time series, s.
WINDOW_S = 30.0
#: Points per plotted series (the window is decimated to at most this many).
PLOT_POINTS = 300
#: Heat maps (motor values, C) and the trajectory are redrawn at most this often, Hz.
SLOW_HZ = 4.0


def gamma_from_slider(s: float) -> float:
    """γ for slider position ``s`` (log10 γ; the lowest position is γ = 0)."""
    return 0.0 if s <= GAMMA_LOG_MIN + 1e-9 else float(10.0 ** s)


def slider_from_gamma(g: float) -> float:
    """The slider position showing γ (clamped to the slider's range; γ = 0 is the lowest)."""
    if g <= 0:
        return GAMMA_LOG_MIN
    return float(min(GAMMA_LOG_MAX, max(GAMMA_LOG_MIN, round(math.log10(g), 2))))


@dataclass
class Snapshot:
    """What the page shows at one moment (copied in the loop's thread, drawn in the publisher's)."""

    step: int
    t: float
    batch_size: int
    robot: int
    poses: np.ndarray  # [L, 7] of the followed robot, its own frame
    com: np.ndarray  # [3]
    gammas: np.ndarray  # [B]
    k: int | None
    teacher_enabled: bool
    paused: bool
    speed: str
    rtf: float
    tle: float | None
    y: np.ndarray  # [m]
    C: np.ndarray | None  # [m, n]
    t_win: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v_win: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rho: float | None = None
    coverage: float | None = None
    traj: np.ndarray | None = None  # [T, 2]
    slow: bool = False  # carries the slow parts (heat maps, TLE, ρ, coverage, trajectory)
    hist: np.ndarray | None = None  # [T, 5] t, ρ, γ × 100, TLE, coverage over the window (0: undefined)

    def as_json(self) -> dict[str, Any]:
        """The API's ``GET /api/state``."""
        return {
            "step": self.step, "t": self.t, "batch_size": self.batch_size, "robot": self.robot,
            "gammas": [float(g) for g in self.gammas], "k": self.k,
            "teacher_enabled": self.teacher_enabled, "paused": self.paused, "speed": self.speed,
            "real_time_factor": self.rtf, "tle": self.tle,
            "v": float(self.v_win[-1]) if self.v_win.size else 0.0,
            "com": [float(c) for c in self.com], "rho_vk": self.rho, "coverage": self.coverage,
        }


def _controller_matrix(agent: Any, b: int) -> np.ndarray | None:
    """C of robot b: the controller of the agent or of the agent it wraps (None if there is none)."""
    for _ in range(4):
        ctrl = getattr(agent, "controller", None)
        C = getattr(ctrl, "C", None)
        if C is not None:
            return np.asarray(C[b].detach().cpu().numpy(), dtype=np.float64)
        agent = getattr(agent, "agent", None)
        if agent is None:
            return None
    return None


def _heat(a: np.ndarray, cell: int = 12, lim: float = 1.0) -> np.ndarray:
    """A diverging heat map of ``a`` [r, c] in [-lim, lim] (blue < 0 < red) as RGB uint8."""
    z = np.clip(np.atleast_2d(a) / lim, -1.0, 1.0)
    rgb = np.empty(z.shape + (3,))
    pos, neg = np.clip(z, 0, 1), np.clip(-z, 0, 1)
    rgb[..., 0] = 1 - neg * 0.8
    rgb[..., 1] = 1 - np.abs(z) * 0.8
    rgb[..., 2] = 1 - pos * 0.8
    img = (rgb * 255).astype(np.uint8)
    return np.kron(img, np.ones((cell, cell, 1), dtype=np.uint8))


class LivePage(RunCallback):
    """The live page of one run (a :class:`~sims.runner.callbacks.RunCallback`).

    Args:
        server: The started ``viser.ViserServer`` (bound to 127.0.0.1; :mod:`sims.live.gate` is
            the door the browser uses).
        controls: The run's ``RunControls`` (``submit(key, value)``).
        update_hz: Page updates per wall-clock second (``live.update_hz``).
    """

    def __init__(self, server: Any, controls: Any, update_hz: float = 20.0) -> None:
        self.server = server
        self.controls = controls
        self.period = 1.0 / float(update_hz)
        self._next = 0.0
        self._next_slow = 0.0
        self._robot = 0
        self._latest: Snapshot | None = None
        self._mail: Snapshot | None = None
        self._mail_lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = False
        self._built = False
        self._user_gamma_at = 0.0
        self._batch_size = 1
        self._paused_shown = False
        #: Page updates drawn (the benchmark's frames per second).
        self.frames = 0
        #: Errors of the publisher thread (drawing never stops the run; tests read this).
        self.errors: list[str] = []
        #: The slow measures at SLOW_HZ over the trailing window (kept whether or not a browser
        #: watches, so a page opened late shows the window): t, ρ, γ × 100, TLE, coverage.
        self._hist: deque[tuple[float, float, float, float, float]] = deque(
            maxlen=int(WINDOW_S * SLOW_HZ) + 4)
        self._links: list[Any] = []
        #: Set by :func:`sims.live.make_live_callback`: the gate, the address, the token.
        self.gate: Any = None
        self.url = ""
        self.token: str | None = None
        self.port = 0
        self._publisher = threading.Thread(target=self._publish_loop, name="gso-live-page",
                                           daemon=True)

    # ------------------------------------------------------------------ the loop's side
    def on_start(self, run: RunView) -> None:
        self._build(run)
        self._capture(run, slow=True)
        self._publisher.start()

    def on_step(self, run: RunView) -> None:
        now = time.perf_counter()
        if now < self._next:
            return
        self._next = now + self.period
        slow = now >= self._next_slow
        if slow:
            self._next_slow = now + 1.0 / SLOW_HZ
        self._capture(run, slow=slow)

    def on_end(self, run: RunView) -> None:
        self._capture(run, slow=True)
        self._stop = True
        self._wake.set()
        if self._publisher.is_alive():
            self._publisher.join(timeout=5)
        self.close_servers()

    def close_servers(self) -> None:
        """Close the gate and the viser server (the page goes away; idempotent)."""
        if self.gate is not None:
            self.gate.close()
            self.gate = None
        if self.server is not None:
            import contextlib
            import io

            with contextlib.redirect_stdout(io.StringIO()):  # "(viser) Server stopped"
                self.server.stop()
            self.server = None

    def viewers(self) -> int:
        """Browser tabs connected now (through the gate)."""
        return 0 if self.gate is None else int(self.gate.viewers)

    def state(self) -> dict[str, Any]:
        """The latest snapshot for the API (``{}`` before the run starts)."""
        s = self._latest
        return {} if s is None else s.as_json()

    def _capture(self, run: RunView, slow: bool) -> None:
        b = min(self._robot, run.batch_size - 1)
        st = run.state
        step = run.step
        L = len(self._links) or 1
        poses = np.asarray(st.link_poses[b], dtype=np.float64).copy() if st is not None \
            else np.tile([0.0, 0, 0, 0, 0, 0, 1], (L, 1))
        com = np.asarray(st.com[b], dtype=np.float64).copy() if st is not None else np.zeros(3)
        tle = None
        C = None
        if slow:
            try:
                d = run.agent.diagnostics()
                tle = float(d["tle"][b])
            except Exception:
                tle = None
            C = _controller_matrix(run.agent, b)
        snap = Snapshot(
            step=step, t=run.t, batch_size=run.batch_size, robot=b, poses=poses, com=com,
            gammas=np.asarray(run.gammas, dtype=np.float64), k=run.k,
            teacher_enabled=run.teacher_enabled, paused=run.paused, speed=run.speed,
            rtf=run.real_time_factor, tle=tle, y=np.asarray(run.y[b], dtype=np.float64).copy(), C=C,
            slow=slow,
        )
        ser = run.series
        if step > 0 and ser is not None:
            w = min(step, int(WINDOW_S / run.dt), 8000)
            lo = step - w
            stride = max(1, w // PLOT_POINTS)
            snap.v_win = np.asarray(ser.v[lo:step:stride, b], dtype=np.float64)
            snap.t_win = (np.arange(lo, step, stride) + 1) * run.dt
            if slow:
                if getattr(ser, "k", None) is not None:
                    snap.rho = M.rho_vk(np.asarray(ser.v[lo:step, b]), np.asarray(ser.k[lo:step]))
                lo_t = max(0, step - 8000)
                tstride = max(1, (step - lo_t) // 2000)
                snap.traj = np.asarray(ser.com_xy[lo_t:step:tstride, b], dtype=np.float64)
                bounds = getattr(run.robot, "arena_bounds", None)
                if bounds is not None and snap.traj.size:
                    snap.coverage = M.area_coverage(snap.traj, bounds[:2], bounds[2:], boxes=300)
        if slow:
            # 0 where a measure is not defined (ρ before k changes, coverage on a plane): the
            # browser's uPlot draws no line at all through a NaN.
            self._hist.append((
                snap.t, 0.0 if snap.rho is None else float(snap.rho),
                100.0 * float(snap.gammas[b]), 0.0 if tle is None else tle,
                0.0 if snap.coverage is None else float(snap.coverage)))
            snap.hist = np.asarray(self._hist, dtype=np.float64)
        self._latest = snap
        with self._mail_lock:
            old = self._mail
            if old is not None and old.slow and not slow:
                # keep the slow parts of a snapshot the publisher has not drawn yet
                snap.C, snap.tle, snap.traj = old.C, old.tle, old.traj
                snap.rho, snap.coverage, snap.slow = old.rho, old.coverage, True
                snap.hist = old.hist
            self._mail = snap
        self._wake.set()

    # ------------------------------------------------------------------ the page
    def _build(self, run: RunView) -> None:
        import viser

        srv = self.server
        gui, scene = srv.gui, srv.scene
        self._description = run.robot.description
        shapes = link_shapes(self._description)
        arena = getattr(getattr(run.robot, "backend", None), "arena", None)
        srv.scene.set_up_direction("+z")
        gui.configure_theme(show_share_button=False)  # no public tunnel around the token
        # Plain lights, no environment map and no shadows: cheap enough for a software-rendered
        # browser (headless, remote desktops) and the robot's colours stay saturated.
        scene.configure_environment_map(hdri=None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_ambient("/ambient", intensity=0.8)
        srv.initial_camera.position = (2.0, -4.5, 2.0)
        srv.initial_camera.look_at = (0.0, 0.0, 0.7)
        scene.add_grid("/ground", width=40.0, height=40.0, cell_size=1.0, position=(0, 0, 0.0))
        self._world = scene.add_frame("/world", show_axes=False)
        for i, s in enumerate(arena_shapes(arena)):
            self._add_shape(f"/world/arena/{i}", s)
        n_links = 1 + max((s.link for s in shapes), default=0)
        self._links = [scene.add_frame(f"/world/robot/l{i}", show_axes=False)
                       for i in range(n_links)]
        for j, s in enumerate(shapes):
            self._add_shape(f"/world/robot/l{s.link}/s{j}", s)
        self._traj = scene.add_line_segments(
            "/world/trajectory", points=np.zeros((1, 2, 3)), colors=(40, 160, 60), thickness=0.03)

        B = self._batch_size = run.batch_size
        self._status = gui.add_markdown("starting …")
        if B > 1:
            pick = gui.add_dropdown("robot", tuple(str(b) for b in range(B)), initial_value="0")

            @pick.on_update
            def _(e: Any) -> None:
                self._robot = int(pick.value)
                self._hist.clear()  # the window's measures were the other robot's

        self._follow = gui.add_checkbox("follow the robot", True)
        tabs = gui.add_tab_group()
        steer = tabs.add_tab("Steer", viser.Icon.ADJUSTMENTS)
        with steer:
            g0 = float(run.gammas[0]) if len(run.gammas) else 0.0
            self._gslider = gui.add_slider(
                "log10 γ", GAMMA_LOG_MIN, GAMMA_LOG_MAX, 0.05, slider_from_gamma(g0),
                marks=((GAMMA_LOG_MIN, "0"), (-4.0, "1e-4"), (-3.0, "1e-3"), (-2.0, "0.01"),
                       (GAMMA_LOG_MAX, "0.1")),
                hint="guidance.gamma on a log scale; the leftmost position is γ = 0")
            self._gnumber = gui.add_number("γ", g0, min=0.0, step=1e-4,
                                           hint="guidance.gamma, exactly")

            @self._gslider.on_update
            def _(e: Any) -> None:
                if e.client is not None:
                    g = gamma_from_slider(float(self._gslider.value))
                    self._submit_gamma(g)
                    self._gnumber.value = g

            @self._gnumber.on_update
            def _(e: Any) -> None:
                if e.client is not None:
                    g = max(0.0, float(self._gnumber.value))
                    self._submit_gamma(g)
                    self._gslider.value = slider_from_gamma(g)

            has_k = run.k is not None
            self._k = gui.add_button_group("k", ("-1", "0", "1"), disabled=not has_k,
                                           hint="teacher.k: the cross-motor shift from now on")
            self._k.on_click(lambda e: self._submit("teacher.k", int(self._k.value)))
            sw = gui.add_button("switch k now", disabled=not has_k,
                                hint="teacher.switch: the next k of the teacher's k_sequence")
            sw.on_click(lambda e: self._submit("teacher.switch"))
            self._teacher = gui.add_checkbox("teacher on", bool(run.teacher_enabled),
                                             disabled=run.teacher is None)

            @self._teacher.on_update
            def _(e: Any) -> None:
                if e.client is not None:
                    self._submit("teacher.enabled", bool(self._teacher.value))

        run_tab = tabs.add_tab("Run", viser.Icon.PLAYER_PLAY)
        with run_tab:
            self._pause = gui.add_button("pause", hint="run.pause: stop / go on at a step boundary")
            self._pause.on_click(lambda e: self._toggle_pause())
            one = gui.add_button("single step", hint="run.step: one control step while paused")
            one.on_click(lambda e: self._submit("run.step", 1))
            self._speed = gui.add_button_group("speed", ("fast", "realtime"),
                                               hint="run.speed: as fast as it goes, or real time")
            self._speed.on_click(lambda e: self._submit("run.speed", str(self._speed.value)))
            ck = gui.add_button("checkpoint now", hint="checkpoint.now: checkpoint.pt at once")
            ck.on_click(lambda e: self._submit("checkpoint.now"))
            self._clip_s = gui.add_number("clip seconds", 10.0, min=0.5, max=120.0, step=0.5)
            clip = gui.add_button("clip of the last seconds",
                                  hint="clip.now: a GIF of the last seconds in the run dir")
            clip.on_click(lambda e: self._submit("clip.now", float(self._clip_s.value)))
        self._paused_shown = bool(run.paused)
        self._message = gui.add_markdown("")

        plots = gui.add_folder("Plots")
        with plots:
            self._plot_v = self._uplot("v (m/s), |v|", ("v", "|v|"))
            self._plot_r = self._uplot("ρ(v,k), γ×100", ("ρ(v,k)", "γ×100"))
            self._plot_e = self._uplot("TLE, coverage %", ("TLE", "coverage %"))
            m = run.robot.n_motors
            self._img_y = gui.add_image(_heat(np.zeros((1, m))), label="motor values y")
            C0 = _controller_matrix(run.agent, 0)
            self._img_c = gui.add_image(_heat(np.zeros((m, run.robot.n_sensors)) if C0 is None
                                              else C0, lim=2.0), label="C (red > 0, blue < 0)")
        self._built = True

    def _uplot(self, title: str, labels: tuple[str, str]) -> Any:
        from viser import uplot

        x = np.zeros(1)
        return self.server.gui.add_uplot(
            data=(x, x.copy(), x.copy()),
            series=(uplot.Series(label="t (s)"),
                    uplot.Series(label=labels[0], stroke="#1f77b4", width=2),
                    uplot.Series(label=labels[1], stroke="#ff7f0e", width=2)),
            scales={"x": uplot.Scale(time=False)}, title=title, aspect=2.0)

    def _add_shape(self, name: str, s: Shape) -> None:
        scene = self.server.scene
        rgb = tuple(int(255 * c) for c in s.rgba[:3])
        wxyz = tuple(quat_xyzw_to_wxyz(np.asarray(s.quat)))
        # No shadows: a software-rendered browser (headless, a remote desktop) keeps up.
        kw: dict[str, Any] = dict(position=s.pos, wxyz=wxyz, cast_shadow=False,
                                  receive_shadow=False)
        if s.kind in ("box", "mesh"):
            scene.add_box(name, color=rgb, dimensions=s.size[:3], **kw)
        elif s.kind == "sphere":
            scene.add_icosphere(name, radius=s.size[0], color=rgb, **kw)
        else:  # cylinder, capsule: axis along the shape's z
            r, h = s.size[0], s.size[1]
            scene.add_cylinder(name, radius=r, height=h, color=rgb, **kw)
            if s.kind == "capsule":
                for end, sign in (("a", 1.0), ("b", -1.0)):
                    scene.add_frame(f"{name}_{end}", show_axes=False, position=s.pos, wxyz=wxyz)
                    scene.add_icosphere(f"{name}_{end}/cap", radius=r, color=rgb,
                                        position=(0.0, 0.0, sign * h / 2), cast_shadow=False,
                                        receive_shadow=False)

    def _submit(self, key: str, value: Any = None) -> None:
        try:
            self.controls.submit(key, value)
            self._message.content = f"`{key}` = `{value}` at the next control step"
        except ValueError as exc:
            self._message.content = f"**refused:** {exc}"

    def _toggle_pause(self) -> None:
        """Pause or resume; the label follows at once (a paused loop draws no new step)."""
        want = not self._paused_shown
        self._submit("run.pause", want)
        self._paused_shown = want
        self._pause.label = "resume" if want else "pause"

    def _submit_gamma(self, g: float) -> None:
        """γ of the robot the page follows (of the one robot at B = 1)."""
        self._user_gamma_at = time.perf_counter()
        if self._batch_size > 1:
            self._submit("guidance.gamma", {"robot": self._robot, "value": g})
        else:
            self._submit("guidance.gamma", g)

    # ------------------------------------------------------------------ the publisher thread
    def _publish_loop(self) -> None:
        while not self._stop:
            self._wake.wait(0.5)
            self._wake.clear()
            if not self.viewers():
                continue  # the mail waits: a browser that connects later sees the latest state
            with self._mail_lock:
                snap, self._mail = self._mail, None
            if snap is None:
                continue
            try:
                self._draw(snap)
                self.frames += 1
            except Exception as exc:  # a closed browser mid-update must not stop the run
                self.errors.append(repr(exc))
                self._message.content = f"page update failed: {exc!r}"[:200]

    def _draw(self, s: Snapshot) -> None:
        srv = self.server
        b = s.robot
        g = float(s.gammas[b])
        with srv.atomic():
            off = -s.com if self._follow.value else np.zeros(3)
            self._world.position = (float(off[0]), float(off[1]), 0.0)
            wxyz = quat_xyzw_to_wxyz(s.poses[:, 3:])
            for i, h in enumerate(self._links[: len(s.poses)]):
                h.position = s.poses[i, :3]
                h.wxyz = wxyz[i]
            k = "–" if s.k is None else str(s.k)
            state = "paused" if s.paused else "running"
            self._status.content = (
                f"**t = {s.t:.2f} s** (step {s.step}) · real time × {s.rtf:.2f} · {state} · "
                f"{s.speed}  \nrobot {b}: γ = {g:.4g} · k = {k} · teacher "
                f"{'on' if s.teacher_enabled else 'off'} · v = "
                f"{(s.v_win[-1] if s.v_win.size else 0.0):+.3f} m/s"
            )
            if s.paused != self._paused_shown:
                self._paused_shown = s.paused
                self._pause.label = "resume" if s.paused else "pause"
            if time.perf_counter() - self._user_gamma_at > 1.0 and abs(
                    float(self._gnumber.value) - g) > 1e-12:
                self._gnumber.value = g
                self._gslider.value = slider_from_gamma(g)
            if s.v_win.size:
                self._plot_v.data = (s.t_win, s.v_win, np.abs(s.v_win))
            if s.slow:
                h = s.hist  # t, ρ, γ × 100, TLE, coverage (0: not defined)
                if h is not None and len(h):
                    self._plot_r.data = (h[:, 0], h[:, 1], h[:, 2])
                    self._plot_e.data = (h[:, 0], h[:, 3], h[:, 4])
                self._img_y.image = _heat(s.y[None, :])
                if s.C is not None:
                    self._img_c.image = _heat(s.C, lim=max(1.0, float(np.abs(s.C).max())))
                if s.traj is not None and len(s.traj) > 1:
                    p = np.concatenate([s.traj, np.full((len(s.traj), 1), 0.02)], axis=1)
                    self._traj.points = np.stack([p[:-1], p[1:]], axis=1)

    def close(self) -> None:
        """Stop the publisher (the servers are closed by their owner)."""
        self._stop = True
        self._wake.set()
