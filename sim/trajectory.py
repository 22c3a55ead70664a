"""The gripper's motion after closing: load, lift, shake and hold, one sample per time step.

The motion is the same for every grasp up to the grasp pose: a world translation
offset d(t) (lift along +z, shake translations along world axes) and a rotation
vector r(t) in the gripper frame (shake rotations about its axes through the grasp
centre). The hand's pose at step k is ``(R0 exp(r_k), p0 + d_k)`` for a grasp pose
``(R0, p0)``, its linear velocity d'_k (world) and its angular velocity r'_k (gripper
frame, MuJoCo's convention for a free joint).

>>> from graspq.sim.protocol import Protocol
>>> m = motion(Protocol(shake_axes=("z",), lift_time=0.1, hold_time=0.0, shake_frequency=10.0))
>>> bool(np.isclose(m.offset[-1, 2], 0.10)), str(m.phase[0]), str(m.phase[-1])
(True, 'load', 'shake')
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .protocol import Protocol

AXES = {"x": 0, "y": 1, "z": 2, "rx": 0, "ry": 1, "rz": 2}


@dataclass(frozen=True)
class Motion:
    """Per step (K of them): offset (K, 3) and velocity (K, 3) in the world, rotation
    vector (K, 3) and angular velocity (K, 3) in the gripper frame, phase name (K,)."""

    offset: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    phase: np.ndarray


def minimum_jerk(t: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """s(t) from 0 to 1 in time T with zero speed and acceleration at both ends, and s'(t)."""
    tau = np.clip(t / T, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5, (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T


def cycles(t: np.ndarray, amplitude: float, frequency: float) -> tuple[np.ndarray, np.ndarray]:
    """A (1 - cos 2 pi f t) / 2 and its derivative: rest to peak A and back, once per cycle."""
    w = 2 * np.pi * frequency
    return amplitude * (1 - np.cos(w * t)) / 2, amplitude * w * np.sin(w * t) / 2


def motion(p: Protocol) -> Motion:
    dt = p.timestep
    n = int(round(p.load_time / dt))
    blocks = [("load", np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))]
    n = max(int(round(p.lift_time / dt)), 1)
    t = dt * np.arange(1, n + 1)
    s, ds = minimum_jerk(t, p.lift_time)
    lift = np.zeros((n, 3))
    lift[:, 2] = p.lift_height * s
    vel = np.zeros((n, 3))
    vel[:, 2] = p.lift_height * ds
    blocks.append(("lift", lift, vel, np.zeros((n, 3)), np.zeros((n, 3))))
    top = lift[-1].copy()
    n = max(int(round(p.shake_time / dt)), 1)
    t = dt * np.arange(1, n + 1)
    for axis in p.shake_axes:
        rotating = axis.startswith("r")
        x, dx = cycles(t, p.shake_angle if rotating else p.shake_amplitude, p.shake_frequency)
        off, vel, rot, om = np.tile(top, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        (rot if rotating else off)[:, AXES[axis]] += x
        (om if rotating else vel)[:, AXES[axis]] = dx
        blocks.append(("shake", off, vel, rot, om))
    n = int(round(p.hold_time / dt))
    blocks.append(("hold", np.tile(top, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))))
    return Motion(*(np.concatenate([b[i] for b in blocks]) for i in range(1, 5)),
                  np.concatenate([np.full(len(b[1]), b[0]) for b in blocks]))
