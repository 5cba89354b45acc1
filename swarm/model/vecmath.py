"""Element-wise maths over float64 arrays that equals the scalar ``math`` code bit for bit.

The batch kernels (:mod:`swarm.model.apf_batch`, world's step) compute with numpy
only what IEEE 754 rounds exactly, the same operations in the same order as the
per-robot code: ``+ − × ÷``, comparisons, ``min``/``max`` spelt as the scalar code
spells them, ``copysign``, ``floor``, and the remainder of ``wrap_angle`` (numpy's
float ``remainder`` is CPython's ``float %``: ``fmod``, then the same sign fix-up).
A row of an N-row array is then the row computed alone, and the per-robot result.

What is not exactly rounded goes through ``math`` per element here: ``sin``,
``cos``, ``atan2``, ``hypot``, ``pow``. numpy's own may differ in the last bit
from libm's (its SIMD paths: SVML on AVX-512 machines), and ``math.hypot`` is
CPython's own algorithm, neither libm's ``hypot`` nor ``sqrt(dx² + dy²)`` (measured
on this project's machine, AVX2: ``np.hypot`` differed from ``math.hypot`` in 0.6 %
of a million random pairs, ``sqrt(dx² + dy²)`` in 16 %, ``x * x * x`` from ``x ** 3``
in 26 %, each by one ulp; numpy's ``sin``, ``cos``, ``arctan2`` and ``power(x, 3)``
agreed with ``math`` there, but need not on another machine). A map over a list of
floats costs ≈ 0.1 µs an element: at 10,000 robots, a millisecond a function.
"""

from __future__ import annotations

import math

import numpy as np

#: 2π as ``wrap_angle`` spells it.
TWO_PI = 2.0 * math.pi


def _each(fn: object, *arrays: np.ndarray) -> np.ndarray:
    n = len(arrays[0])
    return np.fromiter(map(fn, *(a.tolist() for a in arrays)), np.float64, n)  # type: ignore[call-overload]  # numpy's stubs do not take a map of floats


def sin(a: np.ndarray) -> np.ndarray:
    """``math.sin`` of each element."""
    return _each(math.sin, a)


def cos(a: np.ndarray) -> np.ndarray:
    """``math.cos`` of each element."""
    return _each(math.cos, a)


def atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``math.atan2(y, x)`` of each pair."""
    return _each(math.atan2, y, x)


def hypot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``math.hypot(x, y)`` of each pair."""
    return _each(math.hypot, x, y)


def cube(a: np.ndarray) -> np.ndarray:
    """``a ** 3`` of each element as Python computes it (libm's ``pow``)."""
    return _each(pow, a, np.full(len(a), 3.0))


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """:func:`swarm.model.kinematics.wrap_angle` of each element, to [-π, π)."""
    out: np.ndarray = np.remainder(a + math.pi, TWO_PI) - math.pi
    return out


def saturate(omega: np.ndarray, limit: float) -> np.ndarray:
    """``copysign(min(abs(ω), limit), ω)`` of each element (``limit`` > 0)."""
    mag = np.abs(omega)
    out: np.ndarray = np.copysign(np.where(limit < mag, limit, mag), omega)
    return out
