"""Robot-level uncertainty: noisy sensing, noisy actuation, a differential drive.

The paper's conclusion names what it left out, the real world's uncertainties;
these are the simplest honest models of them, each off by default:

- **Observation noise**: the poses a controller sees are the true ones plus
  Gaussian noise, σ_pos on x and y (m) and σ_θ on θ (rad), drawn per (run seed,
  observing robot, observation tick, observed robot).
- **Actuator noise**: the (v, ω) world applies get Gaussian noise, σ_v (m/s) and
  σ_ω (rad/s), drawn per (run seed, robot, tick).
- **Differential drive**: with a wheel base L (m) and a top wheel speed w_max
  (m/s), the wheels' speeds v ∓ ωL/2 saturate at ±w_max, as on a real robot, and
  (v, ω) is what the saturated wheels give: v = (v_r + v_l)/2, ω = (v_r − v_l)/L.

Every draw is a hash of its keys (as the network faults' are, faults.py), so a
noisy run is reproducible bit for bit, distributed or in-process. The stop rule
and the metrics use the true poses; only the controllers see the noisy ones.
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from swarm.model.kinematics import Pose, wrap_angle

if TYPE_CHECKING:  # numpy is imported where it is used (the CLI imports this module)
    import numpy as np

_SCALE = 1.0 / 2**64


@dataclass(frozen=True)
class NoiseSpec:
    """σ of the observation noise (``pose_sigma_m``, ``heading_sigma_rad``) and of the
    actuator noise (``v_sigma_mps``, ``omega_sigma_radps``); zero: none."""

    pose_sigma_m: float = 0.0
    heading_sigma_rad: float = 0.0
    v_sigma_mps: float = 0.0
    omega_sigma_radps: float = 0.0

    @property
    def observes(self) -> bool:
        """Whether controllers see noisy poses."""
        return self.pose_sigma_m > 0 or self.heading_sigma_rad > 0

    @property
    def actuates(self) -> bool:
        """Whether applied commands are noisy."""
        return self.v_sigma_mps > 0 or self.omega_sigma_radps > 0


@dataclass(frozen=True)
class DiffDrive:
    """A differential drive: ``wheel_base_m`` L, ``max_wheel_speed_mps`` per wheel."""

    wheel_base_m: float
    max_wheel_speed_mps: float

    def limit(self, v: float, omega: float) -> tuple[float, float]:
        """(v m/s, ω rad/s) after each wheel's speed v ∓ ωL/2 saturates at ±w_max."""
        half, top = omega * self.wheel_base_m / 2, self.max_wheel_speed_mps
        left = max(-top, min(top, v - half))
        right = max(-top, min(top, v + half))
        return (left + right) / 2, (right - left) / self.wheel_base_m

    def limit_each(self, v: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`limit` of every row (arrays), each bit for bit as alone."""
        import numpy as np

        half, top = omega * self.wheel_base_m / 2, self.max_wheel_speed_mps
        left, right = v - half, v + half
        left = np.where(left < top, left, top)  # min(top, ·), then max(-top, ·)
        left = np.where(left > -top, left, -top)
        right = np.where(right < top, right, top)
        right = np.where(right > -top, right, -top)
        return (left + right) / 2, (right - left) / self.wheel_base_m


def normals(*key: object) -> tuple[float, float, float]:
    """Three independent standard normal draws for ``key`` (Box–Muller on a hash)."""
    digest = hashlib.blake2b("/".join(map(str, key)).encode(), digest_size=32).digest()
    u1, u2, u3, u4 = (v * _SCALE for v in struct.unpack("<4Q", digest))
    r1 = math.sqrt(-2.0 * math.log(1.0 - u1))
    r2 = math.sqrt(-2.0 * math.log(1.0 - u3))
    return (r1 * math.cos(2 * math.pi * u2), r1 * math.sin(2 * math.pi * u2),
            r2 * math.cos(2 * math.pi * u4))


def observe(poses: Mapping[str, Pose], observer: str, tick: int, seed: int,
            spec: NoiseSpec) -> dict[str, Pose]:
    """The poses ``observer`` sees at observation ``tick``: true ones plus noise."""
    out: dict[str, Pose] = {}
    for robot, (x, y, theta) in poses.items():
        nx, ny, nt = normals(seed, "obs", observer, tick, robot)
        out[robot] = (x + spec.pose_sigma_m * nx, y + spec.pose_sigma_m * ny,
                      wrap_angle(theta + spec.heading_sigma_rad * nt))
    return out


def actuate(robot: str, tick: int, v: float, omega: float, seed: int,
            spec: NoiseSpec) -> tuple[float, float]:
    """The (v m/s, ω rad/s) the motors give for the commanded ones at ``tick``."""
    nv, nw, _ = normals(seed, "act", robot, tick)
    return v + spec.v_sigma_mps * nv, omega + spec.omega_sigma_radps * nw
