"""Implicit surfaces: signed distance functions, CSG, algebraic expressions, level sets.

A surface is the zero set ``f(p) = 0`` of a scalar field, negative inside.  Fields are
built as a tree of nodes (Python dataclasses below), then *compiled* to a flat postfix
:class:`Program` (opcode / argument / parameter arrays) that the ``@njit`` interpreter
:func:`eval_program` runs, so kernels (the sphere tracer, marching cubes, queries) take
plain arrays.  ``evaluate(tree_or_program, points)`` is the Python entry point.

Primitives (object space; every formula is Inigo Quilez's, see "distance functions")
------------------------------------------------------------------------------------
===========  ===================================================  ==========
node         field                                                exact?
===========  ===================================================  ==========
Sphere(r)    ``|p| - r``                                          exact
Box(s)       ``q = |p| - s/2``; ``|max(q, 0)| + min(max q, 0)``   exact
RoundBox     ``Box(s - 2r) - r`` (outer size s, edge radius r)    exact
Torus(R, r)  ``|(|p.xz| - R, p.y)| - r``  (axis y)                exact
Plane(n, h)  ``n.p - h`` (n normalised)                           exact
Capsule      ``|p - a - clamp(((p-a).(b-a))/|b-a|^2, 0, 1)(b-a)| - r``  exact
Cylinder     capped, axis y: ``d = (|p.xz| - r, |p.y| - h/2)``;
             ``min(max(d), 0) + |max(d, 0)|``                     exact
===========  ===================================================  ==========

CSG and transforms
------------------
- ``Union``: ``min(a, b, ...)`` (exact outside, a bound inside);
- ``Intersection``: ``max(a, b, ...)``; ``Difference``: ``max(a, -b, -c, ...)`` (a minus
  the others): both are *bounds* (never larger than the true distance), not exact;
- ``SmoothUnion(k)``: polynomial smooth minimum, folded left over the children::

      h = max(k - |a - b|, 0) / k;   smin = min(a, b) - h^2 k / 4

  Its gradient is a convex combination of the children's, so it stays 1-Lipschitz; the
  blend can move the surface outwards by at most k/4 (used for the bounds).
- ``Transformed(child, M)`` with an affine object -> parent matrix M: the child is
  evaluated at ``M^-1 p`` and its value multiplied by ``sigma_min``, the smallest
  singular value of M's 3x3 part.  For rotations, translations and uniform scales
  (similarities) this is exact (sigma_min = the scale).  For a non-uniform scale the
  result is a Lipschitz-corrected *bound*: ``|grad f(M^-1 p)| <= 1 / sigma_min``, so the
  product is 1-Lipschitz and never overestimates the distance.

Non-distance fields
-------------------
- ``Expression(text)``: an algebraic surface g(x, y, z) = 0 in the small language of
  :func:`parse_expression`.  The interpreter evaluates g with forward-mode derivatives
  (dual numbers) and the node's field is the first-order distance estimate
  ``g / max(|grad g|, 1e-12)`` (exact for planes, a lower bound for a sphere written as a
  quadric).  It is *not* a bound in general, so the node carries a Lipschitz factor
  ``lipschitz`` (default 2: the tracer steps half the estimate).
- ``Grid(values, lo, hi)``: a level set of a voxel grid (the ``.npy`` file of the scene
  key ``grid``).  Sample-at-corners convention: ``values[i, j, k]`` is the field at
  ``lo + (i, j, k) * (hi - lo) / (shape - 1)``, so the first and last samples lie on the
  faces of the box [lo, hi]; the field between samples is the trilinear interpolant.
  Outside the box the field is ``f(clamp(p)) + L |p - clamp(p)|``.  Its Lipschitz bound
  is exact for the trilinear interpolant: inside a cell ``df/dx`` interpolates the four
  x-edge differences, so ``|grad f| <= L = sqrt(sum_a (max |Delta_a| / h_a)^2)``.

The program's ``lipschitz`` is the largest factor of its nodes (1 for SDFs, CSG and
transforms of them); the tracer's step is ``f / lipschitz``.

Bounds (:func:`bounds`) are conservative object boxes: exact for the primitives, the box
of the union / intersection / first operand for CSG, padded by k/4 for smooth unions,
the transformed corners for transforms, the grid box for grids; planes and expressions
are unbounded (None), so a scene must give ``bounds`` for them.

Bounding spheres (:func:`bounding_sphere`) are conservative too: the circumsphere of a
primitive, the enclosing sphere of a union's operands (padded by k/4 for smooth unions),
the smallest operand's sphere for an intersection, the first operand's for a
difference, centre M c and radius sigma_max(M) r under a transform; whichever of it and
the box's circumsphere is smaller is compiled into the program as its first op
(OP_BOUND_SPHERE), where the sphere tracer clips each ray to it as well as to the box.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence

import numpy as np
from numba import prange

from ..core.jit import fused, hot, jit, jit_inline, parallel
from ..errors import CgrenderError

# ----------------------------------------------------------------------------- opcodes
# SDF ops (value stack of float64, point stack of 3-vectors)
OP_SPHERE = 1        # param[a] = r
OP_BOX = 2           # param[a:a+3] = half size
OP_ROUNDBOX = 3      # param[a:a+3] = inner half size, param[a+3] = r
OP_TORUS = 4         # param[a] = R, param[a+1] = r
OP_PLANE = 5         # param[a:a+3] = unit n, param[a+3] = h
OP_CAPSULE = 6       # param[a:a+3] = A, param[a+3:a+6] = B, param[a+6] = r
OP_CYLINDER = 7      # param[a] = r, param[a+1] = half height
OP_BOUND_SPHERE = 9  # param[a:a+3] = centre, param[a+3] = r: a no-op for the interpreter;
                     # first op of a bounded program, the sphere tracer's ray clip
OP_UNION = 10        # arg = number of operands popped
OP_INTERSECT = 11
OP_DIFFERENCE = 12
OP_SMOOTH_UNION = 13  # param[a] = k, param[a+1] = operand count
OP_PUSH_XFORM = 20   # param[a:a+12] = rows 0..2 of M^-1 (3x4, row-major)
OP_POP_XFORM = 21    # param[a] = sigma_min of M
OP_GRID = 30         # param[a:a+3] lo, [a+3:a+6] hi, [a+6:a+9] shape, [a+9] L, [a+10] offset
OP_EXPR = 40         # arg = index of the op after the expression code, param at arg
# expression ops (dual-number stack (value, d/dx, d/dy, d/dz)), code follows OP_EXPR
E_X = 50
E_Y = 51
E_Z = 52
E_CONST = 53         # param[a]
E_ADD = 54
E_SUB = 55
E_MUL = 56
E_DIV = 57
E_POW = 58
E_NEG = 59
E_SQRT = 60
E_SIN = 61
E_COS = 62
E_TAN = 63
E_ABS = 64
E_MIN = 65
E_MAX = 66
E_EXP = 67
E_LOG = 68
E_END = 69           # param[a] = lipschitz factor (unused by the interpreter)

GRAD_FLOOR = 1e-12   # |grad g| below this is treated as this (expression estimate)


class ImplicitError(CgrenderError):
    """A malformed implicit surface: bad expression (with its 1-based column), grid, tree."""

    def __init__(self, message: str, *, column: int | None = None, **kw):
        self.column = column
        super().__init__(message, **kw)


# ============================================================================ expression
# Grammar (recursive descent, one function per rule; ^ binds tighter than unary minus and
# is right-associative, so -x^2 = -(x^2) and 2^3^2 = 2^9; nesting is limited to
# MAX_NESTING levels, and the AST is walked without recursion by `postorder`):
#
#     expr  := term (("+" | "-") term)*
#     term  := unary (("*" | "/") unary)*
#     unary := ("-" | "+") unary | power
#     power := atom ("^" unary)?
#     atom  := number | "x" | "y" | "z" | "pi" | "e" | name "(" expr ("," expr)* ")"
#            | "(" expr ")"

FUNCTIONS = {"sqrt": (1, E_SQRT), "sin": (1, E_SIN), "cos": (1, E_COS), "tan": (1, E_TAN),
             "abs": (1, E_ABS), "exp": (1, E_EXP), "log": (1, E_LOG),
             "min": (2, E_MIN), "max": (2, E_MAX)}
VARIABLES = {"x": E_X, "y": E_Y, "z": E_Z}
CONSTANTS = {"pi": math.pi, "e": math.e}
_BINARY = {"+": E_ADD, "-": E_SUB, "*": E_MUL, "/": E_DIV, "^": E_POW}


# only ASCII digits make numbers: str.isdigit() also accepts Arabic-Indic, full-width and
# superscript digits, which float() would silently read
_DIGITS = frozenset("0123456789")
# deepest nesting of parentheses, function calls, unary signs and ^ chains: the parser
# recurses once per level, so a hostile expression must not reach Python's stack limit
MAX_NESTING = 100


@dataclass(frozen=True)
class _Tok:
    kind: str      # "num" | "name" | "op" | "end"
    text: str
    col: int       # 1-based column of the first character
    value: float = 0.0


def _tokenize(text: str) -> list[_Tok]:
    toks = []
    i = 0
    n = len(text)
    while i < n:
        c = text[i]
        if c.isspace():
            i += 1
            continue
        if c in _DIGITS or (c == "." and i + 1 < n and text[i + 1] in _DIGITS):
            j = i
            while j < n and text[j] in _DIGITS:
                j += 1
            if j < n and text[j] == ".":
                j += 1
                while j < n and text[j] in _DIGITS:
                    j += 1
            if j < n and text[j] in "eE":
                k = j + 1
                if k < n and text[k] in "+-":
                    k += 1
                if k < n and text[k] in _DIGITS:
                    while k < n and text[k] in _DIGITS:
                        k += 1
                    j = k
            toks.append(_Tok("num", text[i:j], i + 1, float(text[i:j])))
            i = j
            continue
        if (c.isascii() and c.isalpha()) or c == "_":
            j = i
            while j < n and text[j].isascii() and (text[j].isalnum() or text[j] == "_"):
                j += 1
            toks.append(_Tok("name", text[i:j], i + 1))
            i = j
            continue
        if c in "+-*/^(),":
            toks.append(_Tok("op", c, i + 1))
            i += 1
            continue
        raise ImplicitError(f"column {i + 1}: unexpected character {c!r}", column=i + 1)
    toks.append(_Tok("end", "", n + 1))
    return toks


class _Parser:
    def __init__(self, text: str):
        self.toks = _tokenize(text)
        self.i = 0
        self.depth = 0

    def enter(self, tok: _Tok):
        self.depth += 1
        if self.depth > MAX_NESTING:
            self.fail(tok, f"expression nested deeper than {MAX_NESTING} levels "
                           "(parentheses, calls, signs and ^ together)")

    def leave(self):
        self.depth -= 1

    def peek(self) -> _Tok:
        return self.toks[self.i]

    def take(self) -> _Tok:
        t = self.toks[self.i]
        self.i += 1
        return t

    def fail(self, tok: _Tok, msg: str):
        raise ImplicitError(f"column {tok.col}: {msg}", column=tok.col)

    def expect(self, text: str):
        t = self.peek()
        if t.kind != "op" or t.text != text:
            self.fail(t, f"expected {text!r}, got {_describe(t)}")
        return self.take()

    def expr(self):
        node = self.term()
        while self.peek().kind == "op" and self.peek().text in "+-":
            op = self.take().text
            node = ("bin", op, node, self.term())
        return node

    def term(self):
        node = self.unary()
        while self.peek().kind == "op" and self.peek().text in "*/":
            op = self.take().text
            node = ("bin", op, node, self.unary())
        return node

    def unary(self):
        t = self.peek()
        if t.kind == "op" and t.text in "+-":
            self.take()
            self.enter(t)
            inner = self.unary()
            self.leave()
            return ("neg", inner) if t.text == "-" else inner
        return self.power()

    def power(self):
        base = self.atom()
        if self.peek().kind == "op" and self.peek().text == "^":
            self.enter(self.take())
            node = ("bin", "^", base, self.unary())
            self.leave()
            return node
        return base

    def atom(self):
        t = self.take()
        if t.kind == "num":
            return ("num", t.value)
        if t.kind == "op" and t.text == "(":
            self.enter(t)
            node = self.expr()
            self.expect(")")
            self.leave()
            return node
        if t.kind == "name":
            name = t.text
            if name in VARIABLES:
                return ("var", name)
            if name in CONSTANTS:
                return ("num", CONSTANTS[name])
            if name in FUNCTIONS:
                arity = FUNCTIONS[name][0]
                self.enter(self.expect("("))
                args = [self.expr()]
                while self.peek().kind == "op" and self.peek().text == ",":
                    self.take()
                    args.append(self.expr())
                self.expect(")")
                self.leave()
                if len(args) != arity:
                    self.fail(t, f"{name}() takes {arity} argument{'s' if arity > 1 else ''}, "
                                 f"got {len(args)}")
                return ("call", name, tuple(args))
            known = ", ".join([*VARIABLES, *CONSTANTS, *FUNCTIONS])
            self.fail(t, f"unknown name {name!r} (known: {known})")
        self.fail(t, f"expected a number, variable, function or '(', got {_describe(t)}")

    def parse(self):
        if self.peek().kind == "end":
            self.fail(self.peek(), "empty expression")
        node = self.expr()
        t = self.peek()
        if t.kind != "end":
            self.fail(t, f"unexpected {_describe(t)} after a complete expression")
        return node


def _describe(t: _Tok) -> str:
    return "the end of the expression" if t.kind == "end" else repr(t.text)


def parse_expression(text: str):
    """Parse an expression of x, y, z -> AST of nested tuples:
    ("num", v) | ("var", "x") | ("neg", a) | ("bin", op, a, b) | ("call", name, args).

    Raises :class:`ImplicitError` with ``column`` (1-based) on a syntax error.  Nothing
    is ever passed to Python's eval.
    """
    if not isinstance(text, str):
        raise ImplicitError("an expression must be a string")
    return _Parser(text).parse()


def _ast_children(ast) -> tuple:
    kind = ast[0]
    if kind == "neg":
        return (ast[1],)
    if kind == "bin":
        return (ast[2], ast[3])
    if kind == "call":
        return tuple(ast[2])
    return ()


def postorder(ast):
    """The AST's nodes, children before parents (left to right), without recursion: a
    flat sum of many terms is a left-nested chain as deep as it is long."""
    out, stack = [], [(ast, False)]
    while stack:
        node, expanded = stack.pop()
        if expanded:
            out.append(node)
            continue
        stack.append((node, True))
        stack.extend((c, False) for c in reversed(_ast_children(node)))
    return out


def eval_ast(ast, x, y, z):
    """Evaluate an AST on numpy arrays (reference semantics for tests; no eval)."""
    binary = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide,
              "^": np.power}
    fns = {"sqrt": np.sqrt, "sin": np.sin, "cos": np.cos, "tan": np.tan, "abs": np.abs,
           "exp": np.exp, "log": np.log, "min": np.minimum, "max": np.maximum}
    vals: list = []
    with np.errstate(all="ignore"):
        for node in postorder(ast):
            kind = node[0]
            if kind == "num":
                vals.append(np.full(np.shape(x), node[1], np.float64))
            elif kind == "var":
                vals.append(np.asarray({"x": x, "y": y, "z": z}[node[1]], np.float64))
            elif kind == "neg":
                vals.append(-vals.pop())
            elif kind == "bin":
                b = vals.pop()
                vals.append(binary[node[1]](vals.pop(), b))
            else:
                k = len(node[2])
                args = vals[-k:]
                del vals[-k:]
                vals.append(fns[node[1]](*args))
    return vals[0]


# ============================================================================ tree nodes

@dataclass(frozen=True)
class Sphere:
    radius: float = 1.0


@dataclass(frozen=True)
class Box:
    size: tuple = (1.0, 1.0, 1.0)          # full extents, centred at the origin


@dataclass(frozen=True)
class RoundBox:
    size: tuple = (1.0, 1.0, 1.0)          # full outer extents
    radius: float = 0.1                     # edge radius, <= min(size) / 2


@dataclass(frozen=True)
class Torus:
    major: float = 1.0                      # ring radius R (in the xz plane)
    minor: float = 0.25                     # tube radius r


@dataclass(frozen=True)
class Plane:
    normal: tuple = (0.0, 1.0, 0.0)
    offset: float = 0.0                     # n . p = offset on the plane (n normalised)


@dataclass(frozen=True)
class Capsule:
    a: tuple = (0.0, -0.5, 0.0)
    b: tuple = (0.0, 0.5, 0.0)
    radius: float = 0.25


@dataclass(frozen=True)
class Cylinder:
    radius: float = 0.5
    height: float = 1.0                     # along y, centred at the origin, capped


@dataclass(frozen=True)
class Union:
    children: tuple


@dataclass(frozen=True)
class Intersection:
    children: tuple


@dataclass(frozen=True)
class Difference:
    children: tuple                         # first minus all the others


@dataclass(frozen=True)
class SmoothUnion:
    children: tuple
    k: float = 0.1                          # blend radius (world units of the node)


@dataclass(frozen=True)
class Transformed:
    child: object
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))   # child -> parent


@dataclass(frozen=True)
class Expression:
    text: str
    lipschitz: float = 2.0                  # step divisor for the f/|grad f| estimate

    def __post_init__(self):
        parse_expression(self.text)         # fail early, with the column


@dataclass(frozen=True, eq=False)
class Grid:
    values: np.ndarray                      # (nx, ny, nz) float, sample-at-corners
    lo: tuple
    hi: tuple

    def __post_init__(self):
        v = np.asarray(self.values)
        if v.ndim != 3 or min(v.shape) < 2:
            raise ImplicitError(f"a level-set grid needs a 3D array with at least 2 samples "
                                f"per axis, got shape {v.shape}")
        if not np.issubdtype(v.dtype, np.number) or not np.isfinite(v).all():
            raise ImplicitError("a level-set grid must hold finite numbers")
        if not all(h > l for l, h in zip(self.lo, self.hi)):
            raise ImplicitError(f"grid bounds need lo < hi on every axis, got {self.lo}, {self.hi}")


def grid_lipschitz(values: np.ndarray, lo, hi) -> float:
    """Exact Lipschitz bound of the trilinear interpolant (see the module docstring)."""
    v = np.asarray(values, np.float64)
    h = (np.asarray(hi, np.float64) - np.asarray(lo, np.float64)) / (np.array(v.shape) - 1)
    s = 0.0
    for a in range(3):
        s += (np.abs(np.diff(v, axis=a)).max() / h[a]) ** 2
    return max(math.sqrt(s), 1e-12)


# ============================================================================ compilation

class Program(NamedTuple):
    """A compiled field.  op, arg : (n,) int32; param : (p,) float64; lipschitz : the
    step divisor; lo, hi : (3,) float64 conservative bounds (inf when unbounded);
    depth : value-stack entries needed; xdepth : point-stack entries needed."""

    op: np.ndarray
    arg: np.ndarray
    param: np.ndarray
    lipschitz: float
    lo: np.ndarray
    hi: np.ndarray
    depth: int
    xdepth: int


class _Emitter:
    def __init__(self):
        self.op: list[int] = []
        self.arg: list[int] = []
        self.param: list[float] = []
        self.lip = 1.0
        self.sp = 0
        self.depth = 0
        self.xsp = 1
        self.xdepth = 1

    def emit(self, op, params=(), arg=None, push=0):
        self.op.append(op)
        a = len(self.param)
        self.param.extend(float(p) for p in params)
        self.arg.append(a if arg is None else arg)
        self.sp += push
        self.depth = max(self.depth, self.sp)
        return len(self.op) - 1


def _children(node, name):
    ch = tuple(node.children)
    if len(ch) < 1 or (name == "difference" and len(ch) < 2):
        raise ImplicitError(f"{name} needs {'two' if name == 'difference' else 'one'} "
                            f"or more operands, got {len(ch)}")
    return ch


def _emit_ast(e: _Emitter, ast):
    for node in postorder(ast):          # postfix code is the AST in post-order
        kind = node[0]
        if kind == "num":
            e.emit(E_CONST, (node[1],), push=1)
        elif kind == "var":
            e.emit(VARIABLES[node[1]], push=1)
        elif kind == "neg":
            e.emit(E_NEG)
        elif kind == "bin":
            e.emit(_BINARY[node[1]], push=-1)
        else:
            e.emit(FUNCTIONS[node[1]][1], push=1 - len(node[2]))


def _emit(e: _Emitter, node):
    if isinstance(node, Sphere):
        e.emit(OP_SPHERE, (node.radius,), push=1)
    elif isinstance(node, Box):
        e.emit(OP_BOX, tuple(0.5 * s for s in node.size), push=1)
    elif isinstance(node, RoundBox):
        r = float(node.radius)
        half = [0.5 * s - r for s in node.size]
        if min(half) < 0.0:
            raise ImplicitError(f"rounded box radius {r:g} exceeds half its smallest size")
        e.emit(OP_ROUNDBOX, (*half, r), push=1)
    elif isinstance(node, Torus):
        e.emit(OP_TORUS, (node.major, node.minor), push=1)
    elif isinstance(node, Plane):
        n = np.asarray(node.normal, np.float64)
        ln = float(np.linalg.norm(n))
        if ln == 0.0:
            raise ImplicitError("a plane normal must be nonzero")
        e.emit(OP_PLANE, (*(n / ln), node.offset), push=1)
    elif isinstance(node, Capsule):
        e.emit(OP_CAPSULE, (*node.a, *node.b, node.radius), push=1)
    elif isinstance(node, Cylinder):
        e.emit(OP_CYLINDER, (node.radius, 0.5 * node.height), push=1)
    elif isinstance(node, (Union, Intersection, Difference)):
        name = {Union: "union", Intersection: "intersection", Difference: "difference"}[type(node)]
        ch = _children(node, name)
        for c in ch:
            _emit(e, c)
        op = {Union: OP_UNION, Intersection: OP_INTERSECT, Difference: OP_DIFFERENCE}[type(node)]
        e.emit(op, arg=len(ch), push=1 - len(ch))
    elif isinstance(node, SmoothUnion):
        ch = _children(node, "smooth_union")
        if not node.k > 0.0:
            raise ImplicitError(f"smooth union k must be > 0, got {node.k}")
        for c in ch:
            _emit(e, c)
        e.emit(OP_SMOOTH_UNION, (node.k, len(ch)), push=1 - len(ch))
    elif isinstance(node, Transformed):
        m = np.asarray(node.matrix, np.float64)
        sv = np.linalg.svd(m[:3, :3], compute_uv=False)
        if not sv[-1] > 1e-12 * sv[0]:
            raise ImplicitError("an implicit transform must be invertible")
        inv = np.linalg.inv(m)
        e.emit(OP_PUSH_XFORM, inv[:3, :4].ravel())
        e.xsp += 1
        e.xdepth = max(e.xdepth, e.xsp)
        _emit(e, node.child)
        e.xsp -= 1
        e.emit(OP_POP_XFORM, (sv[-1],))
    elif isinstance(node, Expression):
        start = e.emit(OP_EXPR, (0.0,), push=1)
        sub = _Emitter()
        _emit_ast(sub, parse_expression(node.text))
        base = len(e.param)
        for op, a in zip(sub.op, sub.arg):
            e.op.append(op)
            e.arg.append(a + base)
        e.param.extend(sub.param)
        e.emit(E_END, (node.lipschitz,))
        e.arg[start] = len(e.op)              # where the main program resumes
        e.depth = max(e.depth, e.sp - 1 + sub.depth)  # dual stack shares the depth bound
        e.lip = max(e.lip, float(node.lipschitz))
    elif isinstance(node, Grid):
        v = np.ascontiguousarray(node.values, np.float64)
        lip = grid_lipschitz(v, node.lo, node.hi)
        offset = len(e.param) + 11
        e.emit(OP_GRID, (*node.lo, *node.hi, *v.shape, lip, offset), push=1)
        e.param.extend(v.ravel().tolist())
        e.lip = max(e.lip, lip)
    else:
        raise ImplicitError(f"not an implicit node: {type(node).__name__}")


def compile_tree(node) -> Program:
    """Compile a node tree to a postfix :class:`Program` (a bounded tree's first op is
    OP_BOUND_SPHERE with its :func:`bounding_sphere`, radius padded by 1e-6 of itself)."""
    e = _Emitter()
    b = bounds(node)
    sph = bounding_sphere(node)
    if b is not None:
        lo3, hi3 = np.asarray(b[0], np.float64), np.asarray(b[1], np.float64)
        boxed = (0.5 * (lo3 + hi3), 0.5 * float(np.linalg.norm(hi3 - lo3)))
        if sph is None or boxed[1] < sph[1]:
            sph = boxed
    if sph is not None and np.all(np.isfinite(sph[0])) and np.isfinite(sph[1]):
        e.emit(OP_BOUND_SPHERE, (*sph[0], sph[1] * (1.0 + 1e-6)))
    _emit(e, node)
    lo = np.full(3, -np.inf) if b is None else np.asarray(b[0], np.float64)
    hi = np.full(3, np.inf) if b is None else np.asarray(b[1], np.float64)
    return Program(np.asarray(e.op, np.int32), np.asarray(e.arg, np.int32),
                   np.asarray(e.param if e.param else [0.0], np.float64), float(e.lip),
                   lo, hi, max(e.depth, 1), e.xdepth)


def bounding_sphere(node):
    """Conservative object-space sphere (centre (3,) float64, radius) around the solid,
    or None if unbounded (see the module docstring)."""
    def ball(c, r):
        return np.asarray(c, np.float64), float(r)

    if isinstance(node, Sphere):
        return ball((0, 0, 0), node.radius)
    if isinstance(node, (Box, RoundBox)):
        return ball((0, 0, 0), 0.5 * float(np.linalg.norm(node.size)))
    if isinstance(node, Torus):
        return ball((0, 0, 0), node.major + node.minor)
    if isinstance(node, Capsule):
        a = np.asarray(node.a, float)
        b = np.asarray(node.b, float)
        return ball(0.5 * (a + b), 0.5 * np.linalg.norm(b - a) + node.radius)
    if isinstance(node, Cylinder):
        return ball((0, 0, 0), math.hypot(node.radius, 0.5 * node.height))
    if isinstance(node, (Union, SmoothUnion)):
        bs = [bounding_sphere(c) for c in node.children]
        if not bs or any(b is None for b in bs):
            return None
        pad = node.k / 4.0 if isinstance(node, SmoothUnion) else 0.0
        lo = np.min([c - r for c, r in bs], axis=0)
        hi = np.max([c + r for c, r in bs], axis=0)
        c = 0.5 * (lo + hi)
        return ball(c, max(np.linalg.norm(ci - c) + r for ci, r in bs) + pad)
    if isinstance(node, Intersection):
        bs = [b for b in (bounding_sphere(c) for c in node.children) if b is not None]
        return min(bs, key=lambda b: b[1]) if bs else None
    if isinstance(node, Difference):
        return bounding_sphere(node.children[0])
    if isinstance(node, Transformed):
        b = bounding_sphere(node.child)
        if b is None:
            return None
        m = np.asarray(node.matrix, np.float64)
        sv = np.linalg.svd(m[:3, :3], compute_uv=False)
        return ball(m[:3, :3] @ b[0] + m[:3, 3], b[1] * sv[0])
    if isinstance(node, Grid):
        lo, hi = np.asarray(node.lo, float), np.asarray(node.hi, float)
        return ball(0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo))
    return None


def bounds(node):
    """Conservative object-space box ((lo3), (hi3)) of the surface, or None if unbounded."""
    if isinstance(node, Sphere):
        r = node.radius
        return (-r, -r, -r), (r, r, r)
    if isinstance(node, (Box, RoundBox)):
        h = tuple(0.5 * s for s in node.size)
        return tuple(-c for c in h), h
    if isinstance(node, Torus):
        a = node.major + node.minor
        return (-a, -node.minor, -a), (a, node.minor, a)
    if isinstance(node, Plane):
        return None
    if isinstance(node, Capsule):
        a = np.asarray(node.a, float)
        b = np.asarray(node.b, float)
        return tuple(np.minimum(a, b) - node.radius), tuple(np.maximum(a, b) + node.radius)
    if isinstance(node, Cylinder):
        r, h = node.radius, 0.5 * node.height
        return (-r, -h, -r), (r, h, r)
    if isinstance(node, (Union, SmoothUnion)):
        bs = [bounds(c) for c in node.children]
        if any(b is None for b in bs):
            return None
        pad = node.k / 4.0 if isinstance(node, SmoothUnion) else 0.0
        return (tuple(np.min([b[0] for b in bs], axis=0) - pad),
                tuple(np.max([b[1] for b in bs], axis=0) + pad))
    if isinstance(node, Intersection):
        bs = [b for b in (bounds(c) for c in node.children) if b is not None]
        if not bs:
            return None
        lo = np.max([b[0] for b in bs], axis=0)
        hi = np.min([b[1] for b in bs], axis=0)
        return tuple(lo), tuple(np.maximum(hi, lo))
    if isinstance(node, Difference):
        return bounds(node.children[0])
    if isinstance(node, Transformed):
        b = bounds(node.child)
        if b is None:
            return None
        corners = np.array([[x, y, z] for x in (b[0][0], b[1][0]) for y in (b[0][1], b[1][1])
                            for z in (b[0][2], b[1][2])], np.float64)
        m = np.asarray(node.matrix, np.float64)
        w = corners @ m[:3, :3].T + m[:3, 3]
        return tuple(w.min(axis=0)), tuple(w.max(axis=0))
    if isinstance(node, Grid):
        return tuple(map(float, node.lo)), tuple(map(float, node.hi))
    return None


# ============================================================================ interpreter

@jit
def _len2(a, b):
    return math.sqrt(a * a + b * b)


@jit
def _grid_axis(v, lo, hi, n):
    """Clamp one coordinate to [lo, hi] -> (cell index, fraction in it, squared overshoot)."""
    out2 = 0.0
    if v < lo:
        out2 = (lo - v) * (lo - v)
        v = lo
    elif v > hi:
        out2 = (v - hi) * (v - hi)
        v = hi
    u = (v - lo) / (hi - lo) * (n - 1)
    i = min(int(math.floor(u)), n - 2)
    return i, u - i, out2


@jit
def _grid_value(param, a, px, py, pz):
    """Trilinear level-set value at p (clamped outside, see the module docstring)."""
    ny = int(param[a + 7])
    nz = int(param[a + 8])
    lip = param[a + 9]
    off = int(param[a + 10])
    i, fx, ox2 = _grid_axis(px, param[a], param[a + 3], int(param[a + 6]))
    j, fy, oy2 = _grid_axis(py, param[a + 1], param[a + 4], ny)
    k, fz, oz2 = _grid_axis(pz, param[a + 2], param[a + 5], nz)
    syz = nz
    sx = ny * nz
    base = off + i * sx + j * syz + k
    c000 = param[base]
    c001 = param[base + 1]
    c010 = param[base + syz]
    c011 = param[base + syz + 1]
    c100 = param[base + sx]
    c101 = param[base + sx + 1]
    c110 = param[base + sx + syz]
    c111 = param[base + sx + syz + 1]
    c00 = c000 + (c001 - c000) * fz
    c01 = c010 + (c011 - c010) * fz
    c10 = c100 + (c101 - c100) * fz
    c11 = c110 + (c111 - c110) * fz
    c0 = c00 + (c01 - c00) * fy
    c1 = c10 + (c11 - c10) * fy
    return c0 + (c1 - c0) * fx + lip * math.sqrt(ox2 + oy2 + oz2)


@jit
def _eval_expr(op, arg, param, i0, i1, px, py, pz, ds):
    """Dual-number evaluation of expression code op[i0:i1] -> (g, dg/dx, dg/dy, dg/dz)."""
    sp = 0
    for i in range(i0, i1):
        o = op[i]
        if o == E_X or o == E_Y or o == E_Z or o == E_CONST:
            ds[sp, 1] = 0.0
            ds[sp, 2] = 0.0
            ds[sp, 3] = 0.0
            if o == E_X:
                ds[sp, 0] = px
                ds[sp, 1] = 1.0
            elif o == E_Y:
                ds[sp, 0] = py
                ds[sp, 2] = 1.0
            elif o == E_Z:
                ds[sp, 0] = pz
                ds[sp, 3] = 1.0
            else:
                ds[sp, 0] = param[arg[i]]
            sp += 1
        elif o >= E_ADD and o <= E_POW or o == E_MIN or o == E_MAX:
            sp -= 1
            b = ds[sp, 0]
            a = ds[sp - 1, 0]
            if o == E_ADD:
                ds[sp - 1, 0] = a + b
                for c in range(1, 4):
                    ds[sp - 1, c] += ds[sp, c]
            elif o == E_SUB:
                ds[sp - 1, 0] = a - b
                for c in range(1, 4):
                    ds[sp - 1, c] -= ds[sp, c]
            elif o == E_MUL:
                ds[sp - 1, 0] = a * b
                for c in range(1, 4):
                    ds[sp - 1, c] = ds[sp - 1, c] * b + a * ds[sp, c]
            elif o == E_DIV:
                # IEEE 754 division, written out: Numba raises ZeroDivisionError on a
                # float x / 0.0 (a crash inside a prange kernel), so never divide by 0
                if b != 0.0:
                    q = a / b
                    for c in range(1, 4):
                        ds[sp - 1, c] = (ds[sp - 1, c] - q * ds[sp, c]) / b
                else:
                    # a / +-0 = +-inf (a pole: the estimate g / |grad g| is taken as
                    # +-inf there, far from the surface); 0 / 0 = NaN
                    q = (math.copysign(math.inf, a) * math.copysign(1.0, b)
                         if a != 0.0 and a == a else math.nan)
                    for c in range(1, 4):
                        ds[sp - 1, c] = 0.0 if q == q else math.nan
                ds[sp - 1, 0] = q
            elif o == E_POW:
                const_b = ds[sp, 1] == 0.0 and ds[sp, 2] == 0.0 and ds[sp, 3] == 0.0
                if const_b and b == math.floor(b) and abs(b) < 1e9:
                    v = a ** b if (a != 0.0 or b >= 0.0) else math.inf
                    dv = (b * a ** (b - 1.0) if (a != 0.0 or b >= 1.0)
                          else (0.0 if b == 0.0 else math.inf))
                    ds[sp - 1, 0] = v
                    for c in range(1, 4):
                        ds[sp - 1, c] = dv * ds[sp - 1, c]
                else:
                    v = math.pow(a, b) if a > 0.0 else (0.0 if a == 0.0 and b > 0.0 else math.nan)
                    la = math.log(a) if a > 0.0 else 0.0
                    da = b * math.pow(a, b - 1.0) if a > 0.0 else 0.0
                    ds[sp - 1, 0] = v
                    for c in range(1, 4):
                        ds[sp - 1, c] = da * ds[sp - 1, c] + v * la * ds[sp, c]
            elif o == E_MIN or o == E_MAX:
                take_b = (b < a) if o == E_MIN else (b > a)
                if take_b:
                    for c in range(4):
                        ds[sp - 1, c] = ds[sp, c]
        elif o == E_END:
            break
        else:
            a = ds[sp - 1, 0]
            if o == E_NEG:
                v = -a
                d = -1.0
            elif o == E_SQRT:
                v = math.sqrt(a) if a >= 0.0 else math.nan
                d = 0.5 / v if v > 0.0 else 0.0
            elif o == E_SIN:
                v = math.sin(a)
                d = math.cos(a)
            elif o == E_COS:
                v = math.cos(a)
                d = -math.sin(a)
            elif o == E_TAN:
                v = math.tan(a)
                d = 1.0 + v * v
            elif o == E_ABS:
                v = abs(a)
                d = 1.0 if a >= 0.0 else -1.0
            elif o == E_EXP:
                v = math.exp(a)
                d = v
            else:  # E_LOG
                v = math.log(a) if a > 0.0 else (-math.inf if a == 0.0 else math.nan)
                d = 1.0 / a if a > 0.0 else 0.0
            ds[sp - 1, 0] = v
            for c in range(1, 4):
                ds[sp - 1, c] *= d
    return ds[0, 0], ds[0, 1], ds[0, 2], ds[0, 3]


@jit_inline
def _sd_sphere(x, y, z, r):
    return math.sqrt(x * x + y * y + z * z) - r


@jit_inline
def _sd_box(x, y, z, bx, by, bz):
    qx = abs(x) - bx
    qy = abs(y) - by
    qz = abs(z) - bz
    ox = max(qx, 0.0)
    oy = max(qy, 0.0)
    oz = max(qz, 0.0)
    return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)


@jit_inline
def _primitive(o, a, param, x, y, z):
    """Distance of a primitive op o (OP_SPHERE .. OP_CYLINDER, parameters at param[a])
    at the local point (x, y, z)."""
    if o == OP_SPHERE:
        return _sd_sphere(x, y, z, param[a])
    if o == OP_BOX or o == OP_ROUNDBOX:
        d = _sd_box(x, y, z, param[a], param[a + 1], param[a + 2])
        return d - param[a + 3] if o == OP_ROUNDBOX else d
    if o == OP_TORUS:
        return _len2(_len2(x, z) - param[a], y) - param[a + 1]
    if o == OP_PLANE:
        return param[a] * x + param[a + 1] * y + param[a + 2] * z - param[a + 3]
    if o == OP_CAPSULE:
        ax = x - param[a]
        ay = y - param[a + 1]
        az = z - param[a + 2]
        bx = param[a + 3] - param[a]
        by = param[a + 4] - param[a + 1]
        bz = param[a + 5] - param[a + 2]
        bb = bx * bx + by * by + bz * bz
        h = 0.0 if bb == 0.0 else min(max((ax * bx + ay * by + az * bz) / bb, 0.0), 1.0)
        ax -= h * bx
        ay -= h * by
        az -= h * bz
        return math.sqrt(ax * ax + ay * ay + az * az) - param[a + 6]
    # OP_CYLINDER
    dx = _len2(x, z) - param[a]
    dy = abs(y) - param[a + 1]
    return min(max(dx, dy), 0.0) + _len2(max(dx, 0.0), max(dy, 0.0))


@jit_inline
def _combine(o, a, param, vs, sp):
    """Pop the operands of the CSG op o from the value stack vs[:sp] and push the result;
    -> the new stack size."""
    if o == OP_SMOOTH_UNION:
        kk = param[a]
        first = sp - int(param[a + 1])
        v = vs[first]
        for k in range(first + 1, sp):
            w = vs[k]
            h = max(kk - abs(v - w), 0.0) / kk
            v = min(v, w) - h * h * kk * 0.25
    else:
        first = sp - a
        v = vs[first]
        if o == OP_UNION:
            for k in range(first + 1, sp):
                v = min(v, vs[k])
        elif o == OP_INTERSECT:
            for k in range(first + 1, sp):
                v = max(v, vs[k])
        else:
            for k in range(first + 1, sp):
                v = max(v, -vs[k])
    vs[first] = v
    return first + 1


def _eval_program(op, arg, param, start, end, px, py, pz, vs, xs, ds):
    """Field value of the program op[start:end] at world point p.

    Scratch: vs (depth,) float64 value stack, xs (xdepth, 3) float64 point stack, ds
    (depth, 4) float64 dual stack; sizes from :class:`Program` (``depth``, ``xdepth``).
    The current point lives in x, y, z (xs keeps the points of the enclosing transforms).
    Programs without grids and expressions are evaluated faster by
    :func:`_eval_program_lean` (the sphere tracer's march picks it per program).
    """
    sp = 0
    xp = 0
    x = px
    y = py
    z = pz
    xs[0, 0] = px
    xs[0, 1] = py
    xs[0, 2] = pz
    i = start
    while i < end:
        o = op[i]
        a = arg[i]
        if o < OP_BOUND_SPHERE:
            vs[sp] = _primitive(o, a, param, x, y, z)
            sp += 1
        elif o >= OP_UNION and o <= OP_SMOOTH_UNION:
            sp = _combine(o, a, param, vs, sp)
        elif o == OP_PUSH_XFORM:
            x, y, z = _push(param, a, x, y, z)
            xp += 1
            xs[xp, 0] = x
            xs[xp, 1] = y
            xs[xp, 2] = z
        elif o == OP_POP_XFORM:
            xp -= 1
            x = xs[xp, 0]
            y = xs[xp, 1]
            z = xs[xp, 2]
            vs[sp - 1] *= param[a]
        elif o == OP_GRID:
            vs[sp] = _grid_value(param, a, x, y, z)
            sp += 1
        elif o == OP_EXPR:
            g, gx, gy, gz = _eval_expr(op, arg, param, i + 1, a, x, y, z, ds[sp:])
            gl = math.sqrt(gx * gx + gy * gy + gz * gz)
            vs[sp] = g / max(gl, GRAD_FLOOR)
            sp += 1
            i = a
            continue
        i += 1
    return vs[0]


def _eval_program_lean(op, arg, param, start, end, px, py, pz, vs, xs):
    """:func:`_eval_program` for a program without OP_GRID and OP_EXPR ops
    (:func:`is_lean`), with the same value bit for bit.  Without the call sites of those
    two long ops the loop compiles to about a third of the time per op (measured: 18
    against 47 ns per evaluation of the csg benchmark's 5-op program)."""
    sp = 0
    xp = 0
    x = px
    y = py
    z = pz
    xs[0, 0] = px
    xs[0, 1] = py
    xs[0, 2] = pz
    for i in range(start, end):
        o = op[i]
        a = arg[i]
        if o < OP_BOUND_SPHERE:
            vs[sp] = _primitive(o, a, param, x, y, z)
            sp += 1
        elif o >= OP_UNION and o <= OP_SMOOTH_UNION:
            sp = _combine(o, a, param, vs, sp)
        elif o == OP_PUSH_XFORM:
            x, y, z = _push(param, a, x, y, z)
            xp += 1
            xs[xp, 0] = x
            xs[xp, 1] = y
            xs[xp, 2] = z
        elif o == OP_POP_XFORM:
            xp -= 1
            x = xs[xp, 0]
            y = xs[xp, 1]
            z = xs[xp, 2]
            vs[sp - 1] *= param[a]
    return vs[0]


#: rays marched side by side by the batch sphere tracer (one interpreter pass evaluates
#: the program at LANES points): the op dispatch is paid once for the lanes, and their
#: independent arithmetic overlaps (ILP) where one ray's steps wait on each other
LANES = 8


@fused
def eval_program_lanes(op, arg, param, start, end, px, py, pz, vs, xs, out):
    """:func:`_eval_program_lean` at LANES points at once: out[k] = f(px[k], py[k], pz[k]),
    each the same value bit for bit (the same operations per lane).

    Scratch: vs (depth, LANES) value stack, xs (xdepth, 3, LANES) point stack (the
    current point of each lane is xs[xp, :, k]); px, py, pz, out (LANES,)."""
    # the lane loops run to vs.shape[1] (= LANES), not the constant: with a trip count
    # LLVM does not know, it vectorises them (and checks at run time that the arrays do
    # not overlap), where it unrolled the constant 8 iterations into scalar code: half
    # the time per point on the csg benchmark
    nl = vs.shape[1]
    sp = 0
    xp = 0
    for k in range(nl):
        xs[0, 0, k] = px[k]
        xs[0, 1, k] = py[k]
        xs[0, 2, k] = pz[k]
    for i in range(start, end):
        o = op[i]
        a = arg[i]
        if o < OP_BOUND_SPHERE:
            _primitive_lanes(o, a, param, xs, xp, vs, sp)
            sp += 1
        elif o >= OP_UNION and o <= OP_SMOOTH_UNION:
            first = _combine_lanes(o, a, param, vs, sp)
            sp = first + 1
        elif o == OP_PUSH_XFORM:
            for k in range(nl):
                x, y, z = _push(param, a, xs[xp, 0, k], xs[xp, 1, k], xs[xp, 2, k])
                xs[xp + 1, 0, k] = x
                xs[xp + 1, 1, k] = y
                xs[xp + 1, 2, k] = z
            xp += 1
        elif o == OP_POP_XFORM:
            xp -= 1
            for k in range(nl):
                vs[sp - 1, k] *= param[a]
    for k in range(nl):
        out[k] = vs[0, k]


@jit_inline
def _primitive_lanes(o, a, param, xs, xp, vs, sp):
    """vs[sp, k] = :func:`_primitive` at each lane's point xs[xp, :, k].  The op is
    dispatched once, outside the loop over the lanes, so that each loop is straight-line
    arithmetic on the lanes' columns (which LLVM vectorises); each lane's value is the
    scalar helper's, bit for bit."""
    nl = vs.shape[1]
    if o == OP_SPHERE:
        r = param[a]
        for k in range(nl):
            vs[sp, k] = _sd_sphere(xs[xp, 0, k], xs[xp, 1, k], xs[xp, 2, k], r)
    elif o == OP_BOX:
        bx = param[a]
        by = param[a + 1]
        bz = param[a + 2]
        for k in range(nl):
            vs[sp, k] = _sd_box(xs[xp, 0, k], xs[xp, 1, k], xs[xp, 2, k], bx, by, bz)
    elif o == OP_TORUS:
        big = param[a]
        small = param[a + 1]
        for k in range(nl):
            x = xs[xp, 0, k]
            y = xs[xp, 1, k]
            z = xs[xp, 2, k]
            u = math.sqrt(x * x + z * z) - big          # _len2 written out (a call would
            vs[sp, k] = math.sqrt(u * u + y * y) - small  # keep the loop scalar)
    else:
        for k in range(LANES):
            vs[sp, k] = _primitive(o, a, param, xs[xp, 0, k], xs[xp, 1, k], xs[xp, 2, k])


@jit_inline
def _combine_lanes(o, a, param, vs, sp):
    """:func:`_combine` on each lane's column of vs (depth, LANES); -> the result's slot."""
    nl = vs.shape[1]
    if o == OP_SMOOTH_UNION:
        kk = param[a]
        first = sp - int(param[a + 1])
        for lane in range(nl):
            v = vs[first, lane]
            for k in range(first + 1, sp):
                w = vs[k, lane]
                h = max(kk - abs(v - w), 0.0) / kk
                v = min(v, w) - h * h * kk * 0.25
            vs[first, lane] = v
        return first
    first = sp - a
    for k in range(first + 1, sp):
        if o == OP_UNION:
            for lane in range(nl):
                vs[first, lane] = min(vs[first, lane], vs[k, lane])
        elif o == OP_INTERSECT:
            for lane in range(nl):
                vs[first, lane] = max(vs[first, lane], vs[k, lane])
        else:
            for lane in range(nl):
                vs[first, lane] = max(vs[first, lane], -vs[k, lane])
    return first


@jit_inline
def _push(param, a, x, y, z):
    """M^-1 (x, y, z, 1) of an OP_PUSH_XFORM with its rows at param[a:a+12]."""
    return (param[a] * x + param[a + 1] * y + param[a + 2] * z + param[a + 3],
            param[a + 4] * x + param[a + 5] * y + param[a + 6] * z + param[a + 7],
            param[a + 8] * x + param[a + 9] * y + param[a + 10] * z + param[a + 11])


@jit
def is_lean(op, start, end):
    """Whether op[start:end] has no OP_GRID or OP_EXPR (:func:`_eval_program_lean` applies;
    the scan stops at the first OP_EXPR, whose code follows it)."""
    for i in range(start, end):
        if op[i] == OP_GRID or op[i] == OP_EXPR:
            return False
    return True


# without reference counting (``hot``): they allocate nothing, and a function that counts
# references increfs and decrefs (atomically) each array argument at every call, once per
# step of a march
eval_program = hot(_eval_program)
eval_program_lean = hot(_eval_program_lean)
#: the lean interpreter inlined at the Numba-IR level, for the one call site of the
#: sphere tracer's march: a call between Numba functions passes each of the six arrays
#: as a seven-field struct, which cost as much as the evaluation itself (measured); the
#: general interpreter is called there (see sphere_tracing.sphere_trace)
eval_program_lean_inline = jit_inline(_eval_program_lean)


@parallel
def eval_points(op, arg, param, depth, xdepth, points, out):
    """out[i] = field at points[i] (prange over points)."""
    n = points.shape[0]
    for i in prange(n):
        vs = np.empty(depth)
        xs = np.empty((xdepth, 3))
        ds = np.empty((depth, 4))
        # typed start, not a literal 0: each literal type compiles the interpreter again
        out[i] = eval_program(op, arg, param, np.int64(0), np.int64(op.shape[0]),
                              points[i, 0], points[i, 1], points[i, 2], vs, xs, ds)


@parallel
def gradient_points(op, arg, param, depth, xdepth, points, h, out):
    """Central-difference gradient (f(p + h e) - f(p - h e)) / 2h, not normalised."""
    n = points.shape[0]
    m = np.int64(op.shape[0])
    z = np.int64(0)         # typed, not a literal (see eval_points)
    for i in prange(n):
        vs = np.empty(depth)
        xs = np.empty((xdepth, 3))
        ds = np.empty((depth, 4))
        px = points[i, 0]
        py = points[i, 1]
        pz = points[i, 2]
        for c in range(3):
            ex = h if c == 0 else 0.0
            ey = h if c == 1 else 0.0
            ez = h if c == 2 else 0.0
            fp = eval_program(op, arg, param, z, m, px + ex, py + ey, pz + ez, vs, xs, ds)
            fm = eval_program(op, arg, param, z, m, px - ex, py - ey, pz - ez, vs, xs, ds)
            out[i, c] = (fp - fm) / (2.0 * h)


# ============================================================================ Python API

def as_program(tree_or_program) -> Program:
    if isinstance(tree_or_program, Program):
        return tree_or_program
    return compile_tree(tree_or_program)


def _points(points) -> np.ndarray:
    p = np.ascontiguousarray(points, np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must be (n, 3), got shape {p.shape}")
    return p


def evaluate(tree_or_program, points) -> np.ndarray:
    """Field values at points (n, 3) -> (n,) float64: negative inside, 0 on the surface."""
    prog = as_program(tree_or_program)
    p = _points(points)
    out = np.empty(p.shape[0])
    eval_points(prog.op, prog.arg, prog.param, prog.depth, prog.xdepth, p, out)
    return out


def inside(tree_or_program, points) -> np.ndarray:
    """(n,) bool: f(p) < 0."""
    return evaluate(tree_or_program, points) < 0.0


def gradient(tree_or_program, points, h: float = 1e-5) -> np.ndarray:
    """Central-difference gradient of the field at points (n, 3) -> (n, 3) float64."""
    prog = as_program(tree_or_program)
    p = _points(points)
    out = np.empty((p.shape[0], 3))
    gradient_points(prog.op, prog.arg, prog.param, prog.depth, prog.xdepth, p, float(h), out)
    return out


def polygonize(tree_or_program, lo, hi, resolution: int):
    """Marching cubes (geometry/marching_cubes.py) of the zero set inside the box [lo, hi].

    The box is sampled at ``resolution`` points per axis along its longest side (the
    others proportionally, at least 2), sample-at-corners; the box is padded by one
    cell on every side so a surface touching the box still closes.  Returns
    (vertices (n, 3) float64, faces (m, 3) int32 CCW seen from outside, normals (n, 3)
    unit from the field gradient).
    """
    from .marching_cubes import marching_cubes
    prog = as_program(tree_or_program)
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    ext = hi - lo
    if not np.all(np.isfinite(ext)) or not np.all(ext > 0):
        raise ImplicitError("marching cubes needs finite bounds with lo < hi")
    step = ext.max() / max(int(resolution) - 1, 1)
    lo = lo - step
    hi = hi + step
    counts = np.maximum(np.ceil((hi - lo) / step).astype(int) + 1, 2)
    axes = [lo[c] + step * np.arange(counts[c]) for c in range(3)]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    pts = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    vol = evaluate(prog, pts).reshape(tuple(counts))
    bad = np.isnan(vol)
    if bad.any():
        where = pts[int(np.flatnonzero(bad.ravel())[0])]
        raise ImplicitError(
            f"the implicit field is NaN (undefined) at {int(bad.sum())} of {bad.size} "
            "samples of its bounds, e.g. at (" + ", ".join(f"{c:.4g}" for c in where)
            + "): check the expression (0/0, sqrt or log of a negative, inf - inf)")
    inf = np.isinf(vol)
    if inf.all():
        raise ImplicitError("the implicit field is infinite at every sample of its bounds "
                            "(a division by zero?): no surface to polygonise")
    if inf.any():          # a pole (1/0): keep its sign, at a finite size marching cubes takes
        finite = np.abs(vol[~inf])
        big = 10.0 * (float(finite.max()) if finite.size else 1.0) + 1.0
        vol = np.where(inf, np.sign(vol) * big, vol)
    if not (vol.min() < 0.0 < vol.max()):
        raise ImplicitError("the implicit surface does not cross its bounds (no surface "
                            "to polygonise: check 'bounds' and the field)")
    verts, faces = marching_cubes(vol, 0.0, step, lo)      # CCW seen from outside (f > 0)
    g = gradient(prog, verts, 1e-3 * step)
    ln = np.linalg.norm(g, axis=1, keepdims=True)
    normals = np.where(ln > 0, g / np.maximum(ln, 1e-300), 0.0)
    return verts, faces, normals


def concat_programs(programs: Sequence[Program]):
    """Concatenate programs for one kernel table -> (op, arg, param, start (k,), end (k,)).

    Parameter indices are shifted by each program's parameter offset, the resume index of
    OP_EXPR by its op offset, and the grid data offset stored in an OP_GRID's parameters
    by the parameter offset.
    """
    ops, args, params, start, end = [], [], [], [], []
    n_op = 0
    n_par = 0
    for p in programs:
        a = p.arg.astype(np.int64).copy()
        par = p.param.copy()
        grid = np.flatnonzero(p.op == OP_GRID)
        for g in grid:
            par[p.arg[g] + 10] += n_par
        expr = p.op == OP_EXPR
        a[expr] += n_op
        a[~expr] += n_par
        ops.append(p.op)
        args.append(a)
        params.append(par)
        start.append(n_op)
        n_op += p.op.shape[0]
        end.append(n_op)
        n_par += par.shape[0]
    if not programs:
        return (np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(1, np.float64),
                np.zeros(0, np.int32), np.zeros(0, np.int32))
    return (np.ascontiguousarray(np.concatenate(ops), np.int32),
            np.ascontiguousarray(np.concatenate(args), np.int32),
            np.ascontiguousarray(np.concatenate(params), np.float64),
            np.asarray(start, np.int32), np.asarray(end, np.int32))


MAX_GRID_SAMPLES = 1 << 27       # 128 Mi samples: 1 GiB as float64


def _check_npy_header(path) -> None:
    """Read only the ``.npy`` header and refuse a shape the file cannot hold (or that is
    absurdly large) before numpy allocates it: a 120-byte file may claim 10^15 samples."""
    from numpy.lib import format as npf
    with open(path, "rb") as f:
        try:
            version = npf.read_magic(f)
            if version == (1, 0):
                shape, _order, dtype = npf.read_array_header_1_0(f)
            else:
                shape, _order, dtype = npf.read_array_header_2_0(f)
        except (ValueError, TypeError, SyntaxError) as e:
            raise ImplicitError(f"grid file {path}: not a .npy array ({e})") from None
        offset = f.tell()
        f.seek(0, 2)
        size = f.tell()
    count = math.prod(int(n) for n in shape)
    if count > MAX_GRID_SAMPLES:
        raise ImplicitError(f"grid file {path}: shape {tuple(shape)} has {count} samples; "
                            f"at most {MAX_GRID_SAMPLES}")
    if dtype.itemsize * count > size - offset:
        raise ImplicitError(f"grid file {path}: the header claims shape {tuple(shape)} "
                            f"({dtype.itemsize * count} bytes of data) but the file holds "
                            f"{size - offset} bytes")


def load_grid(path) -> np.ndarray:
    """Read a voxel grid from a ``.npy`` file (no pickles) -> (nx, ny, nz) float64.

    The header is checked against the file size and MAX_GRID_SAMPLES before reading."""
    try:
        _check_npy_header(path)
        v = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ImplicitError(f"grid file not found: {path}") from None
    except (OSError, ValueError) as e:
        raise ImplicitError(f"cannot read grid file {path}: {e}") from None
    if not isinstance(v, np.ndarray) or v.ndim != 3 or min(v.shape) < 2:
        raise ImplicitError(f"grid file {path}: expected a 3D array with at least 2 samples "
                            f"per axis, got shape {getattr(v, 'shape', None)}")
    if not np.issubdtype(v.dtype, np.number) or np.issubdtype(v.dtype, np.complexfloating):
        raise ImplicitError(f"grid file {path}: expected real numbers, got dtype {v.dtype}")
    v = v.astype(np.float64)
    if not np.isfinite(v).all():
        raise ImplicitError(f"grid file {path}: the grid holds NaN or infinite values")
    return v


def object_mesh(tree, box=None, resolution: int = 64):
    """Object-space marching-cubes mesh of an implicit tree for the rasterizer ->
    (positions, faces, normals, None).  ``box`` (lo, hi): the scene's ``bounds``, else
    the tree's conservative :func:`bounds`."""
    b = box if box is not None else bounds(tree)
    if b is None:
        raise ImplicitError("an unbounded implicit surface needs 'bounds'")
    v, f, n = polygonize(tree, b[0], b[1], resolution)
    return v, f, n, None
