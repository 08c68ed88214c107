"""Teachers: where the guidance target comes from each step (paper Eqs. 10–13).

A teacher is called by :class:`~gso_torch.GuidedAgent` once per control step, after the
controller's step: ``teacher(t, last_y, x, last_x) -> target | None``, with ``last_y`` the motor
values of the previous step ``y_{t−1}`` (``[B, m]``), ``x`` this step's sensors and ``last_x`` the
previous step's sensors. The target is used by the next learning step. ``teacher.space`` says
whether the target is in motor or sensor space.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import Tensor

from ._checks import (
    ArgumentError,
    check_choice,
    check_float,
    check_int,
    check_items,
    finite,
    is_integer,
    is_number,
    non_negative,
    positive_int,
)

__all__ = [
    "K_VALUES",
    "Teacher",
    "MotorSignalTeacher",
    "CrossMotorTeacher",
    "PairwiseTeacher",
    "SensorTeacher",
    "CrossSensorTeacher",
    "cross_motor_permutation",
    "coupled_motors",
]

K_VALUES = (-1, 0, 1)

#: θ of the coupling teachers: a source engages where ``|value| >= θ``; the values lie in (−1, 1)
#: (the motors always, the sensors of the robots here), so from 1 on it (almost) never would.
THRESHOLD_ALLOWED = "a number in [0, 1) (|value| >= θ engages the coupling; from 1 on it never does)"


def check_threshold(value: float) -> float:
    """θ in ``[0, 1)``, or an :class:`~gso_torch._checks.ArgumentError` naming ``threshold``."""
    try:
        return check_float("threshold", value, 0.0, 1.0, high_open=True)
    except ArgumentError:
        raise ArgumentError("threshold", THRESHOLD_ALLOWED, value) from None


def check_k(name: str, value: int) -> int:
    """A cross-motor shift k, one of :data:`K_VALUES`."""
    if not is_integer(value):
        raise ArgumentError(name, f"one of {K_VALUES}", value)
    return int(check_choice(name, value, K_VALUES))


def _indices(name: str, value: Sequence[int], n: int, what: str) -> list[int]:
    """A non-empty list of indices in ``[0, n)``."""
    allowed = f"a non-empty list of {what} indices in [0, {n})"
    return [int(j) for j in check_items(name, value, lambda j: is_integer(j) and 0 <= j < n, allowed)]


class Teacher:
    """Base class. Subclasses implement ``__call__``; ``space`` is ``"motor"`` or ``"sensor"``."""

    space: str = "motor"

    def __call__(self, t: int, last_y: Tensor, x: Tensor, last_x: Tensor | None = None) -> Tensor | None:
        raise NotImplementedError

    def k_at(self, t: int) -> int | None:
        """The cross-motor shift k in force at step t (None if the teacher has none)."""
        return None

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        return None


class MotorSignalTeacher(Teacher):
    """A given motor signal ``y^G_t`` (e.g. the same sine for both wheels).

    Args:
        signal: a callable ``t -> values`` (``[m]`` or ``[B, m]``), or None to build a sine
            ``amplitude · sin(2π frequency · t · dt + phase)``.
        n_motors: m (required for the sine).
        amplitude, frequency (Hz), phase (rad, a float or one per motor), dt (s per step): the sine.
    """

    def __init__(
        self,
        signal: Callable[[int], Tensor | np.ndarray | Sequence[float]] | None = None,
        *,
        n_motors: int | None = None,
        amplitude: float = 0.8,
        frequency: float = 0.5,
        phase: float | Sequence[float] = 0.0,
        dt: float = 0.01,
    ) -> None:
        amplitude = finite("amplitude", amplitude)
        frequency = non_negative("frequency", frequency)
        dt = check_float("dt", dt, 0.0, low_open=True)
        if signal is not None and not callable(signal):
            raise ArgumentError("signal", "a callable t -> values, or None (the sine)", signal)
        if signal is None:
            if n_motors is None:
                raise ArgumentError("n_motors", "an integer >= 1 (required for the sine)", n_motors)
            m = positive_int("n_motors", n_motors)
            phases = [phase] if is_number(phase) else phase
            ok = check_items("phase", phases, is_number, f"a finite number or {m} of them (rad)")
            if len(ok) not in (1, m):
                raise ArgumentError("phase", f"a finite number or {m} of them (rad)", phase)
            ph = np.broadcast_to(np.asarray(ok, dtype=np.float64), (m,)).copy()

            def signal(t: int) -> np.ndarray:
                return amplitude * np.sin(2 * math.pi * frequency * t * dt + ph)

        self.signal = signal

    def __call__(self, t, last_y, x, last_x=None):
        s = torch.as_tensor(np.asarray(self.signal(t), dtype=np.float64), dtype=last_y.dtype)
        return s.to(last_y.device).expand_as(last_y)


def cross_motor_permutation(n_motors: int, k: int) -> list[int]:
    """``π(i) = (i + k + ⌊m/2⌋) mod m`` (paper Eqs. 12–13): motor i is taught by motor π(i)."""
    positive_int("n_motors", n_motors)
    check_k("k", k)
    return [(i + k + n_motors // 2) % n_motors for i in range(n_motors)]


def coupled_motors(n_motors: int, connections: int) -> list[int]:
    """The l of m motors, equally spaced, that get a cross-motor source (Fig. 6a)."""
    check_int("connections", connections, 0, n_motors)
    return sorted({(j * n_motors) // connections for j in range(connections)}) if connections else []


class CrossMotorTeacher(Teacher):
    """Cross-motor coupling (paper section 4, Eqs. 11–13), with the reference's timing.

    At step t the target is ``y^G_i = mean_{j ∈ src(i)} y_j(t−1)`` where that mean's magnitude
    is at least ``threshold``, else ``y_i(t−1)`` (its own last value). The next learning step thus
    compares ``y_i(t)`` with ``y_{π(i)}(t−1)``: a one-step delay.

    Args:
        n_motors: m.
        k: the shift of ``π(i) = (i + k + ⌊m/2⌋) mod m``, one of −1, 0, 1 (ignored with ``perm``).
        perm: explicit sources: ``perm[i]`` is the source of motor i (an int) or a list of sources
            (their mean teaches motor i).
        connections: l, only l of the m motors (equally spaced) have a source; the others teach
            themselves. None: all m.
        switch_every: switch k every this many control steps through ``k_sequence`` (Fig. 5);
            None: k is fixed.
        k_sequence: the values k takes in turn when switching.
        threshold: θ (the reference uses 0.4; the two-wheeled runs 0).
    """

    def __init__(
        self,
        n_motors: int,
        k: int = 1,
        *,
        perm: Sequence[int | Sequence[int]] | None = None,
        connections: int | None = None,
        switch_every: int | None = None,
        k_sequence: Sequence[int] = (0, 1),
        threshold: float = 0.4,
    ) -> None:
        self.n_motors = positive_int("n_motors", n_motors)
        self.threshold = check_threshold(threshold)
        self.connections = n_motors if connections is None else connections
        self._coupled = coupled_motors(n_motors, self.connections)
        if switch_every is not None:
            positive_int("switch_every", switch_every)
        self.k = k if perm is not None else check_k("k", k)
        self.switch_every = switch_every
        self.k_sequence = tuple(check_items("k_sequence", k_sequence, lambda kk: is_integer(kk) and kk in K_VALUES,
                                            f"a non-empty list of {', '.join(map(str, K_VALUES))}"))
        self.perm = None
        if perm is not None:
            allowed = f"{n_motors} entries, each a motor index in [0, {n_motors}) or a non-empty list of them"
            entries = check_items("perm", perm, lambda p: True, allowed)
            self.perm = [[p] if is_integer(p) else p for p in entries]
            if len(self.perm) != n_motors or not all(
                isinstance(s, Sequence) and s and all(is_integer(j) and 0 <= j < n_motors for j in s)
                for s in self.perm
            ):
                raise ArgumentError("perm", allowed, perm)
            self.perm = [[int(j) for j in s] for s in self.perm]
        self._cache: dict[int, tuple[Tensor, Tensor, bool]] = {}
        self._np_index: dict[int, np.ndarray] = {}  # single-source index arrays by k
        self._set: list[tuple[int, int, bool]] = []
        """The live changes of k (:meth:`set_k`), oldest first: (from step, k, switching on)."""

    def k_at(self, t: int) -> int | None:
        return None if self.perm is not None else self._k(t)

    def _k(self, t: int) -> int:
        """k(t) of the permutation (for a teacher without an explicit ``perm``)."""
        if self._set:
            for at, k, switching in reversed(self._set):
                if at <= t:
                    if not switching:
                        return k
                    seq, every = self.k_sequence, self.switch_every or 1
                    return seq[(seq.index(k) + (t - at) // every) % len(seq)]
        if self.switch_every is None:
            return self.k
        return self.k_sequence[(t // self.switch_every) % len(self.k_sequence)]

    def set_k(self, k: int, t: int) -> None:
        """k from control step ``t`` on (a live change; :meth:`k_at` gives the old k before t).

        A switching teacher (``switch_every`` set) goes on switching from ``t``, every
        ``switch_every`` steps through ``k_sequence`` from k's place there; a k that is not in
        ``k_sequence`` is then held. ``t`` is the step the next call of the teacher gets (the
        agent's step count); changes come in order of ``t``.
        """
        if self.perm is not None:
            raise ArgumentError("k", "unset: this teacher has an explicit perm (no shift k)", k)
        k = check_k("k", k)
        t = check_int("t", t, self._set[-1][0] if self._set else 0)
        self._set.append((t, k, self.switch_every is not None and k in self.k_sequence))

    def switch(self, t: int) -> int:
        """The next k of ``k_sequence`` after the k in force at step ``t``, from ``t`` on
        (:meth:`set_k`); its first entry if that k is not in the sequence. Returns the new k."""
        now, seq = self._k(t), self.k_sequence
        k = seq[(seq.index(now) + 1) % len(seq)] if now in seq else seq[0]
        self.set_k(k, t)
        return k

    def sources(self, t: int = 0) -> list[list[int]]:
        """``src(i)`` for every motor at step t (a motor without a source lists itself)."""
        if self.perm is not None:
            full = self.perm
        else:
            full = [[j] for j in cross_motor_permutation(self.n_motors, self._k(t))]
        coupled = set(self._coupled)
        return [full[i] if i in coupled else [i] for i in range(self.n_motors)]

    def _mixing(self, t: int, like: Tensor) -> tuple[Tensor, bool]:
        key = -99 if self.perm is not None else self._k(t)
        hit = self._cache.get(key)
        if hit is None or hit[0].dtype != like.dtype or hit[0].device != like.device:
            srcs = self.sources(t)
            W = torch.zeros(self.n_motors, self.n_motors, dtype=like.dtype, device=like.device)
            single = all(len(s) == 1 for s in srcs)
            for i, s in enumerate(srcs):
                for j in s:
                    W[i, j] = 1.0 / len(s)
            index = torch.tensor([s[0] for s in srcs], device=like.device)
            hit = (W, index, single)
            self._cache[key] = hit
        W, index, single = hit
        return (index if single else W), single

    def __call__(self, t, last_y, x, last_x=None):
        mix, single = self._mixing(t, last_y)
        mean = last_y[..., mix] if single else last_y @ mix.T
        return torch.where(mean.abs() >= self.threshold, mean, last_y)

    def numpy_target(self, t: int, last_y: np.ndarray) -> np.ndarray:
        """The target of :meth:`__call__` for a numpy ``last_y`` ``[B, m]`` (the same values;
        the teacher needs neither x nor last_x)."""
        key = -99 if self.perm is not None else self._k(t)
        index = self._np_index.get(key)
        if index is None:
            mix, single = self._mixing(t, torch.from_numpy(last_y[:1, :1]))
            if not single:  # a mean over several sources: the torch path
                return self(t, torch.from_numpy(last_y), None).numpy()
            index = self._np_index[key] = mix.numpy()
        mean = last_y[..., index]
        return np.where(np.abs(mean) >= self.threshold, mean, last_y)


class PairwiseTeacher(CrossMotorTeacher):
    """Pairwise symmetry (paper Eq. 11) for two motors: each is taught by the other (θ = 0)."""

    def __init__(self, threshold: float = 0.0) -> None:
        super().__init__(2, perm=[1, 0], threshold=threshold)


class SensorTeacher(Teacher):
    """A target in sensor space ``x^G`` (mapped by the agent as ``pinv(A)(x^G − b)``).

    Args:
        target: the sensor target (``[n]`` or ``[B, n]``), or a callable ``t -> target``; None:
            zeros (needs ``n_sensors``).
        n_sensors: n, if known: a given target must have n values per robot.
    """

    space = "sensor"

    def __init__(
        self,
        target: Tensor | Sequence[float] | Callable[[int], Tensor] | None = None,
        *,
        n_sensors: int | None = None,
    ) -> None:
        if n_sensors is not None:
            positive_int("n_sensors", n_sensors)
        if target is None:
            if n_sensors is None:
                raise ArgumentError("target", "a sensor target, or None with n_sensors given", target)
            target = [0.0] * n_sensors
        if not callable(target):
            values = np.asarray(target.detach().cpu() if isinstance(target, Tensor) else target, dtype=object)
            allowed = f"finite numbers, {n_sensors or 'n'} per robot ([n] or [B, n]), or a callable t -> target"
            flat = values.reshape(-1).tolist()
            if values.ndim not in (1, 2) or not flat or not all(is_number(v) for v in flat) or (
                n_sensors is not None and values.shape[-1] != n_sensors
            ):
                raise ArgumentError("target", allowed, target)
        self.target = target

    def __call__(self, t, last_y, x, last_x=None):
        tgt = self.target(t) if callable(self.target) else self.target
        return torch.as_tensor(np.asarray(tgt, dtype=np.float64), dtype=x.dtype).to(x.device).expand_as(x)


class CrossSensorTeacher(Teacher):
    """Cross-sensor teaching (paper, Discussion): the permutation applied to sensors.

    The target is ``x^G_i = x_{π(i)}(t−1)`` where ``|x_{π(i)}(t−1)| ≥ threshold``, else
    ``x_i(t−1)``; the agent maps it into motor space as sensor teaching.

    Args:
        perm: ``perm[i]`` is the source sensor of sensor i; None: the cross-motor permutation
            ``π(i) = (i + k + ⌊n/2⌋) mod n`` (needs ``n_sensors``).
        threshold: θ, in [0, 1).
        k: the shift of that permutation (only with ``perm`` None).
        n_sensors: n, if known: a given ``perm`` must have n entries.
    """

    space = "sensor"

    def __init__(
        self,
        perm: Sequence[int] | None = None,
        threshold: float = 0.0,
        *,
        k: int = 1,
        n_sensors: int | None = None,
    ) -> None:
        if n_sensors is not None:
            positive_int("n_sensors", n_sensors)
        if perm is None:
            if n_sensors is None:
                raise ArgumentError("perm", "a list of sensor indices, or None with n_sensors given", perm)
            perm = cross_motor_permutation(n_sensors, k)
        n = n_sensors if n_sensors is not None else len(perm) if isinstance(perm, Sequence) else 0
        self.perm = _indices("perm", perm, n, "sensor")
        if len(self.perm) != n:
            raise ArgumentError("perm", f"a list of {n} sensor indices in [0, {n})", perm)
        self.threshold = check_threshold(threshold)

    @classmethod
    def from_demonstration(cls, sensors: Tensor | np.ndarray, lag: int = 1, threshold: float = 0.0):
        """Derive π from demonstrated sensor correlations.

        For each sensor i, π(i) is the other sensor j whose value ``lag`` steps earlier correlates
        most with ``x_i`` (``argmax_j corr(x_i(t), x_j(t − lag))``): the coupling the
        demonstration showed, as a teacher.

        Args:
            sensors: ``[T, n]`` demonstrated sensor values.
            lag: the delay in control steps (≥ 1).
            threshold: θ of the teacher.
        """
        X = np.asarray(sensors, dtype=np.float64)
        if X.ndim != 2 or X.shape[0] <= lag + 1:
            raise ValueError(f"sensors must have shape [T, n] with T > lag + 1, got {X.shape}")
        positive_int("lag", lag)
        now, before = X[lag:], X[:-lag]
        now = (now - now.mean(0)) / (now.std(0) + 1e-12)
        before = (before - before.mean(0)) / (before.std(0) + 1e-12)
        corr = now.T @ before / len(now)  # corr[i, j] = corr(x_i(t), x_j(t - lag))
        n = X.shape[1]
        if n > 1:
            np.fill_diagonal(corr, -np.inf)
        return cls([int(np.argmax(corr[i])) for i in range(n)], threshold=threshold)

    def __call__(self, t, last_y, x, last_x=None):
        if last_x is None:
            return None
        src = last_x[..., self.perm]
        return torch.where(src.abs() >= self.threshold, src, last_x)
