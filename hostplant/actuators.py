"""Actuators: what turns the held inputs into wheel torques, as linear drive matrices (A, B).

- ``ideal``: the inputs are the wheel torques (T1, T2) in N·m and reach the wheels unchanged.
- ``dcmotor``: the inputs are PWM duties (d1, d2) in [−1, 1] of the supply voltage. Per wheel k,
  ``L·di_k/dt = d_k·V − R·i_k − Ke·N·ω_k`` and ``T_k = N·Kt·i_k − f·ω_k`` (ω_k the wheel speed).
  With L = 0 the current is algebraic, ``i_k = (d_k·V − Ke·N·ω_k)/R``. The motor rotor inertia is
  taken as lumped into the robot's m and I (b1, b2); the gearbox is lossless.

- ``wheels``: the inputs are the wheel speeds (ω_R, ω_L) in rad/s, imposed on the body
  (eq. 6 inverted: v = r·(ω_R + ω_L)/2, ω = r·(ω_R − ω_L)/(2b)), held until the next change.
  For the rig against real servo boards: the robot follows the speeds the boards measure, so
  no drive model (and no torque) is involved; :meth:`WheelSpeedActuator.body_speeds` gives the
  jump of (v, ω) the plant applies at each change.

All are linear in the drive state, so :mod:`hostplant.dynamics` integrates them exactly.
Wheel index: 1 = right, 2 = left; ``u1 = T1 + T2``, ``u2 = T1 − T2``.
"""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

from hostplant.dynamics import (
    IDIST,
    II1,
    II2,
    IPHI,
    ITH1,
    ITH2,
    IV,
    IW,
    N_INPUTS,
    N_STATES,
    FloatMatrix,
)
from hostplant.params import MotorParams, RobotParams

ActuatorName = Literal["ideal", "dcmotor", "wheels"]
#: The drive models a user picks (``run.actuator``); ``wheels`` is the rig's own, for real boards.
ACTUATORS: tuple[str, ...] = ("ideal", "dcmotor")
ALL_ACTUATORS: tuple[str, ...] = (*ACTUATORS, "wheels")


class Actuator(Protocol):
    """The interface the plant needs from an actuator model."""

    name: str

    def matrices(self) -> tuple[FloatMatrix, FloatMatrix]:
        """(A, B) of the drive ``z' = A z + B u`` in the state order of hostplant.dynamics."""
        ...

    def torques(self, z: list[float], u1: float, u2: float) -> tuple[float, float]:
        """Torques (T1, T2) reaching the wheels, N·m."""
        ...

    def currents(self, z: list[float], u1: float, u2: float) -> tuple[float, float]:
        """Armature currents (i1, i2), A (0 for the ideal actuator)."""
        ...


def _kinematic_rows(a: FloatMatrix, robot: RobotParams) -> None:
    """φ' = ω and the wheel angles θ1' = (v + b·ω)/r, θ2' = (v − b·ω)/r (eq. 6)."""
    a[IPHI, IW] = 1.0
    a[ITH1, IV] = 1.0 / robot.r
    a[ITH1, IW] = robot.b / robot.r
    a[ITH2, IV] = 1.0 / robot.r
    a[ITH2, IW] = -robot.b / robot.r
    a[IDIST, IV] = 1.0  # distance within the step, for the pose quadrature


def wheel_speeds(v: float, omega: float, robot: RobotParams) -> tuple[float, float]:
    """(ω_R, ω_L) in rad/s of the body speeds v, ω (eq. 6)."""
    return (v + robot.b * omega) / robot.r, (v - robot.b * omega) / robot.r


def _wheel_speeds(z: list[float], robot: RobotParams) -> tuple[float, float]:
    return wheel_speeds(z[IV], z[IW], robot)


class IdealActuator:
    """Applied wheel torque = commanded torque (inputs are T1, T2)."""

    name = "ideal"

    def __init__(self, robot: RobotParams) -> None:
        self.robot = robot

    def matrices(self) -> tuple[FloatMatrix, FloatMatrix]:
        a = np.zeros((N_STATES, N_STATES))
        b = np.zeros((N_STATES, N_INPUTS))
        _kinematic_rows(a, self.robot)
        b[IV] = (self.robot.b1, self.robot.b1)
        b[IW] = (self.robot.b2, -self.robot.b2)
        return a, b

    def torques(self, z: list[float], u1: float, u2: float) -> tuple[float, float]:
        return u1, u2

    def currents(self, z: list[float], u1: float, u2: float) -> tuple[float, float]:
        return 0.0, 0.0


class DCMotorActuator:
    """Armature-controlled DC gearmotor per wheel (inputs are duties d1, d2)."""

    name = "dcmotor"

    def __init__(self, robot: RobotParams, motor: MotorParams) -> None:
        self.robot = robot
        self.motor = motor

    def matrices(self) -> tuple[FloatMatrix, FloatMatrix]:
        rb, mp = self.robot, self.motor
        a = np.zeros((N_STATES, N_STATES))
        b = np.zeros((N_STATES, N_INPUTS))
        _kinematic_rows(a, rb)
        n_kt = mp.gear_ratio * mp.kt
        emf = mp.ke * mp.gear_ratio  # V per rad/s of wheel speed
        if mp.inductance > 0.0:
            # T_k = N·Kt·i_k − f·ω_k;  v' = b1·(T1 + T2), ω' = b2·(T1 − T2)
            a[IV, II1] = a[IV, II2] = rb.b1 * n_kt
            a[IV, IV] = -rb.b1 * mp.friction * 2.0 / rb.r
            a[IW, II1] = rb.b2 * n_kt
            a[IW, II2] = -rb.b2 * n_kt
            a[IW, IW] = -rb.b2 * mp.friction * 2.0 * rb.b / rb.r
            inv_l = 1.0 / mp.inductance
            for row, sign in ((II1, 1.0), (II2, -1.0)):
                a[row, row] = -mp.resistance * inv_l
                a[row, IV] = -emf * inv_l / rb.r
                a[row, IW] = -sign * emf * inv_l * rb.b / rb.r
            b[II1, 0] = b[II2, 1] = mp.supply_voltage * inv_l
        else:
            # i algebraic: T_k = (N·Kt·V/R)·d_k − (N·Kt·Ke·N/R + f)·ω_k
            gain = n_kt * mp.supply_voltage / mp.resistance
            damping = n_kt * emf / mp.resistance + mp.friction
            a[IV, IV] = -rb.b1 * damping * 2.0 / rb.r
            a[IW, IW] = -rb.b2 * damping * 2.0 * rb.b / rb.r
            b[IV] = (rb.b1 * gain, rb.b1 * gain)
            b[IW] = (rb.b2 * gain, -rb.b2 * gain)
        return a, b

    def currents(self, z: list[float], u1: float, u2: float) -> tuple[float, float]:
        mp = self.motor
        if mp.inductance > 0.0:
            return z[II1], z[II2]
        w1, w2 = _wheel_speeds(z, self.robot)
        emf = mp.ke * mp.gear_ratio
        return (
            (u1 * mp.supply_voltage - emf * w1) / mp.resistance,
            (u2 * mp.supply_voltage - emf * w2) / mp.resistance,
        )

    def torques(self, z: list[float], u1: float, u2: float) -> tuple[float, float]:
        mp = self.motor
        i1, i2 = self.currents(z, u1, u2)
        w1, w2 = _wheel_speeds(z, self.robot)
        n_kt = mp.gear_ratio * mp.kt
        return n_kt * i1 - mp.friction * w1, n_kt * i2 - mp.friction * w2


class WheelSpeedActuator:
    """Wheel speeds imposed (inputs ω_R, ω_L in rad/s): v and ω are held between changes."""

    name = "wheels"

    def __init__(self, robot: RobotParams) -> None:
        self.robot = robot

    def matrices(self) -> tuple[FloatMatrix, FloatMatrix]:
        a = np.zeros((N_STATES, N_STATES))
        _kinematic_rows(a, self.robot)  # v' = ω' = 0: the speeds change only by body_speeds
        return a, np.zeros((N_STATES, N_INPUTS))

    def body_speeds(self, w_right: float, w_left: float) -> tuple[float, float]:
        """(v, ω) of the body for these wheel speeds (eq. 6 inverted)."""
        r, b = self.robot.r, self.robot.b
        return r * (w_right + w_left) / 2.0, r * (w_right - w_left) / (2.0 * b)

    def torques(self, z: list[float], u1: float, u2: float) -> tuple[float, float]:
        """Not modelled: the real boards apply them (NaN, so no figure pretends otherwise)."""
        return float("nan"), float("nan")

    def currents(self, z: list[float], u1: float, u2: float) -> tuple[float, float]:
        return float("nan"), float("nan")


def make_actuator(name: str, robot: RobotParams, motor: MotorParams) -> Actuator:
    """The actuator model called ``name`` (one of :data:`ALL_ACTUATORS`)."""
    if name == "ideal":
        return IdealActuator(robot)
    if name == "dcmotor":
        return DCMotorActuator(robot, motor)
    if name == "wheels":
        return WheelSpeedActuator(robot)
    raise ValueError(f"actuator: must be one of {', '.join(ALL_ACTUATORS)}; got {name!r}")
