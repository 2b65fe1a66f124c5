"""Sphere tracing of implicit surfaces (Hart 1996, "Sphere tracing").

The field f of a compiled program (geometry/implicit.py) is L-Lipschitz with the
program's ``lipschitz`` L (1 for SDFs, CSG and transforms of them; the grid's exact
bound for level sets; the node's factor for expression estimates), so a ball of radius
|f(p)| / L around p holds no surface and the ray may advance that far.

Step rule, for a ray o + t d (d need not be unit), clipped to the object's world box
(slab test), to the program's bounding sphere (its first op, OP_BOUND_SPHERE: the
implicit.bounding_sphere of the tree, when smaller than the box's circumsphere) and to
(t_min, t_max), giving [t0, t1]::

    s    = sign f(o + t0 d)           (marching from outside, s = +1, or from inside)
    t   <- t + |f(p)| / (L |d|)        until |f(p)| < tol            -> hit at t
    if s f(p_next) < 0 (the step crossed the surface, possible for non-bounds such as
    the expression estimate): bisect [t, t_next] for 60 halvings or until the interval
    is below tol / |d|                                           -> hit at the root
    t > t1 or more than ``max_steps`` steps                      -> miss

Enhanced steps (``relax``, what the renderer takes; Keinert et al. 2014, "Enhanced sphere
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

Batches (:func:`intersect_program_rays`, the query the benchmarks time): a program
without grids or expressions is marched LANES (8) rays at a time.  One pass of
implicit.eval_program_lanes evaluates the field at every lane's next point, then each
lane takes its step by the rules above (_advance, in the same order as the single-ray
march), and a lane whose ray has ended takes the next ray of the chunk.  The op dispatch
is paid once for the lanes, each primitive's loop over the lanes is vectorised (AVX2:
four lanes per instruction), and the lanes' independent arithmetic overlaps, where one
ray's steps wait on each other: 0.6-0.7x the CPU time per ray of the single-ray march
(:func:`sphere_trace`) on the csg benchmark, 0.5-0.6x on the torus and the sphere
(measured one thread, loaded machine).  The lanes loop runs without reference counting
(it allocates nothing; counting cost a fifth of its time).  Each ray's t is the
single-ray march's, bit for bit.

Normals: the normalised central-difference gradient::

    n = (f(p + h e_x) - f(p - h e_x), ..., ...) / |...|,    h = IMPLICIT_NORMAL_REL * scene size

(h is well above float64 rounding of f and small against any feature of interest; at
CSG creases the gradient is that of the nearer operand, which is the crease's normal
from either side.)
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ...accel.intersect import inv_dir, slab_inv
from ...accel.ray_queue import CHUNK, take_chunk, worker_ranges
from ...core.jit import band, fused, hot, hot_callee, jit, jit_inline
from ...core.parallel import run_ranges
from ...geometry.implicit import (
    LANES,
    OP_BOUND_SPHERE,
    eval_program,
    eval_program_lanes,
    eval_program_lean,
    eval_program_lean_inline,
    is_lean,
)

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


# what the march's one field evaluation is for
_START = 0      # the start point (box entry, or just past a surface the origin is on)
_MARCH = 1      # the point a step lands on
_RETRY = 2      # the safe step after an enhanced one failed its check
_BRACKET = 3    # a regula falsi point inside a bracket


@jit_inline
def _clip_ray(op, arg, param, start, end, lo, hi, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """The ray's march interval -> (hit, t0, t1, |d|): [t_min, t_max] clipped to the box
    lo..hi (slab test), then, when the program starts with OP_BOUND_SPHERE, to that
    sphere |o + t d - c| <= r as well; hit is False when nothing is left or d = 0.
    Inlined into the single-ray march and the lanes' start (_begin), which must clip
    alike for the batch to give the same t bit for bit."""
    hit, t0, t1 = slab_inv(ox, oy, oz, inv_dir(dx), inv_dir(dy), inv_dir(dz),
                           lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], t_min, t_max)
    if not hit:
        return False, 0.0, 0.0, 0.0
    dlen = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dlen == 0.0:
        return False, 0.0, 0.0, 0.0
    if end > start and op[start] == OP_BOUND_SPHERE:
        a = arg[start]
        cx = ox - param[a]
        cy = oy - param[a + 1]
        cz = oz - param[a + 2]
        rr = param[a + 3]
        dd = dlen * dlen
        b = (cx * dx + cy * dy + cz * dz) / dd
        disc = b * b - (cx * cx + cy * cy + cz * cz - rr * rr) / dd
        if not disc >= 0.0:
            return False, 0.0, 0.0, 0.0
        sq = math.sqrt(disc)
        t0 = max(t0, -b - sq)
        t1 = min(t1, -b + sq)
        if t0 > t1:
            return False, 0.0, 0.0, 0.0
    return True, t0, t1, dlen


def _sphere_trace(op, arg, param, start, end, lip, lo, hi, ox, oy, oz, dx, dy, dz,
                 t_min, t_max, tol, max_steps, vs, xs, ds, relax):
    """Ray against one program -> (hit: bool, t).  lo, hi : (3,) world bounds;
    vs, xs, ds : the interpreter's scratch stacks (see implicit.eval_program).
    relax: take the enhanced steps with their check (module docstring; the renderer
    does); False: Hart's conservative steps only.  (No default value: an omitted
    argument is a type of its own, and would compile the march a second time.)  At
    most max_steps marching evaluations of the field, plus up to _BISECT inside a
    bracket.

    Written as one loop around a single evaluation of the field (the ``phase`` says what
    the point is for), so that the interpreter can be inlined once rather than at six
    call sites (compile time).  Only the lean interpreter is inlined; a program with
    grids or expressions calls the general one: with both inlined in the loop the lean
    programs marched 1.3-1.8x slower (1-thread CPU time on the csg and torus benchmarks,
    the general interpreter's code and registers weighing on every step), and the cold
    compile took about 1.5x as long (grid and expression ops cost more than the call)."""
    hit, t0, t1, dlen = _clip_ray(op, arg, param, start, end, lo, hi, ox, oy, oz, dx, dy,
                                  dz, t_min, t_max)
    if not hit:
        return False, 0.0
    if end > start and op[start] == OP_BOUND_SPHERE:
        start += 1                      # the interpreter need not see the bound op
    lean = is_lean(op, start, end)      # no grids or expressions: the lean interpreter
    scale = 1.0 / (lip * dlen)
    q = t0                  # the point to evaluate next
    phase = _START
    t = t0                  # the march's current point, f its field value, s its sign
    f = 0.0
    s = 1.0
    g = 2.0                 # slope estimate; > 1: none yet (take a conservative step)
    failed = False          # an enhanced step failed its check on this ray
    r = 0.0                 # safe step at t, the step taken, and whether it was a jump
    step = 0.0
    jump = False
    a = 0.0                 # bracket [a, b] with s fa > 0 > s fb, Illinois' last side
    b = 0.0
    fa = 0.0
    fb = 0.0
    side = 0
    marches = 0
    brackets = 0
    while True:
        if lean:
            fq = eval_program_lean_inline(op, arg, param, start, end, ox + q * dx,
                                          oy + q * dy, oz + q * dz, vs, xs)
        else:
            fq = eval_program(op, arg, param, start, end, ox + q * dx, oy + q * dy,
                              oz + q * dz, vs, xs, ds)
        if fq != fq:
            return False, 0.0
        if phase == _BRACKET:
            brackets += 1
            if abs(fq) < tol:
                return _accept(q, t_min, t_max)
            if s * fq < 0.0:
                b = q
                fb = fq
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a = q
                fa = fq
                if side == 1:
                    fb *= 0.5
                side = 1
        elif phase == _START:
            t = q
            f = fq
            s = 1.0 if f >= 0.0 else -1.0
            g = 2.0
        else:
            marches += 1
            rn = abs(fq) * scale
            if phase == _MARCH and step > r and step > r + rn and not jump:
                # the two free balls leave a gap: something may hide in it; step safely,
                # and from now on (the field bends along this ray: Keinert et al.'s rule)
                failed = True
                step = r
                q = t + r
                phase = _RETRY
                continue
            if s * fq < 0.0:
                a = t
                fa = f
                b = q
                fb = fq
                side = 0
                phase = _BRACKET
            elif q >= t1 or marches >= max_steps:
                return False, 0.0
            else:
                g = (r - rn) / step
                t = q
                f = fq
        # ---- the next point
        if phase == _BRACKET:
            if (b - a) * dlen < tol or brackets >= _BISECT:
                return _accept(0.5 * (a + b), t_min, t_max)
            q = b - fb * (b - a) / (fb - fa)
            if not (q > a and q < b):
                q = 0.5 * (a + b)
            continue
        if abs(f) < tol:
            if t > t_min and t < t_max:
                return True, t
            # converged at the start of the interval (the origin sits on the surface):
            # step past it by the tolerance and go on
            q = t + 2.0 * tol / dlen
            phase = _START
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
        q = t + step
        phase = _MARCH


#: the renderer's per-ray march; ``hot`` (no reference counting: it allocates nothing)
#: took 0.87-0.93x the time per ray of the counting build on the benchmark shapes.
#: The batch query's ray loop for programs with grids or expressions (_trace_chunk)
#: calls this same compiled march, with the renderer's argument types, rather than a
#: copy inlined in Numba IR: the copy cost 10 s of compile (most of _trace_chunk's
#: 11.3 s in a cold test run) for a call that passes about 60 words per ray.
sphere_trace = hot(_sphere_trace)


@jit_inline
def _accept(t, t_min, t_max):
    if t > t_min and t < t_max:
        return True, t
    return False, 0.0


@hot
def field_normal(op, arg, param, start, end, px, py, pz, h, vs, xs, ds):
    """Unit central-difference gradient of the field at p (see the module docstring);
    (0, 0, 0) where the gradient vanishes."""
    if is_lean(op, start, end):
        gx = (eval_program_lean(op, arg, param, start, end, px + h, py, pz, vs, xs)
              - eval_program_lean(op, arg, param, start, end, px - h, py, pz, vs, xs))
        gy = (eval_program_lean(op, arg, param, start, end, px, py + h, pz, vs, xs)
              - eval_program_lean(op, arg, param, start, end, px, py - h, pz, vs, xs))
        gz = (eval_program_lean(op, arg, param, start, end, px, py, pz + h, vs, xs)
              - eval_program_lean(op, arg, param, start, end, px, py, pz - h, vs, xs))
        return _unit(gx, gy, gz)
    gx = (eval_program(op, arg, param, start, end, px + h, py, pz, vs, xs, ds)
          - eval_program(op, arg, param, start, end, px - h, py, pz, vs, xs, ds))
    gy = (eval_program(op, arg, param, start, end, px, py + h, pz, vs, xs, ds)
          - eval_program(op, arg, param, start, end, px, py - h, pz, vs, xs, ds))
    gz = (eval_program(op, arg, param, start, end, px, py, pz + h, vs, xs, ds)
          - eval_program(op, arg, param, start, end, px, py, pz - h, vs, xs, ds))
    return _unit(gx, gy, gz)


@jit_inline
def _unit(gx, gy, gz):
    n = math.sqrt(gx * gx + gy * gy + gz * gz)
    if not n > 0.0:
        return 0.0, 0.0, 0.0
    return gx / n, gy / n, gz / n


# ---------------------------------------------------------------- rays side by side
# The batch query marches LANES rays at once: one interpreter pass evaluates the field at
# each lane's next point (implicit.eval_program_lanes), then each lane's march takes its
# step as _sphere_trace does, and a lane whose ray is done takes the chunk's next ray.
# Each lane's state is a row of ``st`` (LANES, _NS), the variables of _sphere_trace's
# loop under these column names; every ray gets the same t bit for bit as _sphere_trace.
_T, _F, _S, _G, _R, _STEP, _JUMP, _FAILED = 0, 1, 2, 3, 4, 5, 6, 7
_A, _B, _FA, _FB, _SIDE, _MARCHES, _BRACKETS, _PHASE = 8, 9, 10, 11, 12, 13, 14, 15
_Q, _T1, _DLEN, _SCALE = 16, 17, 18, 19
_NS = 20
_EVAL, _HIT, _MISS = 0, 1, 2      # what a lane does next (_advance)


@fused
def _begin(st, k, op, arg, param, start, end, lip, lo, hi, ox, oy, oz, dx, dy, dz, t_min,
           t_max):
    """Clip a new ray of lane k as _sphere_trace does (box, then the program's bounding
    sphere) and set the lane's state to evaluate its start point -> False on a miss."""
    hit, t0, t1, dlen = _clip_ray(op, arg, param, start, end, lo, hi, ox, oy, oz, dx, dy,
                                  dz, t_min, t_max)
    if not hit:
        return False
    st[k, _Q] = t0
    st[k, _PHASE] = _START
    st[k, _T] = t0
    st[k, _T1] = t1
    st[k, _DLEN] = dlen
    st[k, _SCALE] = 1.0 / (lip * dlen)
    st[k, _F] = 0.0
    st[k, _S] = 1.0
    st[k, _G] = 2.0
    st[k, _FAILED] = 0.0
    st[k, _R] = 0.0
    st[k, _STEP] = 0.0
    st[k, _JUMP] = 0.0
    st[k, _SIDE] = 0.0
    st[k, _MARCHES] = 0.0
    st[k, _BRACKETS] = 0.0
    return True


@fused
def _advance(st, k, fq, t_min, t_max, tol, max_steps, relax):
    """One turn of _sphere_trace's loop for lane k, given the field fq at its point
    st[k, _Q] -> _EVAL (evaluate at the new st[k, _Q]), _HIT (at t = st[k, _Q]) or
    _MISS.  The same rules, in the same order, as _sphere_trace."""
    if fq != fq:
        return _MISS
    phase = st[k, _PHASE]
    q = st[k, _Q]
    s = st[k, _S]
    if phase == _BRACKET:
        brackets = st[k, _BRACKETS] + 1.0
        st[k, _BRACKETS] = brackets
        if abs(fq) < tol:
            return _accept_lane(st, k, q, t_min, t_max)
        if s * fq < 0.0:
            st[k, _B] = q
            st[k, _FB] = fq
            if st[k, _SIDE] == -1.0:
                st[k, _FA] *= 0.5
            st[k, _SIDE] = -1.0
        else:
            st[k, _A] = q
            st[k, _FA] = fq
            if st[k, _SIDE] == 1.0:
                st[k, _FB] *= 0.5
            st[k, _SIDE] = 1.0
        a = st[k, _A]
        b = st[k, _B]
        if (b - a) * st[k, _DLEN] < tol or brackets >= _BISECT:
            return _accept_lane(st, k, 0.5 * (a + b), t_min, t_max)
        fa = st[k, _FA]
        fb = st[k, _FB]
        q = b - fb * (b - a) / (fb - fa)
        if not (q > a and q < b):
            q = 0.5 * (a + b)
        st[k, _Q] = q
        return _EVAL
    if phase == _START:
        t = q
        f = fq
        s = 1.0 if f >= 0.0 else -1.0
        st[k, _S] = s
        g = 2.0
    else:
        marches = st[k, _MARCHES] + 1.0
        st[k, _MARCHES] = marches
        rn = abs(fq) * st[k, _SCALE]
        step = st[k, _STEP]
        r = st[k, _R]
        t = st[k, _T]
        f = st[k, _F]
        if phase == _MARCH and step > r and step > r + rn and st[k, _JUMP] == 0.0:
            st[k, _FAILED] = 1.0
            st[k, _STEP] = r
            st[k, _Q] = t + r
            st[k, _PHASE] = _RETRY
            return _EVAL
        if s * fq < 0.0:
            st[k, _A] = t
            st[k, _FA] = f
            st[k, _B] = q
            st[k, _FB] = fq
            st[k, _SIDE] = 0.0
            st[k, _PHASE] = _BRACKET
            q = q - fq * (q - t) / (fq - f)
            if not (q > t and q < st[k, _B]):
                q = 0.5 * (t + st[k, _B])
            if (st[k, _B] - t) * st[k, _DLEN] < tol or st[k, _BRACKETS] >= _BISECT:
                return _accept_lane(st, k, 0.5 * (t + st[k, _B]), t_min, t_max)
            st[k, _Q] = q
            return _EVAL
        if q >= st[k, _T1] or marches >= max_steps:
            return _MISS
        g = (r - rn) / step
        t = q
        f = fq
    st[k, _T] = t
    st[k, _F] = f
    st[k, _G] = g
    # ---- the next point
    if abs(f) < tol:
        if t > t_min and t < t_max:
            st[k, _Q] = t
            return _HIT
        st[k, _Q] = t + 2.0 * tol / st[k, _DLEN]
        st[k, _PHASE] = _START
        return _EVAL
    t1 = st[k, _T1]
    r = abs(f) * st[k, _SCALE]
    step = r
    jump = False
    if relax and g <= 1.0:
        if g >= _SECANT_G and abs(f) < _SECANT_TOL * tol:
            jump = True
            step = min(_SECANT_OVER * r / g, t1 - t)
        elif st[k, _FAILED] == 0.0:
            step = max(r, min(_RELAX * r / (1.0 + max(g, 0.0)), t1 - t))
    if step <= r and t + r > t1:
        return _MISS
    st[k, _R] = r
    st[k, _STEP] = step
    st[k, _JUMP] = 1.0 if jump else 0.0
    st[k, _Q] = t + step
    st[k, _PHASE] = _MARCH
    return _EVAL


@jit_inline
def _accept_lane(st, k, t, t_min, t_max):
    if t > t_min and t < t_max:
        st[k, _Q] = t
        return _HIT
    return _MISS


@jit_inline
def _next_ray(st, k, lane_ray, nxt, stop, op, arg, param, n, lip, lo, hi, origins,
              directions, t_min, t_max, out):
    """Give lane k the next ray of nxt..stop-1 that enters the program's bounds (rays
    that do not are misses, written to out) -> the index after it; lane_ray[k] = -1
    when none is left."""
    while nxt < stop:
        i = nxt
        nxt += 1
        if _begin(st, k, op, arg, param, 0, n, lip, lo, hi, origins[i, 0], origins[i, 1],
                  origins[i, 2], directions[i, 0], directions[i, 1], directions[i, 2],
                  t_min, t_max):
            lane_ray[k] = i
            return nxt
        out[i] = math.inf
    lane_ray[k] = -1
    return nxt


class _Lanes(NamedTuple):
    """Scratch of :func:`_trace_lanes` (allocated once per chunk by _trace_chunk): vs
    (depth, LANES) and xs (xdepth, 3, LANES) the interpreter's stacks, st (LANES, _NS)
    the lanes' march states, px, py, pz, fq (LANES,) the points and their field values,
    lane_ray (LANES,) int64 each lane's ray (-1: none)."""

    vs: np.ndarray
    xs: np.ndarray
    st: np.ndarray
    px: np.ndarray
    py: np.ndarray
    pz: np.ndarray
    fq: np.ndarray
    lane_ray: np.ndarray


@hot_callee
def _trace_lanes(op, arg, param, lip, lo, hi, origins, directions, t_min, t_max, tol,
                 max_steps, start, end, out, relax, scratch):
    """Rays start..end-1 of a lean program, LANES at a time (see above).

    Compiled without reference counting (``hot_callee``): it allocates nothing, and in a
    function that counts references every array handed to the inlined helpers was
    incref'd and decref'd (atomic operations) at each step of each lane, a fifth of the
    march's time (measured with perf on the csg benchmark)."""
    n = op.shape[0]
    pstart = 1 if n > 0 and op[0] == OP_BOUND_SPHERE else 0
    vs = scratch.vs
    xs = scratch.xs
    st = scratch.st
    px = scratch.px
    py = scratch.py
    pz = scratch.pz
    fq = scratch.fq
    lane_ray = scratch.lane_ray
    nxt = start
    for k in range(LANES):
        nxt = _next_ray(st, k, lane_ray, nxt, end, op, arg, param, n, lip, lo, hi, origins,
                        directions, t_min, t_max, out)
    while True:
        live = 0
        for k in range(LANES):
            i = lane_ray[k]
            if i >= 0:
                live += 1
                q = st[k, _Q]
                px[k] = origins[i, 0] + q * directions[i, 0]
                py[k] = origins[i, 1] + q * directions[i, 1]
                pz[k] = origins[i, 2] + q * directions[i, 2]
        if live == 0:
            break
        eval_program_lanes(op, arg, param, pstart, n, px, py, pz, vs, xs, fq)
        for k in range(LANES):
            i = lane_ray[k]
            if i < 0:
                continue
            code = _advance(st, k, fq[k], t_min, t_max, tol, max_steps, relax)
            if code == _EVAL:
                continue
            out[i] = st[k, _Q] if code == _HIT else math.inf
            nxt = _next_ray(st, k, lane_ray, nxt, end, op, arg, param, n, lip, lo, hi,
                            origins, directions, t_min, t_max, out)


@jit
def _trace_chunk(op, arg, param, lip, lo, hi, depth, xdepth, origins, directions, t_min,
                 t_max, tol, max_steps, start, end, out, relax):
    n = op.shape[0]
    if is_lean(op, 0, n):
        scratch = _Lanes(np.empty((depth, LANES)), np.empty((xdepth, 3, LANES)),
                         np.zeros((LANES, _NS)), np.zeros(LANES), np.zeros(LANES),
                         np.zeros(LANES), np.empty(LANES), np.empty(LANES, np.int64))
        _trace_lanes(op, arg, param, lip, lo, hi, origins, directions, t_min, t_max, tol,
                     max_steps, np.int64(start), np.int64(end), out, relax, scratch)
        return
    vs = np.empty(depth)
    xs = np.empty((xdepth, 3))
    ds = np.empty((depth, 4))
    # typed int64 bounds: the renderer's variant of sphere_trace (a literal 0 compiles another)
    pstart = np.int64(0)
    pend = np.int64(n)
    for i in range(start, end):
        hit, t = sphere_trace(op, arg, param, pstart, pend, lip, lo, hi, origins[i, 0],
                              origins[i, 1], origins[i, 2], directions[i, 0], directions[i, 1],
                              directions[i, 2], t_min, t_max, tol, max_steps, vs, xs, ds, relax)
        out[i] = t if hit else math.inf


@band
def _program_worker(_w0, _w1, op, arg, param, lip, lo, hi, depth, xdepth, origins,
                    directions, t_min, t_max, tol, max_steps, relax, out, counter):
    """One thread of :func:`intersect_program_rays`: chunks of CHUNK rays from the shared
    ``counter`` (accel/ray_queue.py) until none is left."""
    r = origins.shape[0]
    while True:
        start = take_chunk(counter) * CHUNK
        if start >= r:
            break
        _trace_chunk(op, arg, param, lip, lo, hi, depth, xdepth, origins, directions, t_min,
                     t_max, tol, max_steps, start, min(r, start + CHUNK), out, relax)


def intersect_program_rays(op, arg, param, lip, lo, hi, depth, xdepth, origins, directions,
                           t_min, t_max, tol, max_steps, relax):
    """Sphere-trace a batch of rays against one program -> t (r,) float64, inf on a miss,
    on ``numba.get_num_threads()`` threads taking chunks of rays as they finish, as
    RayScene's mesh queries do (no ``prange`` to lower); each ray independent of the
    thread count.
    relax: enhanced steps (see :func:`sphere_trace`)."""
    r = origins.shape[0]
    out = np.empty(r)
    run_ranges(_program_worker, worker_ranges(r),
               (op, arg, param, lip, lo, hi, depth, xdepth, origins, directions,
                float(t_min), float(t_max), float(tol), int(max_steps), bool(relax), out,
                np.zeros(1, np.int64)))
    return out
