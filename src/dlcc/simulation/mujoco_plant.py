"""A MuJoCo simulation of a robot arm driven by speed-limited motors (the "experiment" plant).

The plant is the robot's exact MuJoCo model (`dlcc.simulation.mjcf.compile_exact`: the published
inertial values, payload and rotor armature included), integrated by MuJoCo with RK4 at a fixed
physics timestep. A torque command is held over a control interval; at the start of every
physics step it is clipped to the motor bounds of Eqs. 22-23 at the current joint speeds and
written to the actuators (one motor of gear 1 per joint, so ctrl is the joint torque). Optional
drive losses: viscous friction (N m s/rad, MuJoCo joint damping), Coulomb friction (N m, MuJoCo
frictionloss, a soft constraint) and armature (kg m^2, replacing the robot's own).
"""

from __future__ import annotations

import mujoco
import numpy as np

from dlcc.control.motors import MotorLimits
from dlcc.dynamics.rigid_body import RigidBodyModel
from dlcc.errors import InputError
from dlcc.simulation.mjcf import TOOL_SITE, JointFriction, compile_exact

STEP_TOLERANCE = 1e-9  # relative slack when checking that dt is a whole number of timesteps


class MujocoPlant:
    """MuJoCo model of `robot` under motor limits; state q (rad), qd (rad/s), torques in N m."""

    def __init__(self, robot: RigidBodyModel, limits: MotorLimits, timestep: float = 1e-3,
                 viscous: np.ndarray | None = None, coulomb: np.ndarray | None = None,
                 armature: np.ndarray | None = None, *, joint_limits: bool = True):
        self.dof = robot.model.nv
        self.friction = JointFriction.of(self.dof, viscous, coulomb, armature)
        self.limits = limits
        self.timestep = float(timestep)
        self.model = compile_exact(robot, self.friction, timestep=self.timestep,
                                   integrator="RK4", joint_limits=joint_limits)
        self.data = mujoco.MjData(self.model)
        self._probe = mujoco.MjData(self.model)  # for mass_matrix / bias: keeps the state
        self._site = self.model.site(TOOL_SITE).id
        self._mass = np.zeros((self.model.nv, self.model.nv))
        self.reset(np.zeros(self.dof), np.zeros(self.dof))

    @property
    def time(self) -> float:
        """Simulated time since the last reset, s."""
        return float(self.data.time)

    def _state(self, name: str, values: np.ndarray) -> np.ndarray:
        array = np.asarray(values, dtype=float)
        if array.shape != (self.dof,) or not np.all(np.isfinite(array)):
            raise InputError("MujocoPlant", name, values, f"needs {self.dof} finite values")
        return array

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Set the joint state (rad, rad/s), time 0 and zero command."""
        q, qd = self._state("q", q), self._state("qd", qd)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q
        self.data.qvel[:] = qd
        mujoco.mj_forward(self.model, self.data)

    def steps_per(self, dt: float) -> int:
        """Number of physics timesteps in an interval dt (s); ValueError unless a whole number."""
        ratio = float(dt) / self.timestep
        count = round(ratio)
        if count < 1 or abs(ratio - count) > STEP_TOLERANCE * count:
            raise InputError("MujocoPlant.step", "dt", dt, "must be a positive whole multiple "
                             f"of the physics timestep {self.timestep!r} s")
        return count

    def step(self, tau_command: np.ndarray,
             dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hold a torque command (N m) for dt (s); returns q, qd and the first applied torque."""
        count = self.steps_per(dt)
        command = self._state("tau_command", tau_command)
        model, data, saturate = self.model, self.data, self.limits.saturate
        first = saturate(command, data.qvel)
        data.ctrl[:] = first
        mujoco.mj_step(model, data)
        for _ in range(count - 1):
            data.ctrl[:] = saturate(command, data.qvel)
            mujoco.mj_step(model, data)
        return data.qpos.copy(), data.qvel.copy(), first

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current joint positions (rad) and speeds (rad/s), copies."""
        return self.data.qpos.copy(), self.data.qvel.copy()

    def tool_position(self) -> np.ndarray:
        """Tool point of the current state in the base frame, (3,) m."""
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self._site].copy()

    def _probe_at(self, q: np.ndarray, qd: np.ndarray) -> mujoco.MjData:
        probe = self._probe
        probe.qpos[:] = self._state("q", q)
        probe.qvel[:] = self._state("qd", qd)
        probe.ctrl[:] = 0.0
        mujoco.mj_forward(self.model, probe)
        return probe

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo's joint-space inertia matrix at q (armature included), (dof, dof) kg m^2."""
        probe = self._probe_at(q, np.zeros(self.dof))
        mujoco.mj_fullM(self.model, probe, self._mass)
        return self._mass.copy()

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """MuJoCo's C(q, qd) qd + G(q) (qfrc_bias; friction excluded), (dof,) N m."""
        return self._probe_at(q, qd).qfrc_bias.copy()
