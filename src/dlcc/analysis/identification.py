"""Dynamic identification of an arm from its own joint logs: the regressor, an exciting
motion, least squares on the base parameters, a physically consistent solution and its result.

The model (Pinocchio's joint torque regressor plus the drives), linear in its parameters:

    tau_j = Y_j(q, qd, qdd) pi + Ia_j qdd_j + Fv_j qd_j + Fc_j tanh(qd_j / COULOMB_SPEED)

with pi the 10 inertial parameters of each body in its joint's frame (m, m c, the inertia
about the joint origin: Pinocchio's `toDynamicParameters` order), Ia the armature (reflected
rotor inertia), Fv the viscous and Fc the Coulomb friction of each joint (Coulomb's sign
smoothed over COULOMB_SPEED rad/s).

Base parameters (Gautier and Khalil): a QR decomposition with column pivoting of the
regressor stacked over random samples gives its rank r; the first r pivoted columns are the
independent parameters, each of which combines with the dependent columns (beta = pi_I +
K pi_D, K = R11^-1 R12); the others are not identifiable alone. Least squares on the base
regressor (rows weighted by each joint's residual spread; a joint's rows while it moves slower
than MIN_SPEED left out, where dry friction is not the model's tanh) gives beta, its covariance and
standard errors: a Newey-West (Bartlett) sandwich, the lag from the residuals' own
autocorrelation, since neither the low-passed noise nor a model's error is white.

Physical consistency: each body's pseudo-inertia J = [[Sigma, h], [h^T, m]] (Sigma =
tr(I)/2 1 - I) is written J = U U^T with U upper triangular of positive diagonal, the
log-Cholesky parametrisation of Rucker and Wensing (2022): every parameter vector is a
physical body (positive mass, inertia about the centre of mass positive definite with the
triangle inequalities), so scipy.optimize.least_squares solves an unconstrained problem (the
drive terms bounded >= 0). Chosen over an LMI with cvxpy: no new dependency (cvxpy and its
solvers), and the given robot is the natural start. The given robot is a broad Gaussian prior
(standard deviation PRIOR_SHARE times each parameter's scale), which fixes the directions
the data cannot see and barely moves those it can; the covariance of every physical value is
that of this linearised MAP problem.

Exciting motion (Swevers et al. 1997): per joint a finite Fourier series q_j(t) = q0_j +
sum_k a_jk / (w_f k) sin(w_f k t) - b_jk / (w_f k) cos(w_f k t), at rest at t = 0 and T,
optimised (SLSQP) for the condition number of the stacked base regressor within the joint
position and speed limits and the motors' speed-dependent torque bounds (Eqs. 22-23).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from dlcc.control.motors import MotorLimits
from dlcc.dynamics.robot import Robot, load_robot
from dlcc.errors import InputError
from dlcc.model import catalog
from dlcc.model.description import (
    URDF_FILE_KEY,
    is_urdf_robot,
    robot_reference,
    urdf_file_values,
    urdf_source,
)
from dlcc.protocol import ResultView, plotted
from dlcc.schema import toml_value

COULOMB_SPEED = 0.01  # rad/s: tanh(qd / this) stands for sign(qd) in the Coulomb column
MIN_SPEED = 0.05  # rad/s: a joint's rows while it moves slower are left out of the fit
INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
DRIVE_NAMES = ("armature", "viscous", "coulomb")
RANK_TOLERANCE = 1e-8  # |R_kk| / |R_00| below this: column k depends on the ones before
BASE_SAMPLES_PER_PARAMETER = 4  # random samples stacked per regressor column for the QR
MAX_CONDITION = 1e4  # a log whose base regressor is worse conditioned is not exciting
MIN_SAMPLES = 200  # fewer samples (after filtering) is too short a log
# the consistent fit stops when a step lowers its cost (half the weighted chi^2, about half
# the row count at the noise level) by less than this share: 1e-5 of 1e4 rows is 0.05, far
# below the chi^2's own spread (sqrt(2 N)), so the parameters stop well within 1 SE
FIT_TOLERANCE = 1e-5
PRIOR_SHARE = 1.0  # the prior's standard deviation, a share of each parameter's scale
FILTER_ORDER = 4  # zero-phase Butterworth (scipy.signal.filtfilt): order and cut-off
DEFAULT_CUTOFF_HZ = 20.0
DECIMATE_PER_CUTOFF = 10  # samples kept per period of the cut-off (200 Hz at 20 Hz)
# the Newey-West lag: twice the first lag where the residuals' autocorrelation is below this
AUTOCORRELATION_FLOOR = 0.05
IDENTIFIED_SHARE = 0.1  # a value whose SE is below this share of its prior's: "identified"
TORQUE_MARGIN = 0.7  # the exciting motion uses at most this share of the motors' bounds
SPEED_MARGIN = 0.8  # ... of the speed limits
POSITION_MARGIN = 0.05  # rad kept from the joint limits
IDENTIFY_RECORD = "identify.json"
IDENTIFIED_ROBOT = "identified.toml"


# -- the regressor ---------------------------------------------------------------------------
def parameter_names(dof: int) -> list[str]:
    """The columns of the full regressor: 10 inertial parameters per body, then per joint
    armature, viscous and Coulomb friction ("m_1", ..., "coulomb_6")."""
    return ([f"{name}_{j + 1}" for j in range(dof) for name in INERTIAL_NAMES]
            + [f"{name}_{j + 1}" for name in DRIVE_NAMES for j in range(dof)])


def regressor(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """The stacked regressor (N dof, 13 dof) of samples q, qd, qdd (N, dof): tau = W p,
    rows sample by sample (joint fastest), columns as `parameter_names`."""
    model, data, dof = robot.model, robot.data, robot.dof
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    n = len(q)
    rows = np.zeros((n, dof, 13 * dof))
    for i in range(n):
        rows[i, :, :10 * dof] = pin.computeJointTorqueRegressor(model, data, q[i], qd[i], qdd[i])
    eye = np.arange(dof)
    rows[:, eye, 10 * dof + eye] = qdd
    rows[:, eye, 11 * dof + eye] = qd
    rows[:, eye, 12 * dof + eye] = np.tanh(qd / COULOMB_SPEED)
    return rows.reshape(n * dof, 13 * dof)


def prior_parameters(robot: Robot) -> np.ndarray:
    """The robot's own parameter vector p (as `parameter_names`): its bodies' inertial
    parameters in joint frames, its armature, and its motors' friction (0 where none)."""
    inertial = [robot.model.inertias[j + 1].toDynamicParameters() for j in range(robot.dof)]
    motors = robot.description.motors
    zeros = np.zeros(robot.dof)
    return np.concatenate([*inertial, robot.description.armature,
                           zeros if motors.viscous_friction is None else motors.viscous_friction,
                           zeros if motors.coulomb_friction is None else motors.coulomb_friction])


def _body_size(robot: Robot, j: int) -> float:
    """A length of body j (m): its DH row's a and d, or for a URDF arm the translations of
    its joint's placement and of the next joint's (the link between them)."""
    links = robot.description.links
    if links:
        return max(abs(links[j].a), abs(links[j].d))
    placements = robot.model.jointPlacements
    return max(float(np.linalg.norm(placements[k].translation))
               for k in range(j + 1, min(j + 3, robot.dof + 1)))


def prior_scales(robot: Robot, prior: np.ndarray) -> np.ndarray:
    """Each parameter's scale (its prior's standard deviation is PRIOR_SHARE of it): a body's
    mass, mass times its size (`_body_size`, or its centre of mass's distance), mass times its
    size squared; the drives' own values with a
    floor (0.01 kg m^2, 0.1 N m s/rad, 0.1 N m)."""
    dof = robot.dof
    scales = []
    for j in range(dof):
        body = prior[10 * j:10 * j + 10]
        mass = max(body[0], 0.1)
        size = max(_body_size(robot, j), float(np.linalg.norm(body[1:4])) / mass, 0.1)
        scales += [mass, *[mass * size] * 3, *[mass * size**2] * 6]
    drives = prior[10 * dof:].reshape(3, dof)
    for floor, values in zip((0.01, 0.1, 0.1), drives, strict=True):
        scales += list(np.maximum(np.abs(values), floor))
    return np.array(scales)


@dataclass(frozen=True)
class BaseParameters:
    """Which columns of the full regressor are independent (the base parameters: beta =
    p[independent] + combination @ p[dependent]) and which carry no torque at all."""

    independent: np.ndarray  # (r,) column indices
    dependent: np.ndarray  # (n - r,) column indices
    combination: np.ndarray  # (r, n - r)

    @property
    def matrix(self) -> np.ndarray:
        """beta = matrix @ p, (r, n)."""
        n = len(self.independent) + len(self.dependent)
        out = np.zeros((len(self.independent), n))
        out[np.arange(len(self.independent)), self.independent] = 1.0
        out[:, self.dependent] = self.combination
        return out

    def describe(self, names: list[str], tolerance: float = 1e-6) -> list[str]:
        """Each base parameter as its combination: "Izz_1 + 1 armature_1 + 0.25 m_2"."""
        lines = []
        for row, column in enumerate(self.independent):
            terms = [names[column]]
            for k, other in enumerate(self.dependent):
                c = self.combination[row, k]
                if abs(c) > tolerance:
                    terms.append(f"{c:+.4g} {names[other]}")
            lines.append(" ".join(terms))
        return lines


def base_parameters(robot: Robot, seed: int = 0) -> BaseParameters:
    """The base parameters of the robot's regressor: QR with column pivoting of the
    regressor stacked over random samples (q uniform within the limits, qd and qdd normal)."""
    from scipy.linalg import qr

    rng = np.random.default_rng(seed)
    dof = robot.dof
    n = BASE_SAMPLES_PER_PARAMETER * 13
    description = robot.description
    low = np.maximum(description.q_min, -np.pi)
    high = np.minimum(description.q_max, np.pi)
    q = rng.uniform(low, high, (n, dof))
    qd = rng.normal(size=(n, dof))
    qdd = rng.normal(size=(n, dof))
    stacked = regressor(robot, q, qd, qdd)
    _, r, pivot = qr(stacked, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(r))
    rank = int(np.sum(diagonal > RANK_TOLERANCE * diagonal[0]))
    combination = np.linalg.solve(r[:rank, :rank], r[:rank, rank:])
    combination[np.abs(combination) < 1e-10] = 0.0
    return BaseParameters(independent=pivot[:rank], dependent=pivot[rank:],
                          combination=combination)


def column_scaled_condition(matrix: np.ndarray) -> float:
    """The condition number of a regressor with its columns scaled to unit norm (inf with
    fewer rows than columns)."""
    if matrix.shape[0] < matrix.shape[1]:
        return math.inf
    norms = np.linalg.norm(matrix, axis=0)
    norms[norms == 0.0] = 1.0
    singular = np.linalg.svd(matrix / norms, compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else math.inf


# -- the exciting motion --------------------------------------------------------------------
@dataclass(frozen=True)
class FourierMotion:
    """q_j(t) = q0_j + sum_k a_jk / (w k) sin(w k t) - b_jk / (w k) cos(w k t), w = 2 pi /
    period; a and b (dof, harmonics) rad/s."""

    period: float
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (len(t), dof) at times t (s)."""
        w = 2.0 * np.pi / self.period
        k = np.arange(1, self.a.shape[1] + 1)
        phase = w * np.outer(t, k)  # (N, K)
        sin, cos = np.sin(phase), np.cos(phase)
        q = self.q0 + (sin / (w * k)) @ self.a.T - (cos / (w * k)) @ self.b.T
        qd = cos @ self.a.T + sin @ self.b.T
        qdd = (-sin * w * k) @ self.a.T + (cos * w * k) @ self.b.T
        return q, qd, qdd


def _motion(x: np.ndarray, dof: int, harmonics: int, period: float) -> FourierMotion:
    """The motion of free coefficients x: q0, then a and b without their last harmonic, which
    is chosen so that the motion is at rest at t = 0 (sum a_k = 0, sum k b_k = 0)."""
    q0 = x[:dof]
    free = x[dof:].reshape(2, dof, harmonics - 1)
    a = np.concatenate([free[0], -free[0].sum(axis=1, keepdims=True)], axis=1)
    k = np.arange(1, harmonics)
    b = np.concatenate([free[1], -(free[1] @ k)[:, None] / harmonics], axis=1)
    return FourierMotion(period=period, q0=q0, a=a, b=b)


@dataclass(frozen=True)
class Excitation:
    """An exciting motion, its samples (t, q, qd, qdd) and its base regressor's condition
    number (columns scaled to unit norm)."""

    motion: FourierMotion
    condition: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    peak_torque_use: float
    harmonics: int


def design_excitation(robot: Robot, duration: float, harmonics: int = 5, seed: int = 0,
                      samples: int = 60, max_iterations: int = 60) -> Excitation:
    """An exciting periodic motion of `duration` s (one period), at rest at both ends, with
    the smallest condition number SLSQP finds within the limits (POSITION_MARGIN rad from the
    joint limits, SPEED_MARGIN of qd_max and of ws, TORQUE_MARGIN of the motor bounds)."""
    from scipy.optimize import minimize

    if not (duration > 0 and math.isfinite(duration)):
        raise InputError("excitation", "--duration", duration, "must be a positive number of s")
    if not 2 <= harmonics <= 20:
        raise InputError("excitation", "--harmonics", harmonics, "must be 2 to 20")
    dof, description = robot.dof, robot.description
    base = base_parameters(robot)
    limits = MotorLimits.from_motors(description.motors)
    speed = SPEED_MARGIN * np.minimum(description.qd_max, description.motors.no_load_speed)
    low = np.maximum(description.q_min, -np.pi) + POSITION_MARGIN
    high = np.minimum(description.q_max, np.pi) - POSITION_MARGIN
    t = np.linspace(0.0, duration, samples, endpoint=False)

    def evaluate(x):
        motion = _motion(x, dof, harmonics, duration)
        q, qd, qdd = motion.sample(t)
        return motion, q, qd, qdd

    def objective(x):
        _, q, qd, qdd = evaluate(x)
        stacked = regressor(robot, q, qd, qdd)[:, base.independent]
        return math.log(column_scaled_condition(stacked))

    def constraints(x):
        _, q, qd, qdd = evaluate(x)
        tau = np.array([robot.inverse_dynamics(*row) for row in zip(q, qd, qdd, strict=True)])
        use = limits.usage(tau, qd)
        return np.concatenate([(q - low).ravel(), (high - q).ravel(),
                               (1.0 - (qd / speed) ** 2).ravel(),
                               (TORQUE_MARGIN - np.minimum(use, 10.0)).ravel()])

    rng = np.random.default_rng(seed)
    centre = 0.5 * (low + high)
    best = None
    for _attempt in range(3):
        amplitude = 0.15 * speed[:, None] * np.ones((dof, harmonics - 1))
        x0 = np.concatenate([centre, rng.uniform(-1, 1, (2, dof, harmonics - 1)).ravel()
                             * np.tile(amplitude.ravel(), 2)])
        # start inside the limits: shrink the amplitudes until the constraints hold
        for _ in range(20):
            if np.all(constraints(x0) >= 0):
                break
            x0[dof:] *= 0.5
        solution = minimize(objective, x0, method="SLSQP",
                            constraints=[{"type": "ineq", "fun": constraints}],
                            options={"maxiter": max_iterations, "ftol": 1e-4})
        x = solution.x if np.all(constraints(solution.x) >= -1e-6) else x0
        value = objective(x)
        if best is None or value < best[0]:
            best = (value, x)
    motion = _motion(best[1], dof, harmonics, duration)
    dense = np.linspace(0.0, duration, max(int(round(duration / 0.005)), 200) + 1)
    q, qd, qdd = motion.sample(dense)
    tau = np.array([robot.inverse_dynamics(*row) for row in zip(q, qd, qdd, strict=True)])
    stacked = regressor(robot, q, qd, qdd)[:, base.independent]
    return Excitation(motion=motion, condition=column_scaled_condition(stacked), t=dense, q=q,
                      qd=qd, qdd=qdd, peak_torque_use=float(np.max(limits.usage(tau, qd))),
                      harmonics=harmonics)


def write_excitation(excitation: Excitation, robot_name: str, out: Path,
                     step: float = 0.001) -> list[Path]:
    """excitation.csv (the joint table: t_s, q, qd, qdd), excitation.toml (a scenario that
    follows it under the paper's controller) and excitation.json (the motion and its condition
    number) into folder out."""
    from dlcc.io.output import write_csv, write_json, write_text
    from dlcc.schema.joint_log import TIME_COLUMN, joint_columns, rate_columns

    out.mkdir(parents=True, exist_ok=True)
    dof = excitation.q.shape[1]
    header = [TIME_COLUMN, *joint_columns(dof), *rate_columns(dof)]
    table = np.column_stack([excitation.t, excitation.q, excitation.qd, excitation.qdd])
    csv_path = write_csv(out / "excitation.csv", header, table)
    robot_value = toml_value(robot_name)
    scenario = f"""# An exciting motion for identifying {robot_name} (dlcc excitation): a periodic
# Fourier-series joint motion (Swevers et al. 1997), at rest at both ends, optimised for the
# condition number of the base regressor ({excitation.condition:.4g}, columns scaled) within the
# joint and motor limits. Simulate it (dlcc simulate excitation.toml) or follow it on the real
# arm, log q and the joint torques, then: dlcc identify ROBOT LOG --out DIR.
name = "excitation"
description = "Exciting motion for identification (condition number {excitation.condition:.4g})"
robot = {robot_value}
payload_kg = 0.0
step = {step!r}
error_bound_m = 1.0

[controller]
model_payload = "none"
natural_frequency = 15.0
damping_ratio = 1.0

[trajectory]
type = "table"
file = "excitation.csv"
"""
    toml_path = write_text(out / "excitation.toml", scenario)
    motion = excitation.motion
    json_path = write_json(out / "excitation.json", {
        "robot": robot_name, "condition_number": excitation.condition,
        "period_s": motion.period, "harmonics": excitation.harmonics,
        "q0_rad": motion.q0.tolist(), "a_rad_s": motion.a.tolist(), "b_rad_s": motion.b.tolist(),
        "peak_torque_use": excitation.peak_torque_use,
        "torque_margin": TORQUE_MARGIN, "speed_margin": SPEED_MARGIN,
        "position_margin_rad": POSITION_MARGIN})
    return [csv_path, toml_path, json_path]


# -- logs --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TorqueLog:
    """A log for identification: q, qd, qdd (N, dof) and the joint torques tau (N, dof) N m,
    each after the zero-phase filter; `source` names the file."""

    source: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray


def _butter(t: np.ndarray, cutoff_hz: float, source: str):
    from scipy.signal import butter

    dt = np.diff(t)
    if np.max(dt) - np.min(dt) > 1e-6 * np.mean(dt):
        raise InputError(source, "t_s", float(np.max(dt)), "identification needs a log sampled "
                         "at a constant rate (resample it first)")
    nyquist = 0.5 / float(np.mean(dt))
    if cutoff_hz >= nyquist:
        raise InputError(source, "--cutoff-hz", cutoff_hz, f"must be below the log's Nyquist "
                         f"frequency {nyquist:.4g} Hz")
    return butter(FILTER_ORDER, cutoff_hz / nyquist), float(np.mean(dt))


def filtered_log(source: str, t: np.ndarray, q: np.ndarray, tau: np.ndarray,
                 qd: np.ndarray | None = None, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                 trim_s: float = 0.05) -> TorqueLog:
    """The log a least-squares fit takes: q and tau low-passed by a zero-phase Butterworth
    (scipy.signal.filtfilt, order FILTER_ORDER, cut-off cutoff_hz), qd (where not measured)
    and qdd by central differences of the filtered signals; trim_s s cut at each end (the
    filter's edge), then decimated to DECIMATE_PER_CUTOFF samples per cut-off period."""
    from scipy.signal import filtfilt

    if len(t) < MIN_SAMPLES:
        raise InputError(source, "rows", len(t), f"too short a log: identification needs at "
                         f"least {MIN_SAMPLES} samples")
    for name, values in (("q", q), ("tau", tau), ("qd", qd)):
        if values is not None and not np.all(np.isfinite(values)):
            row = int(np.argmax(~np.all(np.isfinite(values), axis=1)))
            raise InputError(source, f"row {row + 1}", name, "holds a value that is not finite "
                             "(NaN or inf)")
    (b, a), dt = _butter(t, cutoff_hz, source)
    pad = min(3 * max(len(a), len(b)), len(t) - 1)
    q_f = filtfilt(b, a, q, axis=0, padlen=pad)
    qd_f = np.gradient(q_f, dt, axis=0) if qd is None else filtfilt(b, a, qd, axis=0, padlen=pad)
    qdd_f = np.gradient(qd_f, dt, axis=0)
    tau_f = filtfilt(b, a, tau, axis=0, padlen=pad)
    keep = (t >= t[0] + trim_s) & (t <= t[-1] - trim_s)
    # decimated to DECIMATE_PER_CUTOFF samples per period of the cut-off: the filtered
    # signals hold nothing faster, and fewer rows make the same fit
    every = max(1, int(1.0 / (DECIMATE_PER_CUTOFF * cutoff_hz * dt)))
    keep &= np.arange(len(t)) % every == 0
    if np.sum(keep) < MIN_SAMPLES:
        raise InputError(source, "rows", len(t), f"too short a log: identification needs at "
                         f"least {MIN_SAMPLES} samples after {trim_s:g} s trimmed at each end")
    return TorqueLog(source=source, t=t[keep], q=q_f[keep], qd=qd_f[keep], qdd=qdd_f[keep],
                     tau=tau_f[keep])


def read_torque_log(path: str | Path, dof: int, cutoff_hz: float = DEFAULT_CUTOFF_HZ
                    ) -> TorqueLog:
    """A log from a dlcc run folder (timeseries.csv: q, qd and the applied torque) or a
    measured joint-log CSV with torque columns (t_s, q1_rad ..., tau1_nm ...; qd1_rad_s ...
    optional), filtered (`filtered_log`)."""
    from dlcc.schema.joint_log import load_joint_log, torque_columns

    path = Path(path)
    if path.is_dir():
        from dlcc.io.rundir import read_table
        from dlcc.simulation.run_record import SCHEMA

        series = path / SCHEMA.tables[0]
        if not series.is_file():
            raise InputError(path, "LOG", str(path), "a folder must be a dlcc simulate run "
                             "(with timeseries.csv)")
        table, header = read_table(series)
        count = sum(1 for name in header if name.startswith("q") and name.endswith("_rad")
                    and name[1:-4].isdigit())
        if count != dof:
            raise InputError(series, "header", count, f"a log of a {count}-joint arm; the "
                             f"robot has {dof} joints")
        column = {name: i for i, name in enumerate(header)}

        def columns(pattern: str) -> np.ndarray:
            return table[:, [column[pattern.format(j + 1)] for j in range(dof)]]

        # dlcc's plants hold row i's applied torque over [t_i, t_i+1]: the central difference
        # of qd at t_i spans the torques of rows i-1 and i, so their mean is the torque it sees
        tau = columns("tau_applied{}_nm")
        tau[1:] = 0.5 * (tau[1:] + tau[:-1])
        return filtered_log(str(series), table[:, column["t_s"]], columns("q{}_rad"), tau,
                            columns("qd{}_rad_s"), cutoff_hz)
    log = load_joint_log(path, dof, torques=True, exact=True)
    if log.tau is None:
        raise InputError(path, "line 1 (header)", "", "identification needs the joint torques: "
                         f"columns {', '.join(torque_columns(dof))} (N m)")
    return filtered_log(str(path), log.t, log.q, log.tau, log.qd, cutoff_hz)


# -- identification --------------------------------------------------------------------------
def _pseudo_inertia(body: np.ndarray) -> np.ndarray:
    m, h = body[0], body[1:4]
    ixx, ixy, iyy, ixz, iyz, izz = body[4:]
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    out = np.zeros((4, 4))
    out[:3, :3], out[:3, 3], out[3, :3], out[3, 3] = sigma, h, h, m
    return out


def _body_of(pseudo: np.ndarray) -> np.ndarray:
    sigma, h, m = pseudo[:3, :3], pseudo[:3, 3], pseudo[3, 3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array([m, *h, inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2],
                     inertia[1, 2], inertia[2, 2]])


def _log_cholesky(body: np.ndarray) -> np.ndarray:
    """theta (10,) of a body: J = U U^T, U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23,
    t2], [0, 0, e^d3, t3], [0, 0, 0, 1]] (Rucker and Wensing 2022)."""
    pseudo = _pseudo_inertia(body)
    scale = max(np.trace(pseudo), 1e-12)
    pseudo = pseudo + 1e-9 * scale * np.eye(4)  # a point mass's J is only semidefinite
    flip = np.eye(4)[::-1]
    upper = flip @ np.linalg.cholesky(flip @ pseudo @ flip) @ flip
    alpha = math.log(upper[3, 3])
    u = upper / upper[3, 3]
    return np.array([alpha, math.log(u[0, 0]), math.log(u[1, 1]), math.log(u[2, 2]),
                     u[0, 1], u[1, 2], u[0, 2], u[0, 3], u[1, 3], u[2, 3]])


def _body_of_theta(theta: np.ndarray) -> np.ndarray:
    alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3 = theta
    upper = math.exp(alpha) * np.array([[math.exp(d1), s12, s13, t1],
                                        [0.0, math.exp(d2), s23, t2],
                                        [0.0, 0.0, math.exp(d3), t3],
                                        [0.0, 0.0, 0.0, 1.0]])
    return _body_of(upper @ upper.T)


def is_physical(body: np.ndarray, tolerance: float = 0.0) -> bool:
    """Whether 10 inertial parameters are a rigid body's: the pseudo-inertia is positive
    definite (positive mass, inertia about the centre of mass with the triangle inequalities)."""
    return bool(np.min(np.linalg.eigvalsh(_pseudo_inertia(body))) > -tolerance)


def residual_lag(residual: np.ndarray, counts: list[int], dof: int) -> int:
    """The Newey-West lag (samples) for residuals (rows sample by sample, joint fastest; logs
    of `counts` samples one after the other): twice the first lag at which their
    autocorrelation, the mean over joints and logs, falls below AUTOCORRELATION_FLOOR (the
    Bartlett weights fall linearly, so twice the span keeps most of it), at most a quarter of
    the shortest log."""
    logs = np.split(residual.reshape(-1, dof), np.cumsum(counts)[:-1])
    longest = max(1, min(counts) // 4)
    power = [np.sum(r**2, axis=0) + 1e-300 for r in logs]
    for lag in range(1, longest + 1):
        correlation = np.mean([np.sum(r[lag:] * r[:-lag], axis=0) / p
                               for r, p in zip(logs, power, strict=True)])
        if correlation < AUTOCORRELATION_FLOOR:
            return min(2 * lag, longest)
    return longest


def long_run_meat(rows: np.ndarray, residual: np.ndarray, counts: list[int], dof: int,
                  lag: int) -> np.ndarray:
    """The Newey-West estimate of the scores' long-run covariance (the sandwich's meat, which
    is rows^T rows for white unit-variance residuals): per log, the scores g_t = sum_j
    A_tj r_tj, then sum_l (1 - l / (lag + 1)) (G_l + G_l^T), G_l = sum_t g_t g_(t-l)^T."""
    scores = (rows * residual[:, None]).reshape(-1, dof, rows.shape[1]).sum(axis=1)
    meat = np.zeros((rows.shape[1], rows.shape[1]))
    for g in np.split(scores, np.cumsum(counts)[:-1]):
        meat += g.T @ g
        for step in range(1, min(lag, len(g) - 1) + 1):
            cross = g[step:].T @ g[:-step]
            meat += (1.0 - step / (lag + 1)) * (cross + cross.T)
    return meat


@dataclass(frozen=True, eq=False)
class IdentifyResult(ResultView):
    """What `dlcc identify` found: the base parameters (their combinations, least-squares
    values, standard errors and covariance), the physically consistent parameters (every
    body's and drive's, with their standard errors and whether the data fixed them), the
    residual RMS per joint and the base regressor's condition number."""

    robot: str
    robot_file: str
    logs: tuple[str, ...]
    names: tuple[str, ...]  # parameter_names(dof)
    base_names: tuple[str, ...]  # each base parameter as its combination
    base_values: np.ndarray
    base_errors: np.ndarray
    base_covariance: np.ndarray
    values: np.ndarray  # the physically consistent parameters p (as names)
    errors: np.ndarray  # their standard errors (posterior)
    prior: np.ndarray
    covariance: np.ndarray  # of values (posterior, linearised)
    identified: np.ndarray  # bool per value: SE below IDENTIFIED_SHARE of its prior's
    residual_rms: np.ndarray  # N m per joint, of the consistent solution
    noise_rms: np.ndarray  # N m per joint, of the unconstrained base fit
    condition: float
    samples: int
    cutoff_hz: float
    se_lag: int = 0  # the Newey-West lag (samples) of the standard errors; 0: white residuals
    provenance: dict[str, Any] = field(default_factory=dict)

    @property
    def dof(self) -> int:
        return len(self.residual_rms)

    def headline(self) -> dict[str, Any]:
        """The numbers that say what it found."""
        return {"robot": self.robot, "base_parameters": len(self.base_values),
                "condition_number": self.condition,
                "residual_rms_nm": tuple(float(v) for v in self.residual_rms)}

    def rows(self) -> list[dict[str, Any]]:
        """One row per parameter."""
        return [{"parameter": name, "value": float(v), "standard_error": float(e),
                 "prior": float(p), "identified": bool(i)}
                for name, v, e, p, i in zip(self.names, self.values, self.errors, self.prior,
                                            self.identified, strict=True)]

    def masses(self) -> np.ndarray:
        """The identified link masses (kg)."""
        return self.values[0:10 * self.dof:10]

    def as_dict(self) -> dict[str, Any]:
        """identify.json's record."""
        return {
            "robot": self.robot, "robot_file": self.robot_file, "logs": list(self.logs),
            "samples": self.samples, "cutoff_hz": self.cutoff_hz,
            "filter": f"zero-phase Butterworth (scipy.signal.filtfilt), order {FILTER_ORDER}",
            "condition_number": self.condition, "condition_limit": MAX_CONDITION,
            "coulomb_speed_rad_s": COULOMB_SPEED,
            "rows_left_out_below_rad_s": MIN_SPEED,
            "standard_errors": f"Newey-West (Bartlett weights), lag {self.se_lag} samples",
            "standard_error_lag": self.se_lag,
            "base_parameters": [{"combination": n, "value": float(v), "standard_error": float(e)}
                                for n, v, e in zip(self.base_names, self.base_values,
                                                   self.base_errors, strict=True)],
            "base_covariance": self.base_covariance.tolist(),
            "parameters": self.rows(),
            "covariance": self.covariance.tolist(),
            "residual_rms_nm": self.residual_rms.tolist(),
            "base_fit_residual_rms_nm": self.noise_rms.tolist(),
            **self.provenance,
        }

    @classmethod
    def from_dict(cls, record: dict, source: str = "<record>") -> IdentifyResult:
        """An IdentifyResult from identify.json's record."""
        try:
            parameters = record["parameters"]
            base = record["base_parameters"]
            return cls(
                robot=record["robot"], robot_file=record["robot_file"],
                logs=tuple(record["logs"]),
                names=tuple(p["parameter"] for p in parameters),
                base_names=tuple(b["combination"] for b in base),
                base_values=np.array([b["value"] for b in base], dtype=float),
                base_errors=np.array([b["standard_error"] for b in base], dtype=float),
                base_covariance=np.array(record["base_covariance"], dtype=float),
                values=np.array([p["value"] for p in parameters], dtype=float),
                errors=np.array([p["standard_error"] for p in parameters], dtype=float),
                prior=np.array([p["prior"] for p in parameters], dtype=float),
                covariance=np.array(record["covariance"], dtype=float),
                identified=np.array([p["identified"] for p in parameters], dtype=bool),
                residual_rms=np.array(record["residual_rms_nm"], dtype=float),
                noise_rms=np.array(record["base_fit_residual_rms_nm"], dtype=float),
                condition=float(record["condition_number"]), samples=int(record["samples"]),
                cutoff_hz=float(record["cutoff_hz"]),
                se_lag=int(record.get("standard_error_lag", 0)),
                provenance={k: record[k] for k in ("dlcc_version",) if k in record})
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(source, str(exc), None, "not a dlcc identify record") from None

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """identify.json and identified.toml into folder (no figures)."""
        from dlcc.io.output import write_json, write_result_folder, write_text

        def write(stage: Path) -> list[Path]:
            return [write_json(stage / IDENTIFY_RECORD, self.as_dict()),
                    write_text(stage / IDENTIFIED_ROBOT, identified_toml(self))]
        return write_result_folder(Path(folder), write, self.figures, plots)

    @classmethod
    def load(cls, folder: str | Path) -> IdentifyResult:
        """The result `dlcc identify` wrote into folder."""
        from dlcc.io.rundir import read_result_json

        path = Path(folder) / IDENTIFY_RECORD
        return cls.from_dict(read_result_json(path), str(path))

    def figures(self) -> list:
        """The one figure: each base parameter, identified with its standard error, against
        the given robot's value (identified.png)."""
        return [("identified.png", self.plot)]

    def plot(self, ax=None):
        """Each base parameter identified (with 2 SE) against the given robot's, a figure
        (dlcc.plots.identified_figure; into `ax`, an Axes or a Figure, where given)."""
        from dlcc import plots

        robot = load_robot(self.robot_file)
        given = base_parameters(robot).matrix @ self.prior
        return plotted(plots.identified_figure, self, given, ax=ax)

    def conclusion(self) -> str:
        """What the logs fixed, in plain words, one paragraph."""
        fixed = int(np.count_nonzero(self.identified))
        worst = int(np.argmax(self.residual_rms))
        return (f"The logs fix {len(self.base_values)} combinations of the {len(self.names)} "
                f"parameters (condition number {self.condition:.3g}); {fixed} parameters are "
                f"identified on their own, the rest stay near the given robot's values (its "
                f"prior). The consistent model explains the torques to "
                f"{self.residual_rms[worst]:.3g} N m RMS at worst (joint {worst + 1}); a DLCC "
                "of the identified arm carries the uncertainty of these values (see "
                "write_uncertainty_study).")

    def describe(self, folder: str | Path | None = None) -> str:
        """The result as text: the condition number, masses and drives with their standard
        errors, the residuals, and where the files are."""
        dof = self.dof
        lines = [f"identified {self.robot} from {len(self.logs)} log(s), {self.samples} "
                 f"samples: {len(self.base_values)} base parameters of {len(self.names)}, "
                 f"condition number {self.condition:.4g}"]
        for j in range(dof):
            m, e = self.values[10 * j], self.errors[10 * j]
            arm = self.values[10 * dof + j]
            fv, fc = self.values[11 * dof + j], self.values[12 * dof + j]
            se = self.errors
            lines.append(f"  joint {j + 1}: mass {m:.4g} +- {e:.2g} kg"
                         f"{'' if self.identified[10 * j] else ' (prior)'}, armature {arm:.4g} "
                         f"+- {se[10 * dof + j]:.2g} kg m^2, viscous {fv:.4g} +- "
                         f"{se[11 * dof + j]:.2g} N m s/rad, Coulomb {fc:.4g} +- "
                         f"{se[12 * dof + j]:.2g} N m")
        lines.append("  residual torque RMS per joint: "
                     + ", ".join(f"{v:.3g}" for v in self.residual_rms) + " N m")
        if folder is not None:
            lines.append(f"written to {folder}/ ({IDENTIFIED_ROBOT}: --set "
                         f"robot=\"{Path(folder) / IDENTIFIED_ROBOT}\")")
        return "\n".join(lines)


def identify(robot: Robot | str | Path, logs: list[str | Path] | list[TorqueLog],
             cutoff_hz: float = DEFAULT_CUTOFF_HZ, max_condition: float = MAX_CONDITION
             ) -> IdentifyResult:
    """Identify the robot's inertial parameters, armature and friction from logs (run folders,
    joint-log CSVs with torques, or TorqueLogs): base parameters by weighted least squares,
    then the physically consistent solution nearest the data with the robot as prior."""
    from scipy.optimize import least_squares

    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    dof = robot.dof
    if not logs:
        raise InputError("identify", "LOG", [], "needs at least one log")
    loaded = [log if isinstance(log, TorqueLog) else read_torque_log(log, dof, cutoff_hz)
              for log in logs]
    for log in loaded:
        if log.q.shape[1] != dof:
            raise InputError(log.source, "joints", log.q.shape[1], f"the robot has {dof}")
    stacked = np.vstack([regressor(robot, log.q, log.qd, log.qdd) for log in loaded])
    tau = np.concatenate([log.tau.ravel() for log in loaded])
    names = parameter_names(dof)
    base = base_parameters(robot)
    base_w = stacked[:, base.independent]
    # the rows of joint j while it moves slower than MIN_SPEED are left out (weight 0): there
    # the Coulomb term's tanh and a real drive's dry friction (stiction, MuJoCo's frictionloss
    # constraint) part ways, a model error that would bias every parameter
    kept = (np.abs(np.concatenate([log.qd.ravel() for log in loaded])) >= MIN_SPEED) * 1.0
    condition = column_scaled_condition(base_w[kept > 0])
    sources = ", ".join(log.source for log in loaded)
    if np.linalg.matrix_rank(base_w[kept > 0]) < base_w.shape[1] or condition > max_condition:
        raise InputError(sources, "condition number", f"{condition:.4g}",
                         f"the log does not excite the arm enough to identify it (at most "
                         f"{max_condition:g}; follow an exciting motion: dlcc excitation)")
    # weighted least squares on the base parameters (rows of joint j weighted by 1 / s_j)
    joint_of_row = np.tile(np.arange(dof), len(tau) // dof)
    beta0, *_ = np.linalg.lstsq(base_w * kept[:, None], tau * kept, rcond=None)

    def rms(residual: np.ndarray) -> np.ndarray:  # per joint, over the rows kept
        used = np.maximum(kept.reshape(-1, dof).sum(axis=0), 1.0)
        return np.sqrt(np.sum((residual * kept).reshape(-1, dof) ** 2, axis=0) / used)

    spread = rms(tau - base_w @ beta0)
    spread = np.maximum(spread, 1e-6 * max(float(np.max(spread)), 1e-12))
    weight = kept / spread[joint_of_row]
    a_base = base_w * weight[:, None]
    beta, *_ = np.linalg.lstsq(a_base, tau * weight, rcond=None)
    # standard errors robust to correlated residuals (Newey-West, Bartlett weights, the lag
    # from the residuals' own autocorrelation): the filtered noise and any model error (MuJoCo's
    # frictionloss against the tanh Coulomb term) are not white
    counts = [len(log.t) for log in loaded]
    base_residual = (tau - base_w @ beta) * weight
    lag = residual_lag(base_residual, counts, dof)
    bread = np.linalg.inv(a_base.T @ a_base)
    base_cov = bread @ long_run_meat(a_base, base_residual, counts, dof, lag) @ bread
    noise_rms = rms(tau - base_w @ beta)

    # the physically consistent solution: log-Cholesky bodies, drives >= 0, prior as MAP
    prior = prior_parameters(robot)
    prior_std = PRIOR_SHARE * prior_scales(robot, prior)
    # the weighted rows compressed by a QR decomposition: |A p - b|^2 = |R p - Q^T b|^2 +
    # a constant, so the fit iterates on a (13 dof)-row R instead of the log's rows
    orthogonal, a_full = np.linalg.qr(stacked * weight[:, None])
    b_full = orthogonal.T @ (tau * weight)

    def unpack(x):
        bodies = [_body_of_theta(x[10 * j:10 * j + 10]) for j in range(dof)]
        return np.concatenate([*bodies, x[10 * dof:]])

    def residuals(x):
        p = unpack(x)
        return np.concatenate([a_full @ p - b_full, (p - prior) / prior_std])

    def jacobian(x):
        # dp/dx: the drives' identity, each body's 10 x 10 block by central differences of
        # the log-Cholesky map (cheap, exact to ~1e-8), then the chain rule through A
        derivative = np.eye(13 * dof)
        for j in range(dof):
            theta = x[10 * j:10 * j + 10]
            for k in range(10):
                step = np.zeros(10)
                step[k] = 1e-6
                derivative[10 * j:10 * j + 10, 10 * j + k] = (
                    _body_of_theta(theta + step) - _body_of_theta(theta - step)) / 2e-6
        return np.vstack([a_full @ derivative, derivative / prior_std[:, None]])

    x0 = np.concatenate([*[_log_cholesky(prior[10 * j:10 * j + 10]) for j in range(dof)],
                         np.maximum(prior[10 * dof:], 0.0)])
    lower = np.concatenate([np.full(10 * dof, -np.inf), np.zeros(3 * dof)])
    solution = least_squares(residuals, x0, jac=jacobian,
                             bounds=(lower, np.full(13 * dof, np.inf)), method="trf",
                             ftol=FIT_TOLERANCE, max_nfev=100 * len(x0))
    values = unpack(solution.x)
    prior_precision = np.diag(1.0 / prior_std**2)
    inverse = np.linalg.inv(a_full.T @ a_full + prior_precision)
    meat = long_run_meat(stacked * weight[:, None], (tau - stacked @ values) * weight, counts,
                         dof, lag)
    covariance = inverse @ (meat + prior_precision) @ inverse
    errors = np.sqrt(np.diag(covariance))
    residual_rms = rms(tau - stacked @ values)
    from dlcc import __version__

    return IdentifyResult(
        robot=robot.name, robot_file=robot_reference(robot.description),
        logs=tuple(log.source for log in loaded), names=tuple(names),
        base_names=tuple(base.describe(names)), base_values=beta,
        base_errors=np.sqrt(np.diag(base_cov)), base_covariance=base_cov, values=values,
        errors=errors, prior=prior, covariance=covariance,
        identified=errors < IDENTIFIED_SHARE * prior_std, residual_rms=residual_rms,
        noise_rms=noise_rms, condition=condition, samples=len(tau) // dof, se_lag=lag,
        cutoff_hz=cutoff_hz, provenance={"dlcc_version": __version__})


def predict_torques(robot: Robot, values: np.ndarray, q: np.ndarray, qd: np.ndarray,
                    qdd: np.ndarray) -> np.ndarray:
    """The torques (N, dof) N m the parameters `values` predict at samples q, qd, qdd."""
    return (regressor(robot, q, qd, qdd) @ values).reshape(len(np.atleast_2d(q)), robot.dof)


# -- the identified robot file ---------------------------------------------------------------
def _own_body(robot: Robot, values: np.ndarray, j: int) -> pin.Inertia:
    """Body j's identified inertia in its joint's frame, less what the robot file adds to it
    (the tool's own body, on the tool's joint): what the file's link or body holds."""
    description = robot.description
    if description.links:
        from dlcc.dynamics.rigid_body import _dh_fixed

        link = description.links[j]
        own = _dh_fixed(link).act(pin.Inertia(link.mass, link.com, link.inertia))
    else:
        body = description.bodies[j]
        own = pin.Inertia(body.mass, np.array(body.com), np.array(body.inertia))
    added = (robot.model.inertias[j + 1].toDynamicParameters() - own.toDynamicParameters())
    return pin.Inertia.FromDynamicParameters(values[10 * j:10 * j + 10] - added)


def _link_values(robot: Robot, values: np.ndarray, j: int):
    """Link j's mass, centre of mass and inertia about it, in its DH frame for a DH robot
    and in its joint's frame for a URDF arm (as each file gives them), from the body's
    identified parameters in the joint frame (the tool's own body taken off the last one)."""
    from dlcc.dynamics.rigid_body import _dh_fixed

    body = _own_body(robot, values, j)
    if robot.description.links:
        body = _dh_fixed(robot.description.links[j]).actInv(body)
    return float(body.mass), np.array(body.lever), np.array(body.inertia)


def _fmt(value: float) -> str:
    return repr(float(value))


def _vector(values) -> str:
    return "[" + ", ".join(_fmt(v) for v in values) + "]"


def _mark(result: IdentifyResult, index: int, unit: str) -> str:
    state = "identified" if result.identified[index] else "prior (not identifiable alone)"
    return f"{state}, SE {result.errors[index]:.3g} {unit}"


def _header(result: IdentifyResult, description, kind: str) -> list[str]:
    """An identified robot file's opening comment and its name, description and source."""
    q = toml_value
    name = description.name.removeprefix(catalog.PREFIX)
    return [f"# {description.name}, identified by dlcc identify from {len(result.logs)} "
            "log(s)", f"# ({', '.join(result.logs)}): every {kind}'s mass, centre of mass and "
            "inertia, the armature and", "# the motors' friction are identified values (or, "
            "where the data leave them free, the", "# given robot's, marked prior), each with "
            "its standard error (SE). Condition number", f"# {result.condition:.4g}; residual "
            "torque RMS per joint " + ", ".join(f"{v:.3g}" for v in result.residual_rms)
            + " N m.",
            f"name = {q(name + '-identified')}",
            f"description = {q(description.description + ' (identified)')}",
            f"source = {q('dlcc identify of ' + result.robot_file + ': ' + description.source)}",
            f"gravity = {_vector(description.gravity)}"]


def _friction_lines(result: IdentifyResult, key_of: Callable[[str], str]) -> list[str]:
    """The identified viscous and Coulomb friction, each marked (keys as key_of names)."""
    dof, lines = result.dof, []
    for key, offset, unit in (("viscous_friction", 11, "N m s/rad"),
                              ("coulomb_friction", 12, "N m")):
        column = result.values[offset * dof:(offset + 1) * dof]
        notes = "; ".join(f"j{j + 1} {_mark(result, offset * dof + j, unit)}"
                          for j in range(dof))
        lines += [f"# {key}: {notes}", f"{key_of(key)} = {_vector(column)}"]
    return lines


def _tool_lines(description) -> list[str]:
    """The [tool] table: the tool frame and the tool's own body, as the robot has them."""
    tool, tb = description.tool, description.tool_body
    lines = ["", "[tool]", f"translation = {_vector(tool[:3, 3])}",
             f"rpy = {_vector(pin.rpy.matrixToRpy(tool[:3, :3]))}"]
    if tb.mass > 0 or np.any(tb.inertia):
        lines += [f"mass = {_fmt(tb.mass)}", f"com = {_vector(tb.com)}",
                  f"inertia = [{', '.join(_vector(row) for row in tb.inertia)}]"]
    return lines


def _inertial_lines(result: IdentifyResult, robot: Robot, j: int) -> list[str]:
    """Link j's identified mass, centre of mass, armature and inertia, each marked."""
    mass, com, inertia = _link_values(robot, result.values, j)
    base, dof = 10 * j, robot.dof
    return [f"mass = {_fmt(mass)}   # {_mark(result, base, 'kg')}",
            "# com from m c = ("
            + ", ".join(_mark(result, base + k, "kg m") for k in (1, 2, 3)) + ")",
            f"com = {_vector(com)}",
            f"armature = {_fmt(result.values[10 * dof + j])}   # "
            f"{_mark(result, 10 * dof + j, 'kg m^2')}",
            "# inertia about the com, from the joint-frame inertia ("
            + ", ".join(f"{n} {_mark(result, base + k, 'kg m^2')}"
                        for k, n in zip(range(4, 10), INERTIAL_NAMES[4:], strict=True))
            + ")",
            f"inertia = [{', '.join(_vector(row) for row in inertia)}]"]


def identified_toml(result: IdentifyResult) -> str:
    """The identified robot as a TOML robot file (the given one's format): its links' mass,
    centre of mass and inertia, armature, and the motors' friction replaced by the identified
    values, each marked identified (or left to the prior) with its standard error; for a URDF
    arm, a URDF robot file (`_urdf_identified_toml`)."""
    robot = load_robot(result.robot_file)
    if is_urdf_robot(result.robot_file):
        return _urdf_identified_toml(result, robot)
    description = robot.description
    motors = description.motors
    lines = [*_header(result, description, "link"), "", "[motors]",
             f"stall_torque = {_vector(motors.stall_torque)}",
             f"no_load_speed = {_vector(motors.no_load_speed)}"]
    if motors.continuous_torque is not None:
        lines.append(f"continuous_torque = {_vector(motors.continuous_torque)}")
    lines += [*_friction_lines(result, str), *_tool_lines(description)]
    for j, link in enumerate(description.links):
        lines += ["", "[[links]]", f"a = {_fmt(link.a)}", f"alpha = {_fmt(link.alpha)}",
                  f"d = {_fmt(link.d)}", f"theta_offset = {_fmt(link.theta_offset)}",
                  f"q_min = {_fmt(description.q_min[j])}", f"q_max = {_fmt(description.q_max[j])}",
                  f"qd_max = {_fmt(description.qd_max[j])}", *_inertial_lines(result, robot, j)]
    return "\n".join(lines) + "\n"


def _urdf_identified_toml(result: IdentifyResult, robot: Robot) -> str:
    """The identified URDF arm as a URDF robot file: `urdf` names the given arm's URDF (its
    catalog name, or the .urdf's absolute path), its choices (tip, locked joints, motors)
    kept, and each body's mass, centre of mass and inertia (in its joint's frame), armature
    and the motors' friction set to the identified values, marked as identify marks them;
    the values a given URDF robot file set, and that identify does not, are kept."""
    description = robot.description
    target, motors = urdf_source(result.robot_file)
    q = toml_value
    lines = [*_header(result, description, "body"), f"{URDF_FILE_KEY} = {q(target)}",
             f"tip = {q(description.tool_parent)}", f"motors = {q(motors)}"]
    if description.locked_joints:
        lines.append("locked_joints = { " + ", ".join(
            f"{q(name)} = {_fmt(value)}" for name, value in description.locked_joints.items())
            + " }")
    written = re.compile(r"(links\[\d+\]\.(mass|com|inertia|armature|joint)|motors\.(viscous|"
                         r"coulomb)_friction|tip|locked_joints|motors|tool(\..*)?|gravity)")
    kept = {path: value for path, value in urdf_file_values(result.robot_file).items()
            if not written.fullmatch(path)}
    if kept:
        lines.append("# set by the given robot file, kept")
        lines += [f"{q(path)} = {toml_value(value)}" for path, value in kept.items()]
    lines += [*_friction_lines(result, lambda key: q(f"motors.{key}")),
              *_tool_lines(description)]
    for j, body in enumerate(description.bodies):
        lines += ["", "[[links]]", f"joint = {q(body.joint)}", *_inertial_lines(result, robot, j)]
    return "\n".join(lines) + "\n"


# -- the DLCC with its identification uncertainty --------------------------------------------
def posterior_draws(result: IdentifyResult, samples: int, seed: int = 0) -> np.ndarray:
    """`samples` parameter vectors (samples, 13 dof) drawn from the identification's
    uncertainty: the base parameters from their normal (base_covariance), each draw carried
    to every parameter by the prior-weighted least change (the directions the data cannot see
    stay at the identified values, which do not change the dynamics); a negative drive term is
    taken as 0 (friction and armature are >= 0), a draw whose bodies are not rigid bodies is
    drawn again."""
    robot = load_robot(result.robot_file)
    dof = robot.dof
    matrix = base_parameters(robot).matrix
    weights = np.diag(prior_scales(robot, result.prior) ** 2)
    lift = weights @ matrix.T @ np.linalg.inv(matrix @ weights @ matrix.T)
    chol = np.linalg.cholesky(result.base_covariance)
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(samples):
        for _attempt in range(1000):
            draw = result.values + lift @ (chol @ rng.standard_normal(len(result.base_values)))
            draw[10 * dof:] = np.maximum(draw[10 * dof:], 0.0)
            if all(is_physical(draw[10 * j:10 * j + 10]) for j in range(dof)):
                break
        else:
            raise InputError(result.robot_file, "base_covariance", "",
                             "no physically consistent draw in 1000 tries")
        draws.append(draw)
    return np.array(draws)


def sample_robots(result: IdentifyResult, samples: int, out: Path, seed: int = 0) -> list[Path]:
    """`samples` robot files of `posterior_draws`, written as out/robot_NNN.toml."""
    from dataclasses import replace

    from dlcc.io.output import write_text

    out.mkdir(parents=True, exist_ok=True)
    return [write_text(out / f"robot_{i:03d}.toml", identified_toml(replace(result, values=d)))
            for i, d in enumerate(posterior_draws(result, samples, seed))]


def write_uncertainty_study(result: IdentifyResult, identify_dir: Path, scenario: str,
                            samples: int = 20, seed: int = 0) -> Path:
    """A study file (identify_dir/uncertainty.toml) of the scenario's DLCC over `samples`
    robots drawn from the identification's posterior (`sample_robots`, in identify_dir/
    samples/): a grid over those robot files, so each point is one Monte Carlo draw with every
    parameter's correlation kept (the study's own monte-carlo type draws each parameter
    alone, which the strongly correlated identified parameters do not allow)."""
    from dlcc.io.output import write_text

    paths = sample_robots(result, samples, identify_dir / "samples", seed)
    values = ", ".join(toml_value(str(p.resolve())) for p in paths)
    text = f"""# The DLCC of {scenario} with the identification's uncertainty: {samples} robots
# drawn from the posterior of dlcc identify (identify.json's covariance, seed {seed}).
name = "identified-uncertainty"
description = {toml_value(f"DLCC of {scenario} over {samples} draws of the identified robot")}
scenario = {toml_value(scenario)}
type = "grid"
compute = "capacity"

[[parameters]]
name = "posterior draw"
path = "robot"
values = [{values}]
"""
    return write_text(identify_dir / "uncertainty.toml", text)


def capacity_interval(study, level: float = 0.9) -> tuple[float, float, float]:
    """The median DLCC (kg) of a finished uncertainty study and its central `level` interval."""
    capacities = np.array([p.measures["dlcc_kg"] for p in study.points
                           if p.computed and p.measures.get("dlcc_kg") is not None], dtype=float)
    if len(capacities) == 0:
        raise InputError("study", "points", len(study.points), "no point found a DLCC")
    tail = 50.0 * (1.0 - level)
    low, mid, high = np.percentile(capacities, [tail, 50.0, 100.0 - tail])
    return float(mid), float(low), float(high)
