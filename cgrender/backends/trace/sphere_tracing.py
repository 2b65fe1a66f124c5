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

Enhanced steps (``relax``, the default; Keinert et al. 2014, "Enhanced sphere
tracing", with the step sized from the field's slope along the ray)::

    r = |f(p)| / (L |d|)                 the safe step; g = (r_prev - r) / step_prev, the
                                         slope of r along the ray (1: head-on at a plane)
    step = max(r, 1.9 r / (1 + g))       just short of 2 r / (1 + g), the longest step the
                                         check below passes where f is linear along the ray
    check: step <= r + r_next            the free balls at both ends overlap, so nothing
                                         lies between them; else step r instead, and take
                                         only safe steps on this ray from then on

so the enhanced steps never skip a surface (for an L-Lipschitz field).  Near the surface
(|f| < 1e4 tol, 1e-3 of the scene) and heading into it (g >= 0.3), the step is the
secant's root ``1.05 r / g`` (Newton-like convergence instead of a geometric one at
grazing angles); those steps are not checked, so a feature thinner than that step's
unchecked part (at most 2.6 r, itself below 1e-3 of the scene) may be stepped over.  A
bracketed root (the field changed sign) is refined by the Illinois regula falsi instead
of bisection.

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
#: enhanced step 1.9 r / (1 + g): just below the largest step the two-ball check passes
#: for a field that is linear along the ray (2 r / (1 + g))
_RELAX = 1.9
#: secant steps once |f| < _SECANT_TOL tol (1e-3 of the scene) and the slope g >= _SECANT_G
_SECANT_TOL = 1e4
_SECANT_G = 0.3
_SECANT_OVER = 1.05


@jit
def sphere_trace(op, arg, param, start, end, lip, lo, hi, ox, oy, oz, dx, dy, dz,
                 t_min, t_max, tol, max_steps, vs, xs, ds, relax=True):
    """Ray against one program -> (hit: bool, t).  lo, hi : (3,) world bounds;
    vs, xs, ds : the interpreter's scratch stacks (see implicit.eval_program).
    relax: take the enhanced steps with their check (module docstring); False: Hart's
    conservative steps only."""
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
    g = 2.0                 # slope estimate; > 1: none yet (take a conservative step)
    failed = False          # an enhanced step failed its check on this ray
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
            g = 2.0
            continue
        r = abs(f) * scale                      # the safe (conservative) step
        step = r
        jump = False
        if relax and g <= 1.0:
            if g >= _SECANT_G and abs(f) < _SECANT_TOL * tol:
                # near the surface, heading into it: the secant's root, a little past
                jump = True
                step = min(_SECANT_OVER * r / g, t1 - t)
            elif not failed:
                # never past the box's exit: a passing check there proves a miss
                step = max(r, min(_RELAX * r / (1.0 + max(g, 0.0)), t1 - t))
        if step <= r and t + r > t1:
            return False, 0.0
        tn = t + step
        fn = eval_program(op, arg, param, start, end, ox + tn * dx, oy + tn * dy,
                          oz + tn * dz, vs, xs, ds)
        if fn != fn:
            return False, 0.0
        rn = abs(fn) * scale
        if step > r and step > r + rn and not jump:
            # the two free balls leave a gap: something may hide in it; step safely, and
            # from now on (the field bends along this ray: Keinert et al.'s rule)
            failed = True
            step = r
            tn = t + r
            fn = eval_program(op, arg, param, start, end, ox + tn * dx, oy + tn * dy,
                              oz + tn * dz, vs, xs, ds)
            if fn != fn:
                return False, 0.0
            rn = abs(fn) * scale
        if s * fn < 0.0:
            return _bracket(op, arg, param, start, end, ox, oy, oz, dx, dy, dz, dlen,
                            t_min, t_max, tol, s, t, f, tn, fn, vs, xs, ds)
        if tn >= t1:
            return False, 0.0
        g = (r - rn) / step
        t = tn
        f = fn
    return False, 0.0


@jit
def _bracket(op, arg, param, start, end, ox, oy, oz, dx, dy, dz, dlen, t_min, t_max, tol,
             s, a, fa, b, fb, vs, xs, ds):
    """The root of the field in [a, b] (s fa > 0 > s fb) by the Illinois variant of
    regula falsi: secant points, and the kept end's value halved when the same end is
    kept twice, so the bracket shrinks on both sides (superlinear, never worse than
    about twice bisection's step count).  Stops at |f| < tol or a bracket below
    tol / |d|; -> (hit, t) with t accepted only in (t_min, t_max)."""
    side = 0
    r = 0.5 * (a + b)
    for _k in range(_BISECT):
        if (b - a) * dlen < tol:
            r = 0.5 * (a + b)
            break
        m = b - fb * (b - a) / (fb - fa)
        if not (m > a and m < b):
            m = 0.5 * (a + b)
        fm = eval_program(op, arg, param, start, end, ox + m * dx, oy + m * dy,
                          oz + m * dz, vs, xs, ds)
        r = m
        if abs(fm) < tol or fm != fm:
            break
        if s * fm < 0.0:
            b = m
            fb = fm
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a = m
            fa = fm
            if side == 1:
                fb *= 0.5
            side = 1
    if r > t_min and r < t_max:
        return True, r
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
                 t_max, tol, max_steps, start, end, out, relax):
    vs = np.empty(depth)
    xs = np.empty((xdepth, 3))
    ds = np.empty((depth, 4))
    n = op.shape[0]
    for i in range(start, end):
        hit, t = sphere_trace(op, arg, param, 0, n, lip, lo, hi, origins[i, 0], origins[i, 1],
                              origins[i, 2], directions[i, 0], directions[i, 1],
                              directions[i, 2], t_min, t_max, tol, max_steps, vs, xs, ds,
                              relax)
        out[i] = t if hit else math.inf


@parallel
def intersect_program_rays(op, arg, param, lip, lo, hi, depth, xdepth, origins, directions,
                           t_min, t_max, tol, max_steps, relax=True):
    """Sphere-trace a batch of rays against one program -> t (r,) float64, inf on a miss
    (prange over chunks of 64 rays; each ray independent of the thread count).
    relax: enhanced steps (see :func:`sphere_trace`)."""
    r = origins.shape[0]
    out = np.empty(r)
    chunks = (r + 63) // 64
    for c in prange(chunks):
        _trace_chunk(op, arg, param, lip, lo, hi, depth, xdepth, origins, directions, t_min,
                     t_max, tol, max_steps, c * 64, min(r, (c + 1) * 64), out, relax)
    return out
