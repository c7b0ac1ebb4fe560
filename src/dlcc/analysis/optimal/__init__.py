"""The optimal-control DLCC: the heaviest payload any motion can carry between two rest poses.

The classical DLCC problem (Wang and Ravani; Korayem and Nikoobin; Wang, Timoszyk and Bobrow)
makes the payload m a decision variable and optimises the motion itself:

    maximise m  over q(t), U(t), m >= 0
    subject to  M(q, m) qdd + h(q, qd, m) = U               (the arm with the payload)
                U_min(qd) <= U <= U_max(qd)                  (Eqs. 22-23, speed dependent)
                q_min <= q <= q_max,  |qd| <= qd_max         (the robot's joint limits)
                q(0) = q_start, q(T) = q_goal, qd(0) = qd(T) = 0, held at both ends

between the scenario's start and goal joint poses (its IK'd goals) in its duration T. No
controller and no trajectory is given: the number bounds what any control law along any motion
carries on that arm with those motors if it tracks exactly, i.e. starts and ends held at rest
at the exact end poses. A closed loop need not (its DLCC allows the error bound): it may lag
and sag instead of holding the payload at an end pose, and a joint moving against its torque
has more than its stall torque (Eqs. 22-23), so a law may exceed this bound by using the error
allowance (paper-ptp: pid-fl tuned carries 6.952 kg against the 6.668 kg holding capacity at
its start pose, which is the optimum there).

Transcription (`solve`) on N equal intervals, in one of three forms. Hermite-Simpson
collocation in inverse-dynamics form (the default): q and qd at the nodes, on each interval the
acceleration quadratic through its start, midpoint and end values (q exactly piecewise quartic,
Simpson's defects exact), the torque by the symbolic RNEA at the ends, midpoint and quarter
points of every interval. Constant accelerations ("collocation"): the acceleration constant on
each interval (q piecewise quadratic), the torque at both ends of every interval. Multiple
shooting: the torque U constant on each interval (scaled by the stall
torque), the state advanced by `rk4_steps` RK4 steps of the symbolic ABA. Both run on
dlcc.dynamics.symbolic (Pinocchio's own algorithms on CasADi symbols, the payload's mass a
symbol and its shape the scenario's `[payload]`); the torque bounds are imposed with the speed
at both ends of every interval (the bound is linear in the speed), the joint limits at the
nodes, and the holding torques g(q_start), g(q_goal) inside [-Us, Us] (the arm rests there
before and after the motion). IPOPT solves it (MUMPS), warm started from the scenario's own
motion at its inverse-dynamics capacity. Variants: `path="fixed"` keeps the scenario's joint
path (the straight joint line of a point-to-point motion) and optimises only its time scaling
s(t) (collocation on s); `objective="time"` minimises the duration T for a given payload.

Checks (`optimal_capacity`): mesh refinement, the same problem at N, 2N, 4N ... intervals,
each warm started from the one before, until the optimum moves less than MESH_TOLERANCE
(`converged`) or after `refinements` doublings; the torque limits on the continuous motion
(`continuous_check`: the transcription's interpolant sampled densely, its RNEA torque against
the speed-dependent bound, and the payloads that motion fits everywhere); the
inverse-dynamics ("perfect tracking") capacity of the scenario's own motion, which the optimum
must not fall below (`inverse_dynamics_capacity`: the torque of a fixed motion is affine in the
payload's mass, so the largest mass is a closed-form minimum over samples and joints); and a
replay of the optimal motion, as a sampled joint table, through dlcc's closed loop (the FL law
knowing the load, a step of at most 1 ms on the table's samples), reporting the largest
torque-bound violation and tracking error; the holding capacities at the two end poses, which
the optimum cannot exceed. IPOPT's outcome is an `OptimalStatus`; only a solved problem has a
payload.

The package: `bounds` (the closed-form capacities of a fixed motion and at rest),
`transcription` (the Opti problems and their mesh refinement), `replays` (the closed-loop
replay) and `result` (`OptimalResult` and `optimal_capacity`).
"""

from __future__ import annotations

from dlcc.analysis.optimal.bounds import (  # _unit_payload: for the tests
    InverseDynamicsCapacity,
    holding_capacity,
    inverse_dynamics_capacity,
    motion_capacity,
    prepared_motion_duration,
    torque_affine_in_mass,
)
from dlcc.analysis.optimal.bounds import _unit_payload as _unit_payload
from dlcc.analysis.optimal.record import OPTIMAL_SAMPLES
from dlcc.analysis.optimal.replays import Replay, replay, replay_scenario
from dlcc.analysis.optimal.result import (
    REFERENCE_SAMPLES,
    OptimalResult,
    capacity_text,
    load_optimal,
    optimal_capacity,
)
from dlcc.analysis.optimal.transcription import (
    CHECK_SAMPLES,
    DEFAULT_INTERVALS,
    DEFAULT_REFINEMENTS,
    DENSE_ARRAYS,
    DENSE_STEP_S,
    HESSIANS,
    IPOPT_STATUS,
    MAX_INTERVALS,
    MESH_TOLERANCE,
    OBJECTIVES,
    PATHS,
    REST_SPEED,
    TRANSCRIPTIONS,
    OptimalSolution,
    SolverSettings,
    continuous_check,
    hermite_simpson_motion,
    mesh_converged,
    optimal_status,
    solve,
)

__all__ = [
    "CHECK_SAMPLES", "DEFAULT_INTERVALS", "DEFAULT_REFINEMENTS", "DENSE_ARRAYS", "DENSE_STEP_S",
    "HESSIANS", "IPOPT_STATUS", "MAX_INTERVALS", "MESH_TOLERANCE", "OBJECTIVES",
    "OPTIMAL_SAMPLES", "PATHS", "REFERENCE_SAMPLES", "REST_SPEED", "TRANSCRIPTIONS",
    "InverseDynamicsCapacity", "OptimalResult", "OptimalSolution", "Replay", "SolverSettings",
    "capacity_text", "continuous_check", "hermite_simpson_motion", "holding_capacity",
    "inverse_dynamics_capacity", "load_optimal", "mesh_converged", "motion_capacity",
    "optimal_capacity", "optimal_status", "prepared_motion_duration", "replay",
    "replay_scenario", "solve", "torque_affine_in_mass",
]
