"""Teachers: timing, thresholds, permutations, switching, l-of-m coupling, sensor teaching."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gso_torch import (
    CrossMotorCoupling,
    CrossMotorTeacher,
    CrossSensorTeacher,
    GuidedAgent,
    MotorSignalTeacher,
    PairwiseTeacher,
    SeMoX,
    SensorTeacher,
    Sox,
)
from gso_torch.teachers import coupled_motors, cross_motor_permutation


@pytest.mark.parametrize("m", [4, 5, 13, 14])
@pytest.mark.parametrize("k", [-1, 0, 1])
def test_permutation_formula_and_bijective(m, k):
    perm = cross_motor_permutation(m, k)
    assert perm == [(i + k + m // 2) % m for i in range(m)]
    assert sorted(perm) == list(range(m))


def test_odd_m_k0_and_k1_are_mirror_images():
    # For odd m the sources of k = 0 and k = 1 sit symmetrically about the opposite plate.
    m = 13
    p0, p1 = cross_motor_permutation(m, 0), cross_motor_permutation(m, 1)
    for i in range(m):
        assert (p0[i] - i) % m == m // 2 and (p1[i] - i) % m == m // 2 + 1
        assert (p0[i] - i) % m + (p1[i] - i) % m == m


def test_threshold_and_one_step_delay():
    t = CrossMotorTeacher(4, perm=[1, 2, 3, 0], threshold=0.4)
    last = torch.tensor([[0.1, 0.5, -0.45, 0.3]], dtype=torch.float64)
    target = t(0, last, torch.zeros(1, 4))
    # motor i gets last[perm[i]] if |last[perm[i]]| >= 0.4 else its own last value
    np.testing.assert_allclose(target.numpy(), [[0.5, -0.45, -0.45, 0.3]])


def test_guided_agent_timing_compares_y_t_with_source_at_t_minus_1():
    ctrl = Sox(3, 3, teaching=True, gamma=0.0)  # γ = 0: targets stay pending, readable
    agent = CrossMotorCoupling(ctrl, perm=[1, 2, 0], threshold=0.0)
    ys = []
    for i in range(5):
        ys.append(agent.step(torch.tensor([0.1 * i, -0.2, 0.3 * i], dtype=torch.float64)))
        # after call t the target is built from y_{t-1} (read before the step)
        prev = ys[-2] if len(ys) > 1 else torch.zeros(3, dtype=torch.float64)
        np.testing.assert_allclose(ctrl.teach_target[0].numpy(), prev[[1, 2, 0]].numpy())


def test_connections_equally_spaced_and_others_teach_themselves():
    assert coupled_motors(13, 0) == []
    assert coupled_motors(13, 13) == list(range(13))
    sel = coupled_motors(12, 4)
    assert sel == [0, 3, 6, 9]
    t = CrossMotorTeacher(12, k=1, connections=4, threshold=0.0)
    srcs = t.sources()
    perm = cross_motor_permutation(12, 1)
    for i in range(12):
        assert srcs[i] == ([perm[i]] if i in sel else [i])
    with pytest.raises(ValueError, match="connections"):
        CrossMotorTeacher(12, connections=13)


def test_k_switching_schedule():
    t = CrossMotorTeacher(13, k=1, switch_every=100, k_sequence=(0, 1))
    assert [t.k_at(s) for s in (0, 99, 100, 199, 200, 350)] == [0, 0, 1, 1, 0, 1]
    last = torch.linspace(-1, 1, 13, dtype=torch.float64)[None]
    a = t(0, last, None)
    b = t(100, last, None)
    assert not torch.equal(a, b)
    np.testing.assert_allclose(a[0].numpy(), torch.where(last[0, cross_motor_permutation(13, 0)].abs() >= 0.4,
                                                         last[0, cross_motor_permutation(13, 0)], last[0]).numpy())


def test_pairwise_and_mean_of_sources():
    p = PairwiseTeacher()
    out = p(0, torch.tensor([[0.2, -0.7]], dtype=torch.float64), None)
    np.testing.assert_allclose(out.numpy(), [[-0.7, 0.2]])
    t = CrossMotorTeacher(3, perm=[[1, 2], [0], [0, 1]], threshold=0.0)
    out = t(0, torch.tensor([[0.2, 0.4, 0.6]], dtype=torch.float64), None)
    np.testing.assert_allclose(out.numpy(), [[0.5, 0.2, 0.3]])


def test_motor_signal_teacher_sine_and_clip_in_agent():
    s = MotorSignalTeacher(n_motors=2, amplitude=2.0, frequency=1.0, dt=0.25)
    out = s(1, torch.zeros(1, 2, dtype=torch.float64), None)
    np.testing.assert_allclose(out.numpy(), [[2.0, 2.0]], atol=1e-12)
    ctrl = Sox(2, 2, teaching=True, gamma=0.0)
    GuidedAgent(ctrl, s).step(torch.zeros(2, dtype=torch.float64))  # t = 0: sin(0) = 0
    ctrl.set_motor_teaching(out)
    np.testing.assert_allclose(ctrl.teach_target.numpy(), [[0.95, 0.95]])


def test_sensor_teacher_maps_through_pinv_A():
    ctrl = Sox(3, 3, teaching=True, gamma=0.0)
    agent = GuidedAgent(ctrl, SensorTeacher([0.1, -0.2, 0.3]))
    agent.step(torch.zeros(3, dtype=torch.float64))
    # A = I, b = 0 at the start: y^G = x^G
    np.testing.assert_allclose(ctrl.teach_target[0].numpy(), [0.1, -0.2, 0.3], atol=1e-12)


def test_cross_sensor_teacher_and_from_demonstration():
    rng = np.random.default_rng(0)
    T, n = 2000, 4
    X = np.zeros((T, n))
    X[:, 0] = rng.standard_normal(T)
    for i in range(1, n):  # sensor i follows sensor i-1 one step later
        X[1:, i] = X[:-1, i - 1] + 0.1 * rng.standard_normal(T - 1)
    t = CrossSensorTeacher.from_demonstration(X, lag=1)
    assert t.perm[1:] == [0, 1, 2]
    last = torch.tensor([[0.5, 0.1, -0.2, 0.3]], dtype=torch.float64)
    out = t(0, None, None, last)
    np.testing.assert_allclose(out[0, 1:].numpy(), [0.5, 0.1, -0.2])
    ctrl = SeMoX(4, 4)
    agent = GuidedAgent(ctrl, t)
    agent.step(torch.zeros(4, dtype=torch.float64))
    assert not bool(ctrl.teach_pending.any())  # no last sensors at the first call
    agent.step(last[0].clone())
    assert bool(ctrl.teach_pending.all())


def test_teacher_bad_input():
    with pytest.raises(ValueError, match="k must be one of"):
        CrossMotorTeacher(5, k=2)
    with pytest.raises(ValueError, match="perm"):
        CrossMotorTeacher(3, perm=[0, 1])
    with pytest.raises(ValueError, match="threshold"):
        CrossMotorTeacher(3, threshold=-1.0)
    with pytest.raises(ValueError, match="k_sequence"):
        CrossMotorTeacher(3, switch_every=10, k_sequence=(0, 3))


NAN = float("nan")


@pytest.mark.parametrize(
    ("build", "name", "allowed"),
    [
        (lambda: CrossMotorTeacher(13, k_sequence=[]), "k_sequence", "a non-empty list of -1, 0, 1"),
        (lambda: CrossMotorTeacher(13, k_sequence=[5]), "k_sequence", "a non-empty list of -1, 0, 1"),
        (lambda: CrossMotorTeacher(13, k_sequence="01"), "k_sequence", "a non-empty list of -1, 0, 1"),
        (lambda: CrossMotorTeacher(13, threshold=1.0), "threshold", "a number in [0, 1)"),
        (lambda: CrossMotorTeacher(13, threshold=NAN), "threshold", "a number in [0, 1)"),
        (lambda: CrossMotorTeacher(13, k=2), "k", "one of (-1, 0, 1)"),
        (lambda: CrossMotorTeacher(13, switch_every=0), "switch_every", "an integer >= 1"),
        (lambda: CrossMotorTeacher(13, connections=14), "connections", "in [0, 13]"),
        (lambda: CrossMotorTeacher(3, perm=[0, 1, 3]), "perm", "3 entries, each a motor index in [0, 3)"),
        (lambda: PairwiseTeacher(threshold=1.5), "threshold", "a number in [0, 1)"),
        (lambda: MotorSignalTeacher(n_motors=2, amplitude=NAN), "amplitude", "a finite number"),
        (lambda: MotorSignalTeacher(n_motors=2, frequency=-1.0), "frequency", "a finite number >= 0"),
        (lambda: MotorSignalTeacher(n_motors=2, dt=0.0), "dt", "in (0.0, inf]"),
        (lambda: MotorSignalTeacher(n_motors=2, phase=[0.0, 1.0, 2.0]), "phase", "a finite number or 2 of them"),
        (lambda: MotorSignalTeacher(), "n_motors", "an integer >= 1 (required for the sine)"),
        (lambda: SensorTeacher([0.1, NAN]), "target", "finite numbers"),
        (lambda: SensorTeacher([0.1, 0.2], n_sensors=3), "target", "finite numbers, 3 per robot"),
        (lambda: CrossSensorTeacher([]), "perm", "a non-empty list of sensor indices in [0, 0)"),
        (lambda: CrossSensorTeacher([0, 5]), "perm", "a non-empty list of sensor indices in [0, 2)"),
        (lambda: CrossSensorTeacher([1, 0], n_sensors=3), "perm", "a list of 3 sensor indices in [0, 3)"),
        (lambda: CrossSensorTeacher([1, 0], threshold=1.0), "threshold", "a number in [0, 1)"),
        (lambda: CrossSensorTeacher(k=2, n_sensors=4), "k", "one of (-1, 0, 1)"),
    ],
)
def test_teachers_refuse_every_bad_argument(build, name, allowed):
    """Each constructor checks its arguments (gso_torch._checks): NAME must be ALLOWED, got VALUE."""
    from gso_torch._checks import ArgumentError

    with pytest.raises(ArgumentError) as e:
        build()
    assert e.value.name == name and e.value.allowed.startswith(allowed), e.value
    assert str(e.value).startswith(f"{name} must ") and ", got " in str(e.value)


def test_sensor_teachers_fill_their_defaults_from_n_sensors():
    assert CrossSensorTeacher(k=1, n_sensors=4).perm == cross_motor_permutation(4, 1)
    assert SensorTeacher(n_sensors=3).target == [0.0, 0.0, 0.0]
    assert CrossMotorTeacher(13, k_sequence=(1, -1), switch_every=5).k_sequence == (1, -1)


def test_teachers_satisfy_teacher_like():
    from gso_torch.protocols import TeacherLike

    teachers = [
        MotorSignalTeacher(n_motors=2),
        CrossMotorTeacher(4, k=1),
        PairwiseTeacher(),
        SensorTeacher([0.1, 0.2]),
        CrossSensorTeacher([1, 0]),
    ]
    for teacher in teachers:
        assert isinstance(teacher, TeacherLike), type(teacher).__name__
    assert not isinstance(object(), TeacherLike)
