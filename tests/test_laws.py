"""The control laws (dlcc.control.laws) against what their theory promises.

- PD + gravity with an exact model settles at the set point with zero error; with an unknown
  load its rest error is the analytic e = -Kp_t^-1 (G - G^)(q).
- PID-FL removes the constant error an unknown load leaves under FL; its integral stops while
  a motor clips (anti-windup).
- Sliding mode keeps |s| <= phi once reached, so |e| <= phi / Lambda at rest.
- The adaptive law's mass estimate converges to the true payload under a persistently exciting
  motion, stays >= 0, and its Lyapunov function V = s^T M s / 2 + (m^ - m)^2 / (2 gamma) never
  increases in continuous time (Slotine and Li 1987).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dlcc.control.controller import pid_gains
from dlcc.control.laws import (
    EMPTY,
    LAWS,
    AdaptiveMass,
    LawContext,
    LawSettingError,
    Lqr,
    PdGravity,
    PidFeedbackLinearization,
    RiccatiSettings,
    Sdre,
    SlidingMode,
    SlidingModeSettings,
    error_dynamics,
    reference_torque,
    riccati,
    riccati_residual,
)
from dlcc.control.motors import MotorLimits
from dlcc.control.trajectory import PointToPoint
from dlcc.simulation.closedloop import Reference, RigidBodyPlant, run_adaptive, run_fixed_step
from dlcc.simulation.kernel import load_kernel, run_compiled
from dlcc.simulation.runner import prepare, run
from dlcc.simulation.scenario import ControllerSpec, PayloadShape, load_scenario
from dlcc.simulation.sensors import Sensors
from dlcc.simulation.spec import build_law, make_spec

Q_F = np.array([-0.6623, 0.0942, 0.5652, -0.5338, -1.0965, 0.3954])  # the paper's P_f
UNLIMITED = MotorLimits(stall_torque=np.full(6, 1e12), slope=np.zeros(6))
OFFSET = np.array([0.02, -0.015, 0.01, 0.02, -0.01, 0.015])  # rad


def hold(duration: float, step: float = 1e-3) -> tuple[PointToPoint, Reference]:
    trajectory = PointToPoint(Q_F, Q_F, duration)
    return trajectory, Reference.from_trajectory(
        trajectory, np.linspace(0.0, duration, int(round(duration / step)) + 1))


def controller(law: str, wn: float = 15.0, **settings) -> ControllerSpec:
    """The law at wn (zeta 1) with some of its own settings changed."""
    spec = ControllerSpec(kp=np.full(6, wn**2), kd=np.full(6, 2 * wn), law=law)
    return spec.with_settings(law, **settings)


def simulate_hold(plant, model, law_name, duration=3.0, limits=UNLIMITED, **settings):
    _, reference = hold(duration)
    law = build_law(controller(law_name, **settings), model, limits, Q_F, PayloadShape())
    spec = make_spec(plant, limits, law, reference, Q_F + OFFSET)
    trace = run_fixed_step(spec, RigidBodyPlant(plant, limits))
    assert trace.status == "ok"
    return law, trace


def test_pd_gravity_with_an_exact_model_settles_with_zero_error(seed6r):
    _, trace = simulate_hold(seed6r, seed6r, "pd-gravity", duration=4.0)
    error = trace.q - Q_F
    assert np.abs(error[0]).max() == pytest.approx(0.02)
    assert np.abs(error[-1]).max() < 1e-6
    assert np.abs(trace.qd[-1]).max() < 1e-5


def test_pd_gravity_rest_error_under_an_unknown_load_is_analytic(seed6r):
    """At rest G^(q) - Kp_t e = G(q): e solves Kp_t e = -(G - G^)(q_d + e)."""
    plant = seed6r.with_payload(1.0)
    law, trace = simulate_hold(plant, seed6r, "pd-gravity", duration=6.0)
    assert isinstance(law, PdGravity)
    q = trace.q[-1]
    residual = law.kp * (q - Q_F) + (plant.gravity(q) - seed6r.gravity(q))
    assert np.abs(residual).max() < 1e-6 * np.abs(law.kp * (q - Q_F)).max()
    assert np.abs(q - Q_F).max() > 1e-3  # the error is real: it is what integral action removes


def test_pid_fl_removes_the_constant_error_of_an_unknown_load(seed6r):
    plant = seed6r.with_payload(1.0)
    _, fl = simulate_hold(plant, seed6r, "fl", duration=4.0)
    law, pid = simulate_hold(plant, seed6r, "pid-fl", duration=4.0)
    fl_error, pid_error = np.abs(fl.q[-1] - Q_F).max(), np.abs(pid.q[-1] - Q_F).max()
    assert fl_error > 1e-3
    assert pid_error < 1e-4 * fl_error
    # at rest V = -Ki z and M^ V + G^ = G: the integral carries the load, Ki z = -M^-1 (G - G^)
    expected = -np.linalg.solve(seed6r.mass_matrix(pid.q[-1]),
                                plant.gravity(pid.q[-1]) - seed6r.gravity(pid.q[-1]))
    np.testing.assert_allclose(law.ki * pid.law_state[-1], expected, rtol=1e-6, atol=1e-9)


def test_pid_gains_place_the_poles():
    kp3, kd3, ki3 = pid_gains(np.array([225.0]), np.array([30.0]), np.array([7.0]))
    roots = np.sort(np.roots([1.0, kd3[0], kp3[0], ki3[0]]).real)
    np.testing.assert_allclose(roots, [-15.0, -15.0, -7.0], rtol=1e-6)
    # default: the integral pole at sqrt(Kp), so a critically damped loop is a triple pole
    kp3, kd3, ki3 = pid_gains(np.array([225.0]), np.array([30.0]))
    assert (kp3[0], kd3[0], ki3[0]) == (675.0, 45.0, 3375.0)


def test_pid_integral_is_frozen_while_the_motor_clips(seed6r):
    """Weak motors (a tenth of joint 2's needed torque): on every sample where a joint's
    command is beyond its bound, its integral does not move."""
    weak = MotorLimits(stall_torque=np.array([114.0, 5.0, 382.2, 40.4, 40.4, 40.4]),
                       slope=np.zeros(6))
    plant = seed6r.with_payload(1.0)
    law, trace = simulate_hold(plant, seed6r, "pid-fl", duration=0.5, limits=weak)
    assert isinstance(law, PidFeedbackLinearization)
    low, high = weak.bounds(trace.qd)
    clipped = (trace.tau_command < low) | (trace.tau_command > high)
    assert clipped[:-1, 1].sum() > 100
    change = np.diff(trace.law_state, axis=0)  # law_state[i + 1] = z after sample i
    assert np.all(change[clipped[:-1]] == 0.0)
    assert np.all(change[~clipped[:-1]] != 0.0)


def test_sliding_mode_stays_in_its_boundary_layer(seed6r):
    """With K above the unknown load's torque (|G - G^| <= 6.1 N m on joint 2 for 1 kg), s
    reaches |s| <= phi and stays; at rest |e| <= phi / Lambda. K / phi over a joint's inertia
    is kept below 1 / T (T = 1 ms): a thinner layer makes the sampled loop chatter."""
    plant = seed6r.with_payload(1.0)
    phi = 0.05
    law, trace = simulate_hold(plant, seed6r, "sliding-mode", duration=3.0,
                               switching_gain=np.array([10.0, 15.0, 10.0, 4.0, 4.0, 4.0]),
                               boundary_layer=np.full(6, phi))
    assert isinstance(law, SlidingMode)
    error, rate_error = trace.q - Q_F, trace.qd
    surface = rate_error + law.lam * error
    assert np.abs(surface[0]).max() > phi  # it starts outside the layer (the offset)
    reached = int(np.argmax(np.all(np.abs(surface) <= phi, axis=1)))
    assert 0 < reached < len(surface) // 3
    assert np.abs(surface[reached:]).max() <= phi * (1 + 1e-9)
    assert np.all(np.abs(error[-1]) <= phi / law.lam)
    # inside the layer at rest: K s / phi = G - G^ exactly, so the error is its analytic value
    q = trace.q[-1]
    np.testing.assert_allclose(law.switching_gain * law.lam * error[-1] / phi,
                               -(plant.gravity(q) - seed6r.gravity(q)), rtol=1e-5, atol=1e-6)


class Sinusoids:
    """A persistently exciting joint motion: q_d = q0 + a sin(w t), one frequency per joint."""

    def __init__(self, q0, amplitude, frequency):
        self.q0, self.a, self.w = q0, amplitude, frequency
        self.q_goal = q0

    def sample(self, t):
        t = np.asarray(t)[:, None]
        phase = self.w * t
        return (self.q0 + self.a * np.sin(phase), self.a * self.w * np.cos(phase),
                -self.a * self.w**2 * np.sin(phase))


def test_adaptive_lyapunov_function_never_increases(seed6r):
    """Continuous-time loop, model exact but for the payload's mass, no clipping:
    V = s^T M s / 2 + (m^ - m)^2 / (2 gamma) is non-increasing and m^ converges."""
    true_mass = 1.5
    plant = seed6r.with_payload(true_mass)
    trajectory = Sinusoids(Q_F, np.full(6, 0.3), np.array([1.1, 1.7, 2.3, 2.9, 3.1, 3.7]))
    t = np.linspace(0.0, 4.0, 401)
    law = build_law(controller("adaptive", wn=10.0), seed6r, UNLIMITED, Q_F, PayloadShape())
    assert isinstance(law, AdaptiveMass) and law.initial_mass_kg == 0.0
    spec = make_spec(plant, UNLIMITED, law, Reference.from_trajectory(trajectory, t),
                     trajectory.sample([0.0])[0][0] + OFFSET, trajectory=trajectory,
                     integrator="adaptive")
    trace = run_adaptive(spec)
    assert trace.status == "ok"
    q_d, qd_d, _ = trajectory.sample(t)
    surface = (trace.qd - qd_d) + law.lam * (trace.q - q_d)
    estimate = trace.law_state[:, 0]
    lyapunov = np.array([0.5 * s @ plant.mass_matrix(q) @ s for s, q in zip(surface, trace.q,
                                                                           strict=True)])
    lyapunov += (estimate - true_mass) ** 2 / (2.0 * law.adaptation_gain)
    assert np.all(np.diff(lyapunov) <= 1e-9 * lyapunov[0])
    assert lyapunov[-1] < 1e-3 * lyapunov[0]
    assert abs(estimate[-1] - true_mass) < 0.01 * true_mass


@pytest.mark.slow
def test_adaptive_estimate_converges_on_the_circle():
    """The bundled circle (ramped in), unknown 2 kg load: m^ within 0.1 % at the end."""
    scenario = load_scenario("paper-circle-accuracy-ramp")
    result = run(prepare(scenario), 2.0, dataclasses.replace(scenario.controller,
                                                             law="adaptive"))
    assert result.law_state_names == ("payload_mass_estimate_kg",)
    estimate = result.law_state[:, 0]
    assert estimate[0] == 0.0 and np.all(estimate >= 0.0)
    assert abs(estimate[-1] - 2.0) < 2e-3


def test_adaptive_estimate_stays_non_negative(seed6r):
    """An estimate started above a payload-free plant is pushed down, never below zero."""
    plant = seed6r
    _, trace = simulate_hold(plant, seed6r, "adaptive", duration=2.0,
                             initial_mass_kg=0.5, adaptation_gain=200.0)
    estimate = trace.law_state[:, 0]
    assert estimate[0] == 0.5 and estimate.min() >= 0.0 and estimate[-1] < 0.05


def test_reference_torque_is_inverse_dynamics_when_the_references_are_the_state(seed6r):
    """M qdd + C(q, qd) qd + G = RNEA(q, qd, qdd): the Slotine-Li torque reduces to it."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1, 1, (3, 6))
        np.testing.assert_allclose(reference_torque(seed6r, q, qd, qd, qdd),
                                   seed6r.inverse_dynamics(q, qd, qdd), rtol=1e-12, atol=1e-11)


def test_the_adaptive_regressor_is_exact_for_the_load_shape(seed6r):
    """tau_r is linear in the payload's mass for a load of fixed shape: tau_r0 + m Y equals
    the torque of the model carrying m."""
    shape = PayloadShape(com=np.array([0.0, 0.05, 0.1]),
                         inertia_per_kg=np.diag([0.002, 0.003, 0.004]))
    law = build_law(controller("adaptive"), seed6r, UNLIMITED, Q_F, shape)
    rng = np.random.default_rng(5)
    q, qd, qd_r, qdd_r = rng.uniform(-1, 1, (4, 6))
    tau_r0 = reference_torque(law.model, q, qd, qd_r, qdd_r)
    regressor = reference_torque(law.unit_model, q, qd, qd_r, qdd_r) - tau_r0
    loaded = seed6r.with_payload(2.5, shape.com, shape.inertia(2.5))
    np.testing.assert_allclose(tau_r0 + 2.5 * regressor,
                               reference_torque(loaded, q, qd, qd_r, qdd_r), rtol=1e-12,
                               atol=1e-10)


# -- lqr and sdre: Riccati control of the error dynamics ---------------------------------------

RICCATI_TOLERANCE = 1e-10  # relative residual of the CARE, both solvers (see riccati_error)


def riccati_error(a, b, q, r, p) -> float:
    """|A^T P + P A - P B R^-1 B^T P + Q| over the size of its terms (Frobenius norms): the
    residual relative to what cancels in it, which round-off alone leaves near 1e-15."""
    size = (2 * np.linalg.norm(a.T @ p) + np.linalg.norm(p @ b @ np.linalg.solve(r, b.T @ p))
            + np.linalg.norm(q))
    return float(np.linalg.norm(riccati_residual(a, b, q, r, p)) / size)


def random_states(count: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    return [(Q_F + rng.uniform(-1, 1, 6), rng.uniform(-2, 2, 6)) for _ in range(count)]


def test_lqr_closed_loop_poles_are_the_riccati_ones_and_stable(seed6r):
    """The closed loop A0 - B0 K of the start pose's error dynamics has the stable eigenvalues
    of the Hamiltonian [[A, -B R^-1 B^T], [-Q, -A^T]] (those of the Riccati solution), all in
    the open left half plane."""
    law = build_law(controller("lqr"), seed6r, UNLIMITED, Q_F, PayloadShape())
    assert isinstance(law, Lqr) and law.gain.shape == (6, 12)
    a, b = error_dynamics(seed6r.mass_matrix(Q_F), np.zeros((6, 6)))
    poles = np.linalg.eigvals(a - b @ law.gain)
    assert poles.real.max() < 0
    q, r = RiccatiSettings().weights(LawContext(
        model=seed6r, kp=np.full(6, 225.0), kd=np.full(6, 30.0), limits=UNLIMITED,
        q_start=Q_F, control_period=1e-3, unit_model=lambda: seed6r))
    hamiltonian = np.block([[a, -b @ np.linalg.solve(r, b.T)], [-q, -a.T]])
    stable = np.linalg.eigvals(hamiltonian)
    stable = stable[stable.real < 0]
    assert len(stable) == 12
    for pole in poles:  # each closed-loop pole is one of the Hamiltonian's stable ones
        assert np.min(np.abs(stable - pole)) < 1e-6 * abs(pole)


def test_lqr_default_weights_give_the_outer_loop_gains_on_a_decoupled_arm():
    """R = diag(M)^-2, Q = diag(Kp^2, Kd^2 - 2 Kp): on a diagonal M the LQR gain is exactly
    (Kp M_jj, Kd M_jj), FL's outer loop in torque units (zeta = 1 here)."""
    inertia = np.array([2.0, 0.5, 0.05])
    kp, kd = np.array([225.0, 400.0, 100.0]), np.array([30.0, 40.0, 20.0])
    a, b = error_dynamics(np.diag(inertia), np.zeros((3, 3)))
    q = np.diag(np.concatenate([kp**2, kd**2 - 2 * kp]))
    p = riccati(a, b, q, np.diag(1 / inertia**2))
    gain = np.linalg.solve(np.diag(1 / inertia**2), b.T @ p)
    np.testing.assert_allclose(gain, np.hstack([np.diag(kp * inertia), np.diag(kd * inertia)]),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("law_name", ["lqr", "sdre"])
def test_riccati_laws_settle_with_an_exact_model(seed6r, law_name):
    """Exact model, the start 0.02 rad off: the error decays to zero (the closed loop of the
    error dynamics is stable); on the compiled engine (the twins are compared elsewhere; the
    Python sdre costs a CARE per sample)."""
    _, reference = hold(2.0)
    law = build_law(controller(law_name), seed6r, UNLIMITED, Q_F, PayloadShape())
    trace = run_compiled(make_spec(seed6r, UNLIMITED, law, reference, Q_F + OFFSET))
    assert trace.status == "ok"
    error = np.abs(trace.q - Q_F).max(axis=1)
    assert error[0] == pytest.approx(0.02)
    assert error[-1] < 1e-3 * error[0]


def test_sdre_riccati_residual_is_round_off_on_both_solvers(seed6r):
    """At states across the workspace, scipy's P and the C++ solver's (cold, and warm from a
    neighbouring state's P, as the law runs) leave a relative residual below 1e-10 and agree
    to 1e-10 of P."""
    kernel = load_kernel()
    law = build_law(controller("sdre"), seed6r, UNLIMITED, Q_F, PayloadShape())
    assert isinstance(law, Sdre)
    q_w, r_w = law.state_weight, law.input_weight
    previous = np.zeros((0, 0))
    for q, qd in random_states(6):
        a, b = law.matrices(q, qd)
        scipy_p = riccati(a, b, q_w, r_w)
        cold = kernel.riccati(a, b, q_w, r_w, np.zeros((0, 0)))
        warm = kernel.riccati(a, b, q_w, r_w, previous if previous.size else cold)
        for p in (scipy_p, cold, warm):
            assert riccati_error(a, b, q_w, r_w, p) < RICCATI_TOLERANCE
            assert np.all(np.linalg.eigvals(a - b @ np.linalg.solve(r_w, b.T @ p)).real < 0)
        for p in (cold, warm):
            assert np.abs(p - scipy_p).max() < 1e-10 * np.abs(scipy_p).max()
        previous = warm


def test_compiled_riccati_gives_the_exact_gain_with_complex_closed_loop_poles():
    """On a decoupled arm with damping 0.8 (each joint's closed loop s^2 + 24 s + 225: a
    complex pair, a 2 x 2 block of the solver's real Schur form) the C++ solver, cold and
    warm from a P 1 % off, gives the exact gain (Kp M_jj, Kd M_jj) and a round-off residual."""
    kernel = load_kernel()
    inertia = np.array([2.0, 0.5, 0.05])
    kp, kd = np.full(3, 225.0), np.full(3, 24.0)
    a, b = error_dynamics(np.diag(inertia), np.zeros((3, 3)))
    q = np.diag(np.concatenate([kp**2, kd**2 - 2 * kp]))
    r = np.diag(1 / inertia**2)
    exact = np.hstack([np.diag(kp * inertia), np.diag(kd * inertia)])
    cold = kernel.riccati(a, b, q, r, np.zeros((0, 0)))
    warm = kernel.riccati(a, b, q, r, 1.01 * cold)
    for p in (cold, warm):
        assert riccati_error(a, b, q, r, p) < RICCATI_TOLERANCE
        np.testing.assert_allclose(np.linalg.solve(r, b.T @ p), exact, rtol=1e-9, atol=1e-9)
    poles = np.linalg.eigvals(a - b @ np.linalg.solve(r, b.T @ warm))
    assert np.abs(poles.imag).min() > 1.0  # every pole complex: 2 x 2 blocks only


def test_sdre_equals_lqr_where_the_state_dependent_matrices_are_constant(seed6r):
    """At the start pose at rest, A(q, qd) and B(q) are LQR's linearisation: for any error
    and reference there, both laws command the same torque (to the solvers' precision)."""
    sdre = build_law(controller("sdre"), seed6r, UNLIMITED, Q_F, PayloadShape())
    lqr = build_law(controller("lqr"), seed6r, UNLIMITED, Q_F, PayloadShape())
    rng = np.random.default_rng(11)
    for _ in range(5):
        q_d, (qd_d, qdd_d) = Q_F + rng.uniform(-0.1, 0.1, 6), rng.uniform(-1, 1, (2, 6))
        tau_sdre = sdre.evaluate(Q_F, np.zeros(6), q_d, qd_d, qdd_d, EMPTY)[0]
        tau_lqr = lqr.evaluate(Q_F, np.zeros(6), q_d, qd_d, qdd_d, EMPTY)[0]
        np.testing.assert_allclose(tau_sdre, tau_lqr, rtol=1e-9,
                                   atol=1e-9 * np.abs(tau_lqr).max())
    # away from it they differ: the SDRE's gain follows the state
    tau_sdre = sdre.evaluate(Q_F + 0.5, np.ones(6), Q_F, np.zeros(6), np.zeros(6), EMPTY)[0]
    tau_lqr = lqr.evaluate(Q_F + 0.5, np.ones(6), Q_F, np.zeros(6), np.zeros(6), EMPTY)[0]
    assert np.abs(tau_sdre - tau_lqr).max() > 1e-3 * np.abs(tau_lqr).max()


def test_sdre_twins_agree_to_the_solvers(seed6r):
    """sdre on both engines, with sensors, delay and a coarse control period, over 0.3 s:
    the commands within 1e-7 N m and the states within 1e-10 rad (law_matrix.py: why not
    1e-12)."""
    from law_matrix import TWIN_TOLERANCES

    angle, torque = TWIN_TOLERANCES["solver"]
    q0 = Q_F
    t = np.linspace(0.0, 0.3, 301)
    reference = Reference.from_trajectory(PointToPoint(q0, q0 + 0.3, 0.3), t)
    limits = MotorLimits(stall_torque=np.array([114.0, 98.0, 382.2, 40.4, 40.4, 40.4]),
                         slope=np.zeros(6))
    law = build_law(controller("sdre", wn=20.0), seed6r, limits, q0, PayloadShape())
    spec = make_spec(seed6r.with_payload(0.5), limits, law, reference, q0 + OFFSET,
                     control_every=3, delay_samples=1,
                     sensors=Sensors(encoder_resolution=1e-5, position_noise=1e-5, seed=3))
    python = run_fixed_step(spec, RigidBodyPlant(seed6r.with_payload(0.5), limits))
    compiled = run_compiled(spec)
    assert python.status == compiled.status == "ok" and compiled.samples == 301
    np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=angle)
    np.testing.assert_allclose(compiled.tau_command, python.tau_command, rtol=0, atol=torque)
    assert np.abs(compiled.tau_command - python.tau_command).max() > 0  # not one solver


def test_riccati_weights_are_read_and_checked(tmp_path):
    """[controller.sdre] q (2 dof numbers or a matrix) and r (a number, dof numbers, a matrix)
    reach the law; a Q whose position block is singular or an indefinite R is refused."""
    from dlcc.errors import InputError

    spec = load_scenario("twolink-ptp", {"controller.law": "sdre",
                                         "controller.sdre.q": [100.0, 100.0, 1.0, 1.0],
                                         "controller.sdre.r": 0.01})
    np.testing.assert_array_equal(spec.controller.law_settings().q, [100.0, 100.0, 1.0, 1.0])
    law = run(prepare(spec), 0.0).law
    assert law == "sdre"
    matrix = [[4.0, 1.0, 0.0, 0.0], [1.0, 4.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
              [0.0, 0.0, 0.0, 1.0]]
    spec = load_scenario("twolink-ptp", {"controller.law": "lqr", "controller.lqr.q": matrix,
                                         "controller.lqr.r": [1.0, 2.0]})
    np.testing.assert_array_equal(spec.controller.law_settings().q, matrix)
    for changes, words in (
            ({"controller.sdre.q": [0.0, 1.0, 1.0, 1.0]}, "position block"),
            ({"controller.sdre.q": [[1.0, 2.0], [0.0, 1.0]]}, "must have"),
            ({"controller.sdre.r": [[1.0, 2.0], [2.0, 1.0]]}, "positive definite"),
            ({"controller.sdre.r": [1.0, -1.0]}, ">= 0")):
        with pytest.raises(InputError) as caught:
            load_scenario("twolink-ptp", {"controller.law": "sdre", **changes})
        assert words in caught.value.rule, caught.value


@pytest.mark.parametrize("law", ["lqr", "sdre"])
@pytest.mark.parametrize("changes, key, words", [
    # R 1e-8: a closed-loop mode at 2.6e6 rad/s, far beyond pi / T at T = 1 ms
    ({"controller.LAW.r": 1e-8}, "controller.LAW.r", "Nyquist rate"),
    # Kp 1e-7 1/s^2 against Kd 30 1/s: modes from 3e-9 to 310 rad/s (the compiled engine's
    # Riccati solver found no solution and the run ended in a RuntimeError traceback)
    ({"controller.natural_frequency": None, "controller.damping_ratio": None,
      "controller.kp": 1e-7, "controller.kd": 30.0}, "controller.LAW.q", "ratio above"),
])
def test_riccati_weights_beyond_the_sampler_or_the_solvers_are_refused(law, changes, key,
                                                                      words):
    """Weights whose closed loop (the error dynamics at the start pose at rest) has a mode
    beyond the control period's Nyquist rate, or modes spread beyond the Riccati solvers'
    precision, are an InputError naming the key (one line, exit 2; the fuzz suite found
    RuntimeError tracebacks from the compiled engine's solver)."""
    from dlcc.errors import InputError
    from dlcc.simulation.runner import simulate

    scenario = load_scenario("twolink-ptp", {
        "controller.law": law, "until_s": 0.005,
        **{path.replace("LAW", law): value for path, value in changes.items()}})
    with pytest.raises(InputError) as caught:
        simulate(scenario)
    assert caught.value.field == key.replace("LAW", law) and words in caught.value.rule


# -- sliding mode: its layer from the arm and the control period -------------------------------

def sliding_context(robot, q, period, stall):
    return LawContext(model=robot, kp=np.full(robot.dof, 225.0), kd=np.full(robot.dof, 30.0),
                      limits=MotorLimits(stall_torque=stall, slope=np.zeros(robot.dof)),
                      q_start=q, control_period=period, unit_model=lambda: robot)


def test_sliding_mode_default_layer_is_the_old_one_on_seed6r_and_widens_where_needed(seed6r):
    """At T = 1 ms and K = 0.25 Us, seed6r's layer ratio (the largest eigenvalue of
    T M^-1 diag(K / phi)) is 0.56 at phi = 0.1: the default stays 0.1 rad/s (paper-ptp's
    numbers unchanged). At T = 10 ms it would chatter: the default widens phi, keeping the
    ratio at most 2/3 (Gershgorin's bound, so below it)."""
    stall = np.array([114.0, 98.0, 382.2, 40.4, 40.4, 40.4])
    settings = SlidingModeSettings()
    law = SlidingMode.build(settings, sliding_context(seed6r, Q_F, 1e-3, stall))
    np.testing.assert_array_equal(law.boundary_layer, np.full(6, 0.1))
    law = SlidingMode.build(settings, sliding_context(seed6r, Q_F, 1e-2, stall))
    inverse = np.linalg.inv(seed6r.mass_matrix(Q_F))
    ratio = SlidingMode.layer_ratio(law.switching_gain, law.boundary_layer, inverse, 1e-2)
    assert 0.3 < ratio <= 2 / 3 + 1e-12
    assert np.all(law.boundary_layer >= 0.1) and law.boundary_layer.max() > 0.5


def test_sliding_mode_refuses_an_unstable_layer_and_warns_of_chattering(seed6r):
    """r >= 2: the sampled layer's s_k+1 = (I - T M^-1 K / phi) s_k grows, refused (exit 2 on
    the command line); 1 <= r < 2: s flips sign every sample, warned."""
    stall = np.array([114.0, 98.0, 382.2, 40.4, 40.4, 40.4])
    context = sliding_context(seed6r, Q_F, 1e-3, stall)
    with pytest.raises(LawSettingError, match="unstable") as caught:
        SlidingMode.build(SlidingModeSettings(boundary_layer=np.full(6, 0.02)), context)
    assert caught.value.key == "sliding-mode.boundary_layer" and "joint " in caught.value.rule
    with pytest.warns(UserWarning, match="chattering"):
        SlidingMode.build(SlidingModeSettings(boundary_layer=np.full(6, 0.05)), context)


def test_an_unstable_sliding_layer_is_refused_on_the_command_line(tmp_path, capsys):
    from dlcc.cli import main

    code = main(["simulate", "paper-ptp", "--set", "controller.law=sliding-mode", "--set",
                 "controller.sliding-mode.boundary_layer=0.02", "--set", "until_s=0.01",
                 "--out", str(tmp_path / "run")])
    error = capsys.readouterr().err
    assert code == 2 and "controller.sliding-mode.boundary_layer" in error
    assert ">= 2" in error and "Traceback" not in error


def test_the_layer_ratio_is_the_coupled_loops_and_the_default_keeps_it_below_chattering():
    """The sampled layer's loop matrix T M^-1 diag(K / phi): its largest eigenvalue is the
    ratio (checked against numpy's eigenvalues of the unsymmetric matrix itself), above the
    diagonal ratio where the joints couple; at the Panda's reach start the diagonal-only
    default (2/3 on the diagonal) had r = 1.07 and chattered, the default layer keeps it <= 2/3."""
    from dlcc.simulation.runner import prepare

    prepared = prepare("panda-reach")
    robot, q0 = prepared.robot, prepared.reference.q[0]
    inverse = np.linalg.inv(robot.mass_matrix(q0))
    switching = 0.25 * prepared.limits.stall_torque
    period = 1e-3
    diagonal_layer = np.maximum(0.1, period * switching * np.diag(inverse) / (2 / 3))
    matrix = period * inverse * (switching / diagonal_layer)[None, :]
    exact = float(np.max(np.real(np.linalg.eigvals(matrix))))
    ratio = SlidingMode.layer_ratio(switching, diagonal_layer, inverse, period)
    assert ratio == pytest.approx(exact, rel=1e-12)
    assert ratio > 1.0  # the diagonal-only layer chatters on this coupled arm
    layer = SlidingMode.default_layer(switching, inverse, period)
    assert SlidingMode.layer_ratio(switching, layer, inverse, period) <= 2 / 3 + 1e-12
    assert np.all(layer >= diagonal_layer)


# -- the registry -----------------------------------------------------------------------------

def test_the_registry_is_every_list_of_laws():
    """The scenario reader, the bundled controller studies and docs/laws.md's table list the
    registry's laws, in its order; each law has settings and a builder."""
    from pathlib import Path

    from dlcc.analysis.study_spec import load_study
    from dlcc.simulation.scenario import CONTROL_LAWS

    assert CONTROL_LAWS == tuple(LAWS)
    for name in ("seed6r-controllers", "seed6r-controllers-circle"):
        (parameter,) = load_study(name).parameters
        assert parameter.choices == tuple(LAWS), name
    page = (Path(__file__).parents[1] / "docs" / "laws.md").read_text()
    page = page.split("\n## Tuning")[0]  # the tuning section tables its laws by setting
    import re

    rows = re.findall(r"^\| `([a-z-]+)`[^|]*\| [^|]+ \| [^|]+ \|$", page, flags=re.M)
    assert tuple(row for row in rows if row != "law") == tuple(LAWS)  # the settings table
    measured = re.findall(r"^\| `([a-z-]+)` \| \*\*", page, flags=re.M)
    assert tuple(measured) == tuple(LAWS)  # the DLCC by controller
    for law in LAWS.values():
        assert law.Settings().check is not None and callable(law.build)


# -- every law on every arm: no divergence with the defaults ------------------------------------

HALF_PI = np.pi / 2
# Pick motions of the catalog arms that ur5-pick's (tool positions solved by IK from UR seeds)
# does not fit: the UR3 cannot reach its points, the 7-joint arms need 7-joint seeds, and on
# the Kinova it leaves joint 4's 0.84 rad/s. Each: a base swing with the shoulder, elbow and
# wrist moving, between poses inside the joint limits, within the speed limits in ur5-pick's
# 2 s. The UR5, UR10 and Z1 run ur5-pick's own motion (reachable and inside their limits).
PICKS = {
    "ur3": ([0.0, -1.2, 1.5, -1.9, -HALF_PI, 0.0], [1.2, -1.8, 1.9, -1.7, -HALF_PI, 0.3]),
    "panda": ([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
              [1.0, -0.4, 0.0, -2.0, 0.0, 1.8, 0.785]),
    "xarm7": ([0.0, -0.5, 0.0, 0.8, 0.0, 1.2, 0.0], [1.0, 0.0, 0.0, 1.2, 0.0, 1.0, 0.3]),
    "kinova": ([0.0, 2.9, 1.3, 0.0, 1.45, 1.32], [0.6, 3.3, 1.6, 0.3, 1.8, 1.6]),
}
CATALOG_ARMS = ("ur3", "ur5", "ur10", "panda", "xarm7", "kinova", "z1")
FIRST_SECONDS = 0.5  # of each motion: where the defaults diverged (within 5 ms on a UR10)
FIRST_SECONDS_PYTHON = 0.1  # on the Python engine (sdre's CARE at every sample: 10 ms each)


def pick_overrides(arm: str) -> dict:
    """ur5-pick on a catalog arm: its own motion, or the arm's pick of PICKS."""
    overrides = {"robot": f"example-robot-data:{arm}"}
    if arm in PICKS:
        start, goal = PICKS[arm]
        overrides.update({"trajectory.start": {"q": start}, "trajectory.goal": {"q": goal}})
    return overrides


def no_divergence_cases() -> list[tuple[str, dict]]:
    from dlcc.simulation.scenario import bundled_scenarios

    return ([(name, {}) for name in sorted(bundled_scenarios())]
            + [("ur5-pick", pick_overrides(arm)) for arm in CATALOG_ARMS])


@pytest.mark.slow
@pytest.mark.parametrize(("name", "overrides"), no_divergence_cases(),
                         ids=lambda v: v if isinstance(v, str) else v.get("robot", "own"))
def test_every_law_runs_unloaded_without_diverging_on_every_arm(name, overrides):
    """Every law at its defaults, unloaded, over the first 0.5 s of every bundled scenario and
    of a pick motion of every catalog arm: no divergence, the joints within 0.1 rad of the
    reference (sliding mode's fixed 0.1 rad/s layer diverged within 5 ms on the UR10, the
    xArm7 and the Kinova; its layer now follows the arm's inertia and the control period)."""
    import warnings

    whole = load_scenario(name, overrides)
    compiled = whole.integrator == "rk4" and whole.plant.kind == "dlcc"
    seconds = FIRST_SECONDS if compiled else FIRST_SECONDS_PYTHON
    window = {**overrides, "until_s": min(seconds, whole.duration), "payload_kg": 0.0,
              "controller.model_payload": "none"}
    prepared = prepare(load_scenario(name, window))
    for law in LAWS:
        with warnings.catch_warnings():
            warnings.simplefilter("error", UserWarning)  # no default chatters or overshoots
            warnings.filterwarnings("ignore", ".*inertia tensor")  # puma560's published data
            own = {"controller.law": law}
            if law != "fl" and whole.controller.model_friction:  # fl's model alone holds it
                own["controller.model_friction"] = False
            scenario = load_scenario(name, {**window, **own})
            result = run(dataclasses.replace(prepared, scenario=scenario), 0.0,
                         scenario.controller)
        assert result.status == "ok", (law, result.message)
        error = np.abs(result.q - prepared.reference.q[:len(result.q)]).max()
        assert error < 0.1, (law, error)
