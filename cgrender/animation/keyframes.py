"""Keyframe tracks: values as functions of time, for scalars, vectors and rotations.

A track is a list of keys ``(t_i, v_i)`` with strictly increasing times and an
interpolation rule.  In scene files (docs/scene-format.md) a track is written
``{keys: [[t0, v0], [t1, v1], ...], interpolation: step|linear|cubic}`` wherever a number,
a vector or a whole rotation is expected.

Time
----
Key times are in **seconds**.  A sequence rendered at ``animation.fps`` frames per second
(default 24) shows frame ``k`` at ``t = k / fps``.

Out-of-range times clamp: before the first key a track holds the first value, after the
last key the last value (constant extrapolation; no overshoot outside the keys' span).

Scalars and vectors (:class:`Track`)
------------------------------------
Vectors are interpolated component by component (which is right for positions, colours,
intensities, scales); for ``t_i <= t < t_{i+1}``, ``h = t_{i+1} - t_i``, ``u = (t - t_i) / h``:

``step``    v(t) = v_i   (the last key at or before t; at t = t_i exactly the key v_i)
``linear``  v(t) = (1 - u) v_i + u v_{i+1}
``cubic``   Catmull-Rom, as a cubic Hermite segment with knots at the key times::

                v(t) = h00(u) v_i + h10(u) h m_i + h01(u) v_{i+1} + h11(u) h m_{i+1}
                h00 = 2u^3 - 3u^2 + 1    h10 = u^3 - 2u^2 + u
                h01 = -2u^3 + 3u^2       h11 = u^3 - u^2

            with slopes s_i = (v_{i+1} - v_i) / (t_{i+1} - t_i) and tangents

                m_i = ((t_{i+1} - t_i) s_{i-1} + (t_i - t_{i-1}) s_i) / (t_{i+1} - t_{i-1})

            (for evenly spaced keys m_i = (v_{i+1} - v_{i-1}) / (t_{i+1} - t_{i-1}), the
            classic Catmull-Rom tangent).  End condition: the end tangents are the chord
            slopes of the end segments, m_0 = s_0 and m_{n-1} = s_{n-2} (as if a phantom
            key continued the end segment in a straight line), so a two-key cubic track
            is exactly linear.  The curve passes through every key and is C1.

Rotations (:class:`RotationTrack`)
----------------------------------
Rotations are unit quaternions ``(w, x, y, z)`` interpolated on the unit sphere, never per
Euler component.  Consecutive keys are put in the same hemisphere (q and -q are the same
rotation), so each segment takes the shorter arc: keys must be less than 180 degrees apart
to spin the long way round (add intermediate keys for a full turn).

``step``    q_i
``linear``  slerp(q_i, q_{i+1}, u)  -- constant angular velocity within the segment
``cubic``   Catmull-Rom on the sphere: the Barry-Goldman pyramid of the Catmull-Rom
            spline with every linear interpolation replaced by slerp (parameters outside
            [0, 1] extrapolate along the great circle)::

                A_j = slerp(q_j, q_{j+1}, (t - t_j) / (t_{j+1} - t_j))     j = i-1, i, i+1
                B_j = slerp(A_j, A_{j+1}, (t - t_j) / (t_{j+2} - t_j))     j = i-1, i
                q(t) = slerp(B_{i-1}, B_i, u)

            End condition as for scalars: a phantom key before the first
            (t_{-1} = 2 t_0 - t_1, q_{-1} = slerp(q_0, q_1, -1)) and after the last.  For
            rotations about one fixed axis this is exactly the scalar cubic of the angle.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import quaternion as Q

__all__ = ["INTERPOLATIONS", "Track", "RotationTrack", "slerp", "quat_canonical_chain"]

INTERPOLATIONS = ("step", "linear", "cubic")


def _check_times(times) -> np.ndarray:
    t = np.asarray(times, np.float64).reshape(-1)
    if t.size == 0:
        raise ValueError("a track needs at least one key")
    if not np.isfinite(t).all():
        raise ValueError("key times must be finite")
    if t.size > 1 and not (np.diff(t) > 0).all():
        raise ValueError("key times must be strictly increasing")
    return t


def _check_interp(interpolation: str) -> str:
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"unknown interpolation {interpolation!r}; choose from "
                         f"{', '.join(INTERPOLATIONS)}")
    return interpolation


def _segment(times: np.ndarray, t: float) -> tuple[int, float]:
    """(i, u): t lies in [t_i, t_{i+1}) at fraction u; requires t0 <= t < t_last."""
    i = int(np.searchsorted(times, t, side="right")) - 1
    h = times[i + 1] - times[i]
    return i, (t - times[i]) / h


# ---------------------------------------------------------------- scalars and vectors

@dataclass(frozen=True, eq=False)
class Track:
    """A keyframed scalar or vector.

    times : (n,) float64, strictly increasing, seconds
    values : (n, d) float64 (a scalar track has d = 1)
    interpolation : "step" | "linear" | "cubic"
    scalar : bool -- evaluate to a float instead of a (d,) array
    """

    times: np.ndarray
    values: np.ndarray
    interpolation: str = "linear"
    scalar: bool = False

    def __post_init__(self):
        t = _check_times(self.times)
        v = np.asarray(self.values, np.float64)
        if v.ndim == 1:
            v = v[:, None]
        if v.ndim != 2 or v.shape[0] != t.size:
            raise ValueError(f"expected {t.size} values, got an array of shape {v.shape}")
        _check_interp(self.interpolation)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "_tangents", self._compute_tangents(t, v))

    @staticmethod
    def _compute_tangents(t: np.ndarray, v: np.ndarray) -> np.ndarray:
        n = t.size
        m = np.zeros_like(v)
        if n < 2:
            return m
        dt = np.diff(t)[:, None]
        s = np.diff(v, axis=0) / dt                   # slope of each segment
        m[0] = s[0]
        m[-1] = s[-1]
        if n > 2:
            m[1:-1] = (dt[1:] * s[:-1] + dt[:-1] * s[1:]) / (dt[1:] + dt[:-1])
        return m

    @property
    def time_range(self) -> tuple[float, float]:
        return float(self.times[0]), float(self.times[-1])

    def __call__(self, t: float):
        out = self._eval(float(t))
        return float(out[0]) if self.scalar else out

    def _eval(self, t: float) -> np.ndarray:
        times, v = self.times, self.values
        if t <= times[0]:
            return v[0].copy()
        if t >= times[-1]:
            return v[-1].copy()
        i, u = _segment(times, t)
        if self.interpolation == "step":
            return v[i].copy()
        if self.interpolation == "linear":
            return (1.0 - u) * v[i] + u * v[i + 1]
        h = times[i + 1] - times[i]
        m = self._tangents
        u2 = u * u
        u3 = u2 * u
        return ((2 * u3 - 3 * u2 + 1) * v[i] + (u3 - 2 * u2 + u) * h * m[i]
                + (-2 * u3 + 3 * u2) * v[i + 1] + (u3 - u2) * h * m[i + 1])


# ---------------------------------------------------------------- rotations

def slerp(q0, q1, u: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions (w, x, y, z), any real u.

    slerp(q0, q1, u) = q0 (q0^-1 q1)^u: u = 0 gives q0, u = 1 gives q1, other u extrapolate
    along the same great circle.  No hemisphere flip is done here (callers align signs);
    nearly equal quaternions fall back to normalised lerp.
    """
    q0 = np.asarray(q0, np.float64)
    q1 = np.asarray(q1, np.float64)
    d = float(np.clip(np.dot(q0, q1), -1.0, 1.0))
    theta = np.arccos(d)
    if theta < 1e-8:
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    s = np.sin(theta)
    q = (np.sin((1.0 - u) * theta) / s) * q0 + (np.sin(u * theta) / s) * q1
    return q / np.linalg.norm(q)


def quat_canonical_chain(quats) -> np.ndarray:
    """Unit quaternions (n, 4) with signs flipped so consecutive ones have dot >= 0."""
    q = np.array(quats, np.float64).reshape(-1, 4)
    norms = np.linalg.norm(q, axis=1)
    if (norms == 0.0).any() or not np.isfinite(q).all():
        raise ValueError("rotation keys must be finite nonzero quaternions")
    q /= norms[:, None]
    for i in range(1, q.shape[0]):
        if np.dot(q[i - 1], q[i]) < 0.0:
            q[i] = -q[i]
    return q


@dataclass(frozen=True, eq=False)
class RotationTrack:
    """A keyframed rotation.

    times : (n,) float64, strictly increasing, seconds
    quats : (n, 4) float64 unit quaternions (w, x, y, z); signs are aligned on
        construction so every segment takes the shorter arc
    interpolation : "step" | "linear" (slerp) | "cubic" (Catmull-Rom with slerp)
    Evaluating gives a (4,) unit quaternion.
    """

    times: np.ndarray
    quats: np.ndarray
    interpolation: str = "linear"

    def __post_init__(self):
        t = _check_times(self.times)
        q = quat_canonical_chain(self.quats)
        if q.shape[0] != t.size:
            raise ValueError(f"expected {t.size} quaternions, got {q.shape[0]}")
        _check_interp(self.interpolation)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "quats", q)

    @classmethod
    def from_matrices(cls, times, matrices, interpolation: str = "linear") -> RotationTrack:
        """A track from (n, 3, 3) or (n, 4, 4) rotation matrices (column vectors)."""
        m = np.asarray(matrices, np.float64)
        return cls(times, Q.from_matrix(m[:, :3, :3]), interpolation)

    def matrix(self, t: float) -> np.ndarray:
        """The rotation at time t as a (4, 4) float64 matrix."""
        out = np.eye(4)
        out[:3, :3] = Q.to_matrix(self(t))
        return out

    @property
    def time_range(self) -> tuple[float, float]:
        return float(self.times[0]), float(self.times[-1])

    def _key(self, j: int) -> tuple[float, np.ndarray]:
        """Key j, with phantom keys continuing the end segments for j = -1 and j = n."""
        t, q = self.times, self.quats
        n = t.size
        if j < 0:
            return 2 * t[0] - t[1], slerp(q[0], q[1], -1.0)
        if j >= n:
            return 2 * t[-1] - t[-2], slerp(q[-2], q[-1], 2.0)
        return t[j], q[j]

    def __call__(self, t: float) -> np.ndarray:
        t = float(t)
        times, q = self.times, self.quats
        if t <= times[0]:
            return q[0].copy()
        if t >= times[-1]:
            return q[-1].copy()
        i, u = _segment(times, t)
        if self.interpolation == "step":
            return q[i].copy()
        if self.interpolation == "linear":
            return slerp(q[i], q[i + 1], u)
        (ta, qa), (tb, qb), (tc, qc), (td, qd) = (self._key(j) for j in range(i - 1, i + 3))
        a1 = slerp(qa, qb, (t - ta) / (tb - ta))
        a2 = slerp(qb, qc, (t - tb) / (tc - tb))
        a3 = slerp(qc, qd, (t - tc) / (td - tc))
        b1 = slerp(a1, a2, (t - ta) / (tc - ta))
        b2 = slerp(a2, a3, (t - tb) / (td - tb))
        return slerp(b1, b2, u)
