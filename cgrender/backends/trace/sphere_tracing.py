"""Sphere tracing of implicit surfaces (Hart 1996, "Sphere tracing").

The field f of a compiled program (geometry/implicit.py) is L-Lipschitz with the
program's ``lipschitz`` L (1 for SDFs, CSG and transforms of them; the grid's exact
bound for level sets; the node's factor for expression estimates), so a ball of radius
|f(p)| / L around p holds no surface and the ray may advance that far.

Step rule, for a ray o + t d (d need not be unit), clipped to the object's world box
[t0, t1] (slab test) and to (t_min, t_max)::

    s    = sign f(o + t0 d)           (marching from outside, s = +1, or from inside)
    t   <- t + |f(p)| / (L |d|)        until |f(p)| < tol            -> hit at t
    if s f(p_next) < 0 (the step crossed the surface, possible for non-bounds such as
    the expression estimate): bisect [t, t_next] for 60 halvings or until the interval
    is below tol / |d|                                           -> hit at the root
    t > t1 or more than ``max_steps`` steps                      -> miss

``tol`` (the hit tolerance) is ``IMPLICIT_HIT_REL`` times the scene size, 100 times
below the self-intersection offset of secondary rays, so a shadow ray leaving a surface
at p + eps n (f ~ eps > tol) does not re-hit it.  The hit t is accepted only in
(t_min, t_max).

Normals: the normalised central-difference gradient::

    n = (f(p + h e_x) - f(p - h e_x), ..., ...) / |...|,    h = IMPLICIT_NORMAL_REL * scene size

(h is well above float64 rounding of f and small against any feature of interest; at
CSG creases the gradient is that of the nearer operand, which is the crease's normal
from either side.)
"""
from __future__ import annotations

import math

import numpy as np
from numba import prange

from ...accel.intersect import inv_dir, slab_inv
from ...core.jit import jit, parallel
from ...geometry.implicit import eval_program

IMPLICIT_HIT_REL = 1e-7
IMPLICIT_NORMAL_REL = 1e-6
IMPLICIT_MAX_STEPS = 1024
_BISECT = 60


@jit
def sphere_trace(op, arg, param, start, end, lip, lo, hi, ox, oy, oz, dx, dy, dz,
                 t_min, t_max, tol, max_steps, vs, xs, ds):
    """Ray against one program -> (hit: bool, t).  lo, hi : (3,) world bounds;
    vs, xs, ds : the interpreter's scratch stacks (see implicit.eval_program)."""
    hit, t0, t1 = slab_inv(ox, oy, oz, inv_dir(dx), inv_dir(dy), inv_dir(dz),
                           lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], t_min, t_max)
    if not hit:
        return False, 0.0
    dlen = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dlen == 0.0:
        return False, 0.0
    scale = 1.0 / (lip * dlen)
    t = t0
    f = eval_program(op, arg, param, start, end, ox + t * dx, oy + t * dy, oz + t * dz,
                     vs, xs, ds)
    if f != f:
        return False, 0.0
    s = 1.0 if f >= 0.0 else -1.0
    for _ in range(max_steps):
        if abs(f) < tol:
            if t > t_min and t < t_max:
                return True, t
            # converged at the start of the interval (the origin sits on the surface):
            # step past it by the tolerance and go on
            t += 2.0 * tol / dlen
            f = eval_program(op, arg, param, start, end, ox + t * dx, oy + t * dy,
                             oz + t * dz, vs, xs, ds)
            s = 1.0 if f >= 0.0 else -1.0
            continue
        tn = t + abs(f) * scale
        if tn > t1:
            return False, 0.0
        fn = eval_program(op, arg, param, start, end, ox + tn * dx, oy + tn * dy,
                          oz + tn * dz, vs, xs, ds)
        if fn != fn:
            return False, 0.0
        if s * fn < 0.0:
            a = t
            b = tn
            for _k in range(_BISECT):
                if (b - a) * dlen < tol:
                    break
                m = 0.5 * (a + b)
                fm = eval_program(op, arg, param, start, end, ox + m * dx, oy + m * dy,
                                  oz + m * dz, vs, xs, ds)
                if s * fm < 0.0:
                    b = m
                else:
                    a = m
            r = 0.5 * (a + b)
            if r > t_min and r < t_max:
                return True, r
            return False, 0.0
        t = tn
        f = fn
    return False, 0.0


@jit
def field_normal(op, arg, param, start, end, px, py, pz, h, vs, xs, ds):
    """Unit central-difference gradient of the field at p (see the module docstring);
    (0, 0, 0) where the gradient vanishes."""
    gx = (eval_program(op, arg, param, start, end, px + h, py, pz, vs, xs, ds)
          - eval_program(op, arg, param, start, end, px - h, py, pz, vs, xs, ds))
    gy = (eval_program(op, arg, param, start, end, px, py + h, pz, vs, xs, ds)
          - eval_program(op, arg, param, start, end, px, py - h, pz, vs, xs, ds))
    gz = (eval_program(op, arg, param, start, end, px, py, pz + h, vs, xs, ds)
          - eval_program(op, arg, param, start, end, px, py, pz - h, vs, xs, ds))
    n = math.sqrt(gx * gx + gy * gy + gz * gz)
    if not n > 0.0:
        return 0.0, 0.0, 0.0
    return gx / n, gy / n, gz / n


@jit
def _trace_chunk(op, arg, param, lip, lo, hi, depth, xdepth, origins, directions, t_min,
                 t_max, tol, max_steps, start, end, out):
    vs = np.empty(depth)
    xs = np.empty((xdepth, 3))
    ds = np.empty((depth, 4))
    n = op.shape[0]
    for i in range(start, end):
        hit, t = sphere_trace(op, arg, param, 0, n, lip, lo, hi, origins[i, 0], origins[i, 1],
                              origins[i, 2], directions[i, 0], directions[i, 1],
                              directions[i, 2], t_min, t_max, tol, max_steps, vs, xs, ds)
        out[i] = t if hit else math.inf


@parallel
def intersect_program_rays(op, arg, param, lip, lo, hi, depth, xdepth, origins, directions,
                           t_min, t_max, tol, max_steps):
    """Sphere-trace a batch of rays against one program -> t (r,) float64, inf on a miss
    (prange over chunks of 64 rays; each ray independent of the thread count)."""
    r = origins.shape[0]
    out = np.empty(r)
    chunks = (r + 63) // 64
    for c in prange(chunks):
        _trace_chunk(op, arg, param, lip, lo, hi, depth, xdepth, origins, directions, t_min,
                     t_max, tol, max_steps, c * 64, min(r, (c + 1) * 64), out)
    return out
