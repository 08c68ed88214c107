"""Teaching by demonstration: a cross-sensor teaching configuration from demonstrated sensors.

The paper (Discussion) proposes: "A certain behavior is demonstrated by a human operator by
passively moving the robot. In the case of the ARMBAND robot, one can easily imagine that the
robot is pushed along the ground such that a locomotion pattern is formed. Based on the sensor
readings, the correlations between the sensor channels can be determined and serve as a basis
for the construction of a specific cross-sensor teaching configuration."

:func:`lagged_correlations` is that determination, :func:`derive_coupling` the construction
(the estimator and its lag are documented in docs/demonstration.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import non_negative, positive_int

__all__ = [
    "DemonstrationError",
    "DerivedCoupling",
    "lagged_correlations",
    "derive_coupling",
    "ESTIMATORS",
]

#: How π is read off the correlation matrix: ``"circulant"`` (one shift s for all channels, the
#: ring's rotational symmetry) or ``"argmax"`` (each channel its own best source).
ESTIMATORS = ("circulant", "argmax")


class DemonstrationError(ValueError):
    """The demonstration has too little motion (or too few samples) to derive a coupling."""


@dataclass(frozen=True)
class DerivedCoupling:
    """What :func:`derive_coupling` found.

    Attributes:
        perm: ``perm[i]`` is the source sensor of sensor i (the teacher's π).
        corr: ``corr[i, j] = corr(x_i(t), x_j(t − lag))``, ``[n, n]``.
        lag: The lag in samples of the demonstrated series.
        shift: For ``"circulant"``: the chosen s of ``π(i) = (i + s) mod n``; else None.
        shift_scores: For ``"circulant"``: the mean correlation of each shift s = 0 … n − 1.
        activity: The mean over channels of the standard deviation of the series.
        estimator: ``"circulant"`` or ``"argmax"``.
    """

    perm: list[int]
    corr: np.ndarray
    lag: int
    shift: int | None
    shift_scores: np.ndarray | None
    activity: float
    estimator: str


def lagged_correlations(sensors: np.ndarray, lag: int) -> np.ndarray:
    """``corr[i, j] = corr(x_i(t), x_j(t − lag))`` (Pearson, over the samples both exist).

    Args:
        sensors: ``[T, n]`` sensor values, T > lag + 1.
        lag: The delay in samples (≥ 1).

    Returns:
        ``[n, n]``; a constant channel gives 0 in its rows and columns.
    """
    positive_int("lag", lag)
    X = np.asarray(sensors, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] <= lag + 1:
        raise ValueError(f"sensors must have shape [T, n] with T > lag + 1 = {lag + 1}, got {X.shape}")
    now, before = X[lag:], X[:-lag]
    now = now - now.mean(0)
    before = before - before.mean(0)
    sn, sb = now.std(0), before.std(0)
    denom = np.outer(sn, sb) * len(now)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(denom > 0, now.T @ before / np.where(denom > 0, denom, 1.0), 0.0)
    return corr


def derive_coupling(
    sensors: np.ndarray,
    lag: int = 1,
    *,
    estimator: str = "circulant",
    min_activity: float = 0.01,
    exclude_self: bool = True,
) -> DerivedCoupling:
    """Construct a cross-sensor teaching configuration π from demonstrated sensors.

    Estimator (docs/demonstration.md): with ``C = lagged_correlations(sensors, lag)``,

    - ``"circulant"``: the ring is rotationally symmetric, so one shift s serves all channels:
      ``s = argmax_{s ≠ 0} mean_i C[i, (i + s) mod n]`` and ``π(i) = (i + s) mod n``. The cross-motor
      permutation ``π(i) = (i + k + ⌊m/2⌋) mod m`` (paper Eqs. 12–13) is of this form.
    - ``"argmax"``: ``π(i) = argmax_{j ≠ i} C[i, j]`` per channel.

    The teacher then asks ``x_i(t) ≈ x_{π(i)}(t − 1)``: sensor i repeats what its source showed.

    Args:
        sensors: ``[T, n]`` sensor values recorded while the robot was moved.
        lag: The delay of the correlations, in samples of ``sensors``.
        estimator: One of :data:`ESTIMATORS`.
        min_activity: Least mean standard deviation of the channels; below it the demonstration
            showed no motion to learn from.
        exclude_self: Leave s = 0 (π = identity) out; an identity teacher teaches nothing.

    Raises:
        DemonstrationError: Too few samples or too little motion (the message says which).
        ValueError: A bad ``estimator``, ``lag`` or ``min_activity``.
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {ESTIMATORS}, got {estimator!r}")
    positive_int("lag", lag)
    non_negative("min_activity", min_activity)
    X = np.asarray(sensors, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] < 2:
        raise ValueError(f"sensors must have shape [T, n] with n >= 2, got {X.shape}")
    if X.shape[0] < lag + 10:
        raise DemonstrationError(
            f"the demonstration has {X.shape[0]} samples; at least lag + 10 = {lag + 10} are needed"
        )
    if not np.isfinite(X).all():
        raise DemonstrationError("the demonstration's sensor values are not all finite")
    activity = float(X.std(0).mean())
    if activity < min_activity:
        raise DemonstrationError(
            f"the demonstration shows too little motion to derive a coupling: mean sensor std "
            f"{activity:.3g} < min_activity {min_activity:g} (push harder or longer)"
        )
    corr = lagged_correlations(X, lag)
    n = X.shape[1]
    if estimator == "circulant":
        idx = np.arange(n)
        scores = np.array([corr[idx, (idx + s) % n].mean() for s in range(n)])
        cand = scores.copy()
        if exclude_self:
            cand[0] = -np.inf
        s = int(np.argmax(cand))
        return DerivedCoupling([int((i + s) % n) for i in range(n)], corr, lag, s, scores,
                               activity, estimator)
    c = corr.copy()
    if exclude_self:
        np.fill_diagonal(c, -np.inf)
    return DerivedCoupling([int(np.argmax(c[i])) for i in range(n)], corr, lag, None, None,
                           activity, estimator)
