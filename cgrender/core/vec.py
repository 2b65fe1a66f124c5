"""Small @njit vector helpers on scalars and 3-tuples (kept in registers by Numba)."""
from __future__ import annotations

import math

from .jit import jit_inline


@jit_inline
def cross3(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@jit_inline
def normalize3(x, y, z):
    """(x, y, z) / |(x, y, z)|; the zero vector stays zero."""
    n = math.sqrt(x * x + y * y + z * z)
    if n > 0.0:
        inv = 1.0 / n
        return x * inv, y * inv, z * inv
    return 0.0, 0.0, 0.0
