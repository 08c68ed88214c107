"""The paper's measures as pure functions on numpy arrays (docs/reproduction/README.md).

Every function takes the full-rate time series of one run (sampled at the control rate,
``dt`` seconds apart) and returns a plain ``float`` (or ``None`` where the measure does not
apply), so the numbers in ``metrics.json`` can be recomputed from ``timeseries.npz``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "direction_signal",
    "mean_velocity",
    "mean_abs",
    "rho_vk",
    "pearson_from_sums",
    "window_mean",
    "trailing_mean",
    "trailing_label",
    "WINDOWS_S",
    "box_index",
    "sliding_mean",
    "area_coverage",
    "distance",
    "time_to_start",
    "second_half_mean",
    "windows_against",
    "reversal_times",
    "REVERSAL_SPEED",
]

#: Speed in the new direction (m/s, 10-s mean of v·D) that marks a reversal after a switch of k
#: (Fig. 5b; the measure of the reference's reversal times in docs/fidelity.md).
REVERSAL_SPEED = 0.3


def direction_signal(k: np.ndarray) -> np.ndarray:
    """The direction signal ``D = 2k - 1`` of Fig. 5 (k = 1 -> forward, k = 0 -> backward).

    Args:
        k: Cross-motor shift ``k(t)`` per control step, integers in {-1, 0, 1}.

    Returns:
        ``D(t)`` as float64.
    """
    return 2.0 * np.asarray(k, dtype=np.float64) - 1.0


def mean_velocity(v: np.ndarray) -> float:
    """``<v>``: the mean of the signed velocity over the whole run."""
    v = _as_1d(v, "v")
    return float(v.mean())


def mean_abs(a: np.ndarray) -> float:
    """``<|a|>``: the mean of the absolute value over the whole run (``<|v|>``, ``<|omega_z|>``)."""
    a = _as_1d(a, "a")
    return float(np.abs(a).mean())


def rho_vk(v: np.ndarray, k: np.ndarray) -> float | None:
    """Pearson correlation ``rho(v, k)`` of the velocity with ``D = 2k - 1`` (Fig. 5a).

    Args:
        v: Velocity per control step, shape [T].
        k: Cross-motor shift per control step, shape [T].

    Returns:
        The correlation in [-1, 1], or ``None`` if ``D`` (or ``v``) is constant, where the
        correlation is undefined (e.g. a fixed k).
    """
    v = _as_1d(v, "v")
    d = direction_signal(_as_1d(k, "k"))
    if d.shape != v.shape:
        raise ValueError(f"v and k must have the same length, got {v.shape} and {d.shape}")
    dv, dd = v - v.mean(), d - d.mean()
    sv, sd = float(np.sqrt(dv @ dv)), float(np.sqrt(dd @ dd))
    if sd == 0.0 or sv == 0.0:
        return None
    return float(np.clip((dv @ dd) / (sv * sd), -1.0, 1.0))


def pearson_from_sums(
    n: int,
    sum_a: np.ndarray,
    sum_aa: np.ndarray,
    sum_b: np.ndarray | float,
    sum_bb: np.ndarray | float,
    sum_ab: np.ndarray,
) -> np.ndarray:
    """Pearson correlation from running sums (the streaming form of :func:`rho_vk`).

    Args:
        n: Number of samples.
        sum_a, sum_aa: Σa and Σa² (one value per robot, e.g. of v).
        sum_b, sum_bb: Σb and Σb² (e.g. of D = 2k − 1).
        sum_ab: Σab.

    Returns:
        The correlation per entry; NaN where a or b is constant (undefined).
    """
    cov = sum_ab - np.multiply(sum_a, sum_b) / n
    var_a = sum_aa - np.square(sum_a) / n
    var_b = np.asarray(sum_bb - np.square(sum_b) / n, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = cov / np.sqrt(var_a * var_b)
    return np.where((var_b > 1e-12) & (var_a > 1e-12), np.clip(r, -1.0, 1.0), np.nan)


#: The windowed velocity means logged and plotted (TensorBoard ``motion/v_trailing_<name>``,
#: run.png, gso-report's Fig. 4b/5b): name -> window length in seconds.
WINDOWS_S = {"10s": 10.0, "1min": 60.0}


def window_mean(v: np.ndarray, end: int, window: int) -> np.ndarray:
    """The trailing mean at one time: the mean of the last ``window`` samples before ``end``.

    This is :func:`trailing_mean` evaluated at sample ``end - 1`` (fewer samples at the start).

    Args:
        v: Samples, shape [T, ...].
        end: One past the last sample of the window, 1 <= end <= T.
        window: Window length in samples, >= 1.

    Returns:
        ``v[max(0, end - window):end].mean(0)``, shape ``v.shape[1:]``.
    """
    if window < 1:
        raise ValueError(f"Invalid window: {window} (must be >= 1)")
    if not 1 <= end <= v.shape[0]:
        raise ValueError(f"Invalid end: {end} (must be in 1 … {v.shape[0]})")
    return np.asarray(v[max(0, end - window) : end].mean(0))


def trailing_mean(v: np.ndarray, window: int) -> np.ndarray:
    """Trailing sliding mean: ``out[i] = mean(v[max(0, i - window + 1) : i + 1])``.

    The one definition of a windowed mean of the TensorBoard log, run.png and gso-report: the
    value at time ``t`` averages the ``window`` samples that end at ``t``; before a full window
    has passed (``i < window - 1``) it averages the samples so far. Plots show it from the
    first full window on (:func:`trailing_label` names it).

    Args:
        v: Samples, shape [T].
        window: Window length in samples, >= 1.

    Returns:
        Array of shape [T]; entry ``i`` belongs to time ``(i + 1) * dt`` (the end of the window).
    """
    v = np.asarray(v, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"v must be one-dimensional, got shape {v.shape}")
    if window < 1:
        raise ValueError(f"Invalid window: {window} (must be >= 1)")
    c = np.concatenate(([0.0], np.cumsum(v, dtype=np.float64)))
    i = np.arange(v.size)
    lo = np.maximum(0, i - window + 1)
    return (c[i + 1] - c[lo]) / (i + 1 - lo)


def trailing_label(window_s: float) -> str:
    """The name of :func:`trailing_mean` over ``window_s`` seconds in legends and axis labels."""
    return f"{window_s:g}-s trailing mean"


def sliding_mean(v: np.ndarray, window: int) -> np.ndarray:
    """Forward sliding mean: ``out[i] = mean(v[i : i + window])`` (the "valid" part only).

    The window that *starts* at sample ``i``: what :func:`time_to_start` searches (the first
    window from ``t`` on that exceeds the threshold). The windowed means that are logged and
    plotted are the trailing ones of :func:`trailing_mean`.

    Args:
        v: Samples, shape [T].
        window: Window length in samples, 1 <= window.

    Returns:
        Array of shape [max(T - window + 1, 0)]; sample ``i`` belongs to the window starting
        at ``i``, i.e. time ``i * dt``.
    """
    v = _as_1d(v, "v")
    if window < 1:
        raise ValueError(f"Invalid window: {window} (must be >= 1)")
    if v.size < window:
        return np.empty(0, dtype=np.float64)
    c = np.concatenate(([0.0], np.cumsum(v, dtype=np.float64)))
    return (c[window:] - c[:-window]) / window


def area_coverage(
    xy: np.ndarray,
    x_range: Sequence[float],
    y_range: Sequence[float],
    boxes: int = 300,
) -> float:
    """Box-counting area coverage (Fig. 2a), in percent.

    The floor ``x_range × y_range`` is cut into ``boxes × boxes`` equal boxes; the result is the
    percentage of boxes that contain at least one sample of the robot centre. Samples outside
    the floor are ignored.

    Args:
        xy: Centre positions, shape [T, 2].
        x_range: ``(x_min, x_max)`` of the floor.
        y_range: ``(y_min, y_max)`` of the floor.
        boxes: Boxes per side (paper: 300).

    Returns:
        Coverage in percent, 0 … 100.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy must have shape [T, 2], got {xy.shape}")
    index, inside = box_index(xy, x_range, y_range, boxes)
    visited = np.unique(index[inside]).size
    return 100.0 * visited / (boxes * boxes)


def box_index(
    xy: np.ndarray,
    x_range: Sequence[float],
    y_range: Sequence[float],
    boxes: int = 300,
) -> tuple[np.ndarray, np.ndarray]:
    """The box of :func:`area_coverage`'s grid that each position falls in.

    Args:
        xy: Positions, shape [..., 2].
        x_range, y_range: The floor, as in :func:`area_coverage`.
        boxes: Boxes per side.

    Returns:
        ``(index, inside)``, shape ``xy.shape[:-1]``: the flat box index ``ix · boxes + iy`` and
        whether the position is on the floor (``index`` is meaningless where it is not).
    """
    if boxes < 1:
        raise ValueError(f"Invalid boxes: {boxes} (must be >= 1)")
    (x0, x1), (y0, y1) = (float(x_range[0]), float(x_range[1])), (float(y_range[0]), float(y_range[1]))
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"Invalid floor ranges: x {x_range}, y {y_range}")
    xy = np.asarray(xy, dtype=np.float64)
    ix = np.floor((xy[..., 0] - x0) / (x1 - x0) * boxes).astype(np.int64)
    iy = np.floor((xy[..., 1] - y0) / (y1 - y0) * boxes).astype(np.int64)
    inside = (ix >= 0) & (ix < boxes) & (iy >= 0) & (iy < boxes)
    return ix * boxes + iy, inside


def distance(v: np.ndarray, dt: float, segment_length: float) -> float:
    """``dist``: the signed distance rolled, ``∫ v dt``, in segment lengths (Fig. 6).

    Args:
        v: Velocity per control step, shape [T].
        dt: Control step in seconds.
        segment_length: Length of one ARMBAND segment (0.4).
    """
    v = _as_1d(v, "v")
    if segment_length <= 0:
        raise ValueError(f"Invalid segment_length: {segment_length} (must be > 0)")
    return float(v.sum() * dt / segment_length)


def time_to_start(
    v: np.ndarray,
    dt: float,
    direction: np.ndarray | float = 1.0,
    threshold: float = 0.2,
    window_s: float = 10.0,
) -> float | None:
    """``tts``: the first time t at which mean(v over [t, t + window]) in the guided direction
    exceeds ``threshold`` (Fig. 6).

    Args:
        v: Velocity per control step, shape [T].
        dt: Control step in seconds.
        direction: The guided direction ``D`` (+1 forward, -1 backward), a scalar or one value
            per step (then ``v * D`` is averaged, so a switching D is followed).
        threshold: Speed threshold in m/s (default 0.2).
        window_s: Window length in seconds (default 10).

    Returns:
        The start time of the first such window in seconds, or ``None`` if no window of the
        run exceeds the threshold.
    """
    v = _as_1d(v, "v")
    d = np.broadcast_to(np.asarray(direction, dtype=np.float64), v.shape)
    window = max(1, int(round(window_s / dt)))
    means = sliding_mean(v * d, window)
    hits = np.flatnonzero(means > threshold)
    return float(hits[0] * dt) if hits.size else None


def second_half_mean(v: np.ndarray) -> float:
    """Mean of v over the second half of the run (the reference speed measure of docs/reproduction)."""
    v = _as_1d(v, "v")
    if v.size == 0:
        raise ValueError("v must not be empty")
    return float(v[v.size // 2 :].mean())


def windows_against(
    v: np.ndarray, dt: float, direction: np.ndarray, *, window_s: float = 10.0, min_speed: float = 0.1
) -> float:
    """Fraction of the run's non-overlapping ``window_s`` windows in which the robot moves against
    the guided direction: mean of ``v·D`` over the window below ``−min_speed`` (m/s).

    In the reference simulation ≤ 1 % of 10-s windows went against k (docs/reproduction).
    """
    v = _as_1d(v, "v")
    d = np.broadcast_to(np.asarray(direction, dtype=np.float64), v.shape)
    w = max(1, int(round(window_s / dt)))
    n = v.size // w
    if n == 0:
        return 0.0
    means = (v[: n * w] * d[: n * w]).reshape(n, w).mean(axis=1)
    return float((means < -min_speed).mean())


def reversal_times(
    v: np.ndarray, dt: float, k: np.ndarray, *, threshold: float = REVERSAL_SPEED,
    window_s: float = 10.0,
) -> list[tuple[float, float | None]]:
    """The time from each switch of k until the robot rolls the new way (Fig. 5b).

    For each switch at step s, the first t >= 0 such that the mean of ``v·D`` over
    [s·dt + t, s·dt + t + window_s] exceeds ``threshold``, with D = 2k − 1 of the new phase and the
    window inside that phase (it ends at the next switch or the end of the run).

    Args:
        v: Velocity per control step, shape [T].
        dt: Control step in seconds.
        k: k per control step, shape [T].
        threshold: Speed in the new direction, m/s (default :data:`REVERSAL_SPEED`).
        window_s: Window length in seconds (default 10).

    Returns:
        One ``(phase_s, reversal_s)`` per switch: the length of the phase the switch begins (s)
        and the time to the reversal (s), ``None`` where none came within the phase.
    """
    v = _as_1d(v, "v")
    k = np.asarray(k)
    if k.shape != v.shape:
        raise ValueError(f"k must have the shape of v {v.shape}, got {k.shape}")
    d = direction_signal(k)
    window = max(1, int(round(window_s / dt)))
    switches = np.flatnonzero(np.diff(k) != 0) + 1
    ends = np.append(switches[1:], v.size) if switches.size else switches
    out: list[tuple[float, float | None]] = []
    for s, e in zip(switches, ends, strict=True):
        means = sliding_mean(v[s:e] * d[s:e], window) if e - s >= window else np.empty(0)
        hits = np.flatnonzero(means > threshold)
        out.append((float((e - s) * dt), float(hits[0] * dt) if hits.size else None))
    return out


def _as_1d(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    if a.size == 0:
        raise ValueError(f"{name} is empty")
    return a
