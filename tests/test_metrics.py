"""Performance measures on hand-built runs: Eq. 24 error, its statistics, torque use; and
their compiled twin (dlcc.simulation.kernel.compiled_metrics, which runs on the kernel engines
measure with) against compute_metrics, bit for bit, on random and on simulated runs."""

from __future__ import annotations

import dataclasses
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dlcc.control.motors import MotorLimits
from dlcc.simulation import metrics
from dlcc.simulation.kernel import compiled_metrics
from dlcc.simulation.metrics import cartesian_error, compute_metrics, position_limit_excess
from dlcc.simulation.runner import prepare, run
from dlcc.simulation.scenario import PlantSpec, bundled_scenarios, load_scenario

US = np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
WS = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
LIMITS = MotorLimits(stall_torque=US, slope=US / WS)

positions = arrays(np.float64, (7, 3), elements=st.floats(-2.0, 2.0, allow_nan=False))


def test_cartesian_error_is_eq24():
    actual = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 2.0], [0.5, -0.5, 0.0], [3.0, 4.0, 0.0]])
    desired = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.0, 0.0, 12.0]])
    np.testing.assert_allclose(cartesian_error(actual, desired), [0.0, 3.0, 1.0, 13.0],
                               rtol=1e-15)


@settings(deadline=None, max_examples=25)
@given(p=positions, p_d=positions)
def test_cartesian_error_is_a_distance(p, p_d):
    e = cartesian_error(p, p_d)
    np.testing.assert_allclose(e, np.sqrt(((p_d - p) ** 2).sum(axis=1)), rtol=1e-12,
                               atol=1e-15)
    np.testing.assert_array_equal(e, cartesian_error(p_d, p))  # symmetric
    assert np.all(e >= 0)


def constructed_run(tau: np.ndarray | None = None, qd: np.ndarray | None = None,
                    measure=compute_metrics):
    """Ten samples 0.1 s apart; the tool misses its target by 0, 1, ..., along -x, then 2;
    measured by `measure` (compute_metrics' arguments)."""
    t = np.arange(10) * 0.1
    e = np.array([0.0, 1.0, 2.0, 3.0, 7.0, 3.0, 2.0, 1.0, 0.5, 2.0]) * 1e-3
    desired = np.tile([0.5, 0.2, 0.3], (10, 1))
    tool = desired - np.outer(e, [1.0, 0.0, 0.0])
    q_d = np.zeros((10, 6))
    q = q_d.copy()
    q[:, 2] = np.linspace(0.0, -0.9, 10)  # joint-error history of joint 3
    q[9, 2] = 0.05
    qd = np.zeros((10, 6)) if qd is None else qd
    tau = np.zeros((10, 6)) if tau is None else tau
    return e, measure(t, q, q_d, qd, tau, tool, desired, LIMITS)


def test_error_statistics():
    e, m = constructed_run()
    assert m.max_error_m == pytest.approx(7e-3, rel=1e-12)
    assert m.max_error_time_s == pytest.approx(0.4, rel=1e-12)
    assert m.final_error_m == pytest.approx(2e-3, rel=1e-12)
    assert m.rms_error_m == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    assert m.rms_error_m == pytest.approx(np.sqrt(81.25e-6 / 10), rel=1e-12)  # sum e^2 = 81.25
    assert m.max_joint_error_rad == pytest.approx([0, 0, 0.8, 0, 0, 0])
    assert m.final_joint_error_rad == pytest.approx([0, 0, 0.05, 0, 0, 0])


def test_no_torque_no_saturation():
    _, m = constructed_run()
    assert not m.saturated and m.saturated_time_s == 0.0 and m.saturated_joints == []
    assert m.max_torque_ratio == 0.0
    assert m.max_command_step_nm == [0.0] * 6


def test_torque_use_and_saturated_time():
    tau = np.zeros((10, 6))
    qd = np.zeros((10, 6))
    tau[:, 0] = 5.0  # half of Us1 at rest
    tau[2, 1] = 25.0  # beyond Us2 = 20 at rest: ratio 1.25
    tau[3, 1] = -21.0  # beyond -Us2
    qd[5, 3] = 2.0  # joint 4 at half its no-load speed: U_max = 40 - 10 * 2 = 20
    tau[5, 3] = 30.0  # beyond: ratio 1.5
    tau[5, 4] = 55.0  # joint 5 beyond in the same sample: counts once in the time
    tau[7, 5] = 60.0  # exactly at the bound: not beyond
    _, m = constructed_run(tau, qd)
    assert m.saturated
    assert m.saturated_time_s == pytest.approx(3 * 0.1)  # samples 2, 3 and 5, times dt
    assert m.saturated_joints == [2, 4, 5]
    assert m.max_torque_ratio == pytest.approx(1.5)
    assert m.max_torque_ratio_joint == 4
    assert m.max_torque_ratio_time_s == pytest.approx(0.5)
    assert m.max_torque_ratio_per_joint == pytest.approx([0.5, 1.25, 0.0, 1.5, 1.1, 1.0])
    # Largest sample-to-sample change of the command, per joint.
    assert m.max_command_step_nm == pytest.approx([0.0, 46.0, 0.0, 30.0, 55.0, 60.0])


def test_as_dict_round_trip():
    _, m = constructed_run()
    d = m.as_dict()
    assert d["max_error_m"] == m.max_error_m and d["saturated"] is False
    assert set(d) >= {"max_error_m", "max_error_time_s", "final_error_m", "rms_error_m",
                      "max_torque_ratio", "saturated", "saturated_time_s"}


def test_position_limit_excess_on_a_built_run():
    q_min, q_max = -np.ones(6), np.ones(6)
    t = np.arange(10) * 0.1
    q = np.zeros((10, 6))
    q[3, 1] = 1.25  # joint 2 0.25 rad beyond its upper limit at 0.3 s
    q[6, 4] = -1.5  # joint 5 0.5 rad beyond its lower limit at 0.6 s: the largest
    q[7, 4] = -1.0  # exactly on the limit: not beyond
    np.testing.assert_allclose(position_limit_excess(q, q_min, q_max)[[3, 6, 7]],
                               [[0, 0.25, 0, 0, 0, 0], [0, 0, 0, 0, 0.5, 0], [0] * 6])
    zeros, tool = np.zeros((10, 6)), np.zeros((10, 3))
    m = compute_metrics(t, q, q, zeros, zeros, tool, tool, LIMITS, (q_min, q_max))
    assert m.left_position_limits
    assert m.position_limit_excess_rad == pytest.approx([0, 0.25, 0, 0, 0.5, 0])
    assert m.position_limit_joint == 5 and m.position_limit_time_s == pytest.approx(0.6)
    inside = compute_metrics(t, 0.5 * q_max + zeros, zeros, zeros, zeros, tool, tool, LIMITS,
                             (q_min, q_max))
    assert not inside.left_position_limits and inside.position_limit_joint is None
    assert inside.position_limit_excess_rad == [0.0] * 6
    unchecked = compute_metrics(t, q, q, zeros, zeros, tool, tool, LIMITS)
    assert unchecked.position_limit_excess_rad is None and not unchecked.left_position_limits


def straightforward_metrics(t, q, q_d, qd, tau_command, tool, tool_desired, limits,
                            position_limits=None) -> dict:
    """compute_metrics as first written, on the (N, dof) arrays as they come: the fast
    version must give the same numbers, bit for bit."""
    error = cartesian_error(tool, tool_desired)
    worst = int(np.argmax(error))
    joint_error = np.abs(q - q_d)
    ratio = limits.usage(tau_command, qd)
    sample, joint = divmod(int(np.argmax(ratio)), ratio.shape[1])
    beyond = ratio > 1.0
    dt = float(t[1] - t[0])
    record = {
        "max_error_m": float(error[worst]), "max_error_time_s": float(t[worst]),
        "final_error_m": float(error[-1]), "rms_error_m": float(np.sqrt(np.mean(error**2))),
        "max_joint_error_rad": joint_error.max(axis=0).tolist(),
        "final_joint_error_rad": joint_error[-1].tolist(),
        "max_torque_ratio": float(ratio[sample, joint]),
        "max_torque_ratio_per_joint": ratio.max(axis=0).tolist(),
        "max_torque_ratio_joint": joint + 1, "max_torque_ratio_time_s": float(t[sample]),
        "saturated": bool(beyond.any()),
        "saturated_time_s": float(beyond.any(axis=1).sum() * dt),
        "saturated_joints": (np.flatnonzero(beyond.any(axis=0)) + 1).tolist(),
        "max_command_step_nm": np.abs(np.diff(tau_command, axis=0)).max(axis=0).tolist(),
        "position_limit_excess_rad": None, "position_limit_joint": None,
        "position_limit_time_s": None}
    if position_limits is not None:
        excess = np.maximum(np.maximum(q - position_limits[1], position_limits[0] - q), 0.0)
        s, j = divmod(int(np.argmax(excess)), q.shape[1])
        left = bool(excess[s, j] > 0.0)
        record.update(position_limit_excess_rad=excess.max(axis=0).tolist(),
                      position_limit_joint=j + 1 if left else None,
                      position_limit_time_s=float(t[s]) if left else None)
    return record


def assert_same_bits(fast, expected: dict) -> None:
    """Every field equal, NaN where NaN, zeros of the same sign, and of the same Python type
    (JSON sees it)."""
    got = fast.as_dict()
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        assert type(got[key]) is type(value), key
        found, wanted = (np.asarray(v, dtype=float) for v in (got[key], value))
        np.testing.assert_array_equal(found, wanted, err_msg=key)
        np.testing.assert_array_equal(np.signbit(found) & ~np.isnan(found),
                                      np.signbit(wanted) & ~np.isnan(wanted), err_msg=key)
        if isinstance(value, list):
            assert all(type(a) is type(b) for a, b in zip(got[key], value, strict=True)), key


@pytest.mark.parametrize("name", ["paper-ptp", "twolink-ptp"])
def test_metrics_of_a_simulated_run_are_the_straightforward_ones(name):
    """run() measures on the compiled twin (the kernel ran the loop): still the
    straightforward numbers."""
    prepared = prepare(name)
    for payload in (0.0, 2.0, 20.0):  # 20 kg: saturated, and far beyond the error bound
        r = run(prepared, payload_kg=payload)
        assert_same_bits(r.metrics, straightforward_metrics(
            r.t, r.q, r.q_d, r.qd, r.tau_command, r.tool_position, r.tool_position_desired,
            prepared.limits, prepared.position_limits))


levels = st.sampled_from([0.0, 1.0, -1.0, 10.0, 20.0, -20.0, 25.0, 60.0, 1e300, np.inf,
                          -np.inf, np.nan])
columns = arrays(np.float64, (12, 6), elements=st.one_of(levels, st.floats(-80.0, 80.0)))


@settings(deadline=None, max_examples=200)
@given(tau=columns, qd=arrays(np.float64, (12, 6), elements=st.one_of(
    st.sampled_from([0.0, 1.0, 7.0, -7.0, np.nan]), st.floats(-10.0, 10.0))),
    q=arrays(np.float64, (12, 6), elements=st.one_of(
        st.sampled_from([0.0, 1.0, -1.0, 1.5, -1.5, np.nan]), st.floats(-2.0, 2.0))))
@pytest.mark.slow
def test_metrics_with_ties_infinities_and_nans_are_the_straightforward_ones(tau, qd, q):
    """Ties decide which sample and joint are named: the first in time, then in joint order;
    a NaN anywhere is the largest, as np.argmax has it."""
    t = np.arange(12) * 0.1
    tool = np.linspace(0.0, 1.0, 36).reshape(12, 3)
    q_d = np.zeros((12, 6))
    limits = (-np.ones(6), np.ones(6))
    with np.errstate(invalid="ignore"):
        expected = straightforward_metrics(t, q, q_d, qd, tau, tool, tool[::-1], LIMITS, limits)
        for block in (1, 5, 12):  # blocks of one sample, blocks and a rest, one block
            with mock.patch.object(metrics, "BLOCK_SAMPLES", block):
                fast = compute_metrics(t, q, q_d, qd, tau, tool, tool[::-1], LIMITS, limits)
            assert_same_bits(fast, expected)


@pytest.mark.parametrize("block", [1, 7, 1024])
def test_metrics_block_by_block_are_those_of_the_whole_run(block):
    """The measures work in blocks of samples: maxima, their first sample and joint, counts
    and command steps across block edges are those of the whole run, bit for bit."""
    prepared = prepare("twolink-ptp")
    r = run(prepared, payload_kg=20.0)  # saturated: ties at the bound, steps at its edges
    q_d = r.q_d.copy()
    with mock.patch.object(metrics, "BLOCK_SAMPLES", block):
        fast = compute_metrics(r.t, r.q, q_d, r.qd, r.tau_command, r.tool_position,
                               r.tool_position_desired, prepared.limits,
                               prepared.position_limits)
    assert_same_bits(fast, straightforward_metrics(
        r.t, r.q, r.q_d, r.qd, r.tau_command, r.tool_position, r.tool_position_desired,
        prepared.limits, prepared.position_limits))
    np.testing.assert_array_equal(q_d, r.q_d)


def test_metrics_of_one_sample_leave_their_inputs_alone():
    """A run that stops at its first sample: (1, dof) arrays, whose transposes are views."""
    q, q_d = np.full((1, 6), 0.25), np.full((1, 6), 0.5)
    zeros, tool = np.zeros((1, 6)), np.zeros((1, 3))
    m = compute_metrics(np.zeros(1), q, q_d, zeros, zeros, tool, tool, LIMITS)
    assert m.max_joint_error_rad == [0.25] * 6
    assert q_d.tolist() == [[0.5] * 6] and q.tolist() == [[0.25] * 6]


# --- the compiled twin ---------------------------------------------------------------------

def twin_arguments(result, prepared) -> tuple:
    """compute_metrics' arguments for a simulated run."""
    return (result.t, result.q, result.q_d, result.qd, result.tau_command,
            result.tool_position, result.tool_position_desired, prepared.limits,
            prepared.position_limits)


# Values that tie (0, +-1, the stall torques), sit on a bound (+-20 at rest on joint 2), are
# signed zeros, overflow (1e300 squared), or are infinite or NaN; and ordinary ones.
rough = st.one_of(st.sampled_from([0.0, -0.0, 1.0, -1.0, 1.5, 20.0, -20.0, 60.0, 1e300,
                                   np.inf, -np.inf, np.nan]), st.floats(-80.0, 80.0))


@st.composite
def random_runs(draw) -> tuple:
    """compute_metrics' arguments: 1-14 samples of 1-7 joints, rough values everywhere (the
    time grid included), motor limits with zero, infinite and NaN entries, position limits
    or none."""
    n, dof = draw(st.integers(1, 14)), draw(st.integers(1, 7))
    matrix = arrays(np.float64, (n, dof), elements=rough)
    tool = arrays(np.float64, (n, 3), elements=st.one_of(
        st.sampled_from([0.0, -0.0, 0.5, -0.5, 1e300, np.inf, np.nan]), st.floats(-2.0, 2.0)))
    t = draw(st.one_of(st.just(np.arange(n) * 0.1), arrays(np.float64, n, elements=rough)))
    motor = arrays(np.float64, dof, elements=st.one_of(
        st.sampled_from([0.0, 10.0, 20.0, np.inf, np.nan]), st.floats(0.0, 100.0)))
    limits = MotorLimits(stall_torque=draw(motor), slope=draw(motor))
    position = draw(st.none() | st.tuples(
        arrays(np.float64, dof, elements=st.sampled_from([-1.0, -1.5, 0.0, -np.inf, np.nan])),
        arrays(np.float64, dof, elements=st.sampled_from([1.0, 1.5, 0.0, -0.0, np.inf]))))
    return (t, draw(matrix), draw(matrix), draw(matrix), draw(matrix), draw(tool), draw(tool),
            limits, position)


@settings(deadline=None, max_examples=300)
@given(arguments=random_runs())
def test_compiled_metrics_are_the_twins_on_random_runs(arguments):
    """Ties in time and across joints name the first sample, then joint; a NaN anywhere wins
    (np.argmax); a NaN use is not beyond the bound; the RMS sums in numpy's pairwise order:
    every field the Python twin's, bit for bit and type for type."""
    with np.errstate(all="ignore"):
        expected = compute_metrics(*arguments).as_dict()
    assert_same_bits(compiled_metrics(*arguments), expected)


@pytest.mark.parametrize("samples", [1, 2, 7, 8, 9, 127, 128, 129, 4501, 20000])
def test_compiled_rms_is_numpy_mean_to_the_bit(samples):
    """Errors spanning twelve orders of magnitude: the compiled sum of e^2 follows numpy's
    pairwise order (blocks of 128 on eight accumulators), so sqrt(mean) is np.mean's."""
    rng = np.random.default_rng(samples)
    tool = rng.standard_normal((samples, 3)) * 10.0 ** rng.integers(-6, 6, (samples, 1))
    zeros = np.zeros((samples, 2))
    m = compiled_metrics(np.arange(samples) * 1e-3, zeros, zeros, zeros, zeros, tool,
                         np.zeros((samples, 3)), MotorLimits(np.ones(2), np.ones(2)))
    assert m.rms_error_m == float(np.sqrt(np.mean(cartesian_error(tool, 0.0 * tool) ** 2)))


def test_compiled_metrics_refuse_arrays_of_other_shapes():
    """One line naming the array and the shape it needs; no samples: refused, as numpy's
    argmax of nothing is."""
    t, q, tool = np.arange(5) * 0.1, np.zeros((5, 2)), np.zeros((5, 3))
    limits = MotorLimits(np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match=r"q_d: expected shape \(5, 2\), got \(4, 2\)"):
        compiled_metrics(t, q, q[:4], q, q, tool, tool, limits)
    with pytest.raises(ValueError, match="tool_desired: expected shape"):
        compiled_metrics(t, q, q, q, q, tool, tool[:, :2], limits)
    with pytest.raises(ValueError, match="broadcast"):  # a limit per joint
        compiled_metrics(t, q, q, q, q, tool, tool, limits, (np.zeros(2), np.zeros(3)))
    with pytest.raises(ValueError, match="at least one sample"):
        compiled_metrics(t[:0], q[:0], q[:0], q[:0], q[:0], tool[:0], tool[:0], limits)


def test_compiled_metrics_leave_their_inputs_alone_and_read_any_layout():
    """Reversed and strided views and float32 arrays are read as numpy reads them."""
    rng = np.random.default_rng(3)
    t = np.arange(40) * 0.1
    q, q_d, qd, tau = (rng.standard_normal((40, 12))[:, ::2] for _ in range(4))
    tool = rng.standard_normal((40, 3))
    keep = [a.copy() for a in (q, q_d, qd, tau, tool)]
    limits = MotorLimits(US, US / WS)
    arguments = (t, q, q_d[::-1], qd.astype(np.float32), tau, tool, tool[::-1], limits,
                 (-0.5 * np.ones(6), 0.5 * np.ones(6)))
    assert_same_bits(compiled_metrics(*arguments), compute_metrics(*arguments).as_dict())
    for before, after in zip(keep, (q, q_d, qd, tau, tool), strict=True):
        np.testing.assert_array_equal(before, after)


def test_a_kernel_built_before_the_compiled_metrics_measures_with_the_twin(monkeypatch):
    """Sources newer than the built module (no `metrics` in it): the Python twin's Metrics,
    not an AttributeError in every run."""
    from types import SimpleNamespace

    from dlcc.simulation import kernel

    _, expected = constructed_run()
    monkeypatch.setattr(kernel, "load_kernel", lambda: SimpleNamespace(run=None))
    assert constructed_run(measure=compiled_metrics)[1] == expected


def table_scenario(tmp_path):
    """A two-link joint-table scenario (a table file beside it)."""
    t = np.linspace(0.0, 2.0, 401)
    q = 0.4 * (1.0 - np.cos(np.pi * t / 2.0))
    rows = "\n".join(f"{a:.6f},{b:.9f},{-b:.9f}" for a, b in zip(t, q, strict=True))
    (tmp_path / "q.csv").write_text("t_s,q1_rad,q2_rad\n" + rows + "\n")
    path = tmp_path / "table.toml"
    path.write_text('name = "table"\nrobot = "twolink"\n[controller]\nnatural_frequency = '
                    '15.0\n[trajectory]\ntype = "table"\nfile = "q.csv"\n')
    return load_scenario(path)


@pytest.mark.parametrize("name", [*sorted(bundled_scenarios()), "joint table"])
@pytest.mark.filterwarnings("ignore:.*triangle inequality:UserWarning")
def test_compiled_metrics_of_every_bundled_scenario_are_the_twins(name, tmp_path):
    """Every bundled scenario (point-to-point, circle, hold; on dlcc's plant, which the kernel
    runs) and a joint table, at its payload and at 20 kg (saturating, missing its bound): the
    metrics run() gives (compiled) are compute_metrics' of the same arrays, bit for bit."""
    scenario = table_scenario(tmp_path) if name == "joint table" else load_scenario(name)
    prepared = prepare(dataclasses.replace(scenario, plant=PlantSpec(), integrator="rk4"))
    assert prepared.scenario.loop_engine == "auto"  # measured by the compiled twin
    for payload in (None, 20.0):
        result = run(prepared, payload_kg=payload)
        assert_same_bits(result.metrics, compute_metrics(*twin_arguments(result, prepared))
                         .as_dict())
