"""``implicit:`` objects: trees of signed-distance primitives, CSG, algebraic expressions
and voxel level sets (:mod:`cgrender.geometry.implicit`)."""
from __future__ import annotations

import math

import numpy as np

from ...errors import Location, SceneError
from .. import schema
from ..params import (
    ANY,
    POS,
    Context,
    Param,
    Range,
    Table,
    Value,
    article,
    expect_map,
    fail,
    fields_of,
    fmt,
    got,
    integer,
    join,
    real_in,
    show_default,
    string,
    vec_of,
)
from .primitives import OBJECT_COMMON
from .transform import transform

__all__ = ["SDF_PARAMS", "implicit_object", "box_bounds"]


def _sdf(kind: str, *params: tuple) -> Table:
    return Table(f"{kind} node", [Param(k, t, check, default) for k, t, check, default in params])


# SDF parameters (empty or null for all the defaults); docs/scene-format.md shows them
_RADIUS = real_in(POS)
SDF_PARAMS: dict[str, Table] = {
    "sphere": _sdf("sphere", ("radius", "number", _RADIUS, 1.0)),
    "box": _sdf("box", ("size", "vec3", vec_of(3, POS), (1.0, 1.0, 1.0))),
    "rounded_box": _sdf("rounded_box", ("size", "vec3", vec_of(3, POS), (1.0, 1.0, 1.0)),
                        ("radius", "number", _RADIUS, 0.1)),
    "torus": _sdf("torus", ("major", "number", _RADIUS, 1.0),
                  ("minor", "number", _RADIUS, 0.25)),
    "plane": _sdf("plane", ("normal", "vec3", vec_of(3, ANY), (0.0, 1.0, 0.0)),
                  ("offset", "number", real_in(ANY), 0.0)),
    "capsule": _sdf("capsule", ("a", "vec3", vec_of(3, ANY), (0.0, -0.5, 0.0)),
                    ("b", "vec3", vec_of(3, ANY), (0.0, 0.5, 0.0)),
                    ("radius", "number", _RADIUS, 0.25)),
    "cylinder": _sdf("cylinder", ("radius", "number", _RADIUS, 0.5),
                     ("height", "number", _RADIUS, 1.0)),
}
_SMOOTH_K = 0.1          # smooth_union blend radius when `k` is not given
_LIPSCHITZ = 2.0         # an expression's Lipschitz factor when `lipschitz` is not given

# docs/scene-format.md's node table: kind -> (value, extra keys, field); an SDF kind's
# value is its parameter mapping, written from SDF_PARAMS with the note given here
_NODE_DOC = {
    "sphere": ("", "", "exact: ‖p‖ − r"),
    "box": ("(full extents, centred)", "", "exact"),
    "rounded_box": ("(outer size; radius ≤ min(size)/2)", "", "exact"),
    "torus": ("(ring in the xz plane)", "", "exact"),
    "plane": ("(n·p = offset, n normalised)", "", "exact, unbounded"),
    "capsule": ("", "", "exact"),
    "cylinder": ("(capped, axis y, centred)", "", "exact"),
    "union": ("list of ≥ 1 nodes", "", "min (exact outside)"),
    "intersection": ("list of ≥ 1 nodes", "", "max (a bound)"),
    "difference": ("list of ≥ 2 nodes: the first minus the others", "",
                   "max(a, −b, …) (a bound)"),
    "smooth_union": ("list of ≥ 1 nodes", f"`k` (> 0, default {fmt(_SMOOTH_K)})",
                     "polynomial smooth minimum with blend radius k"),
    "expression": ("string in x, y, z", f"`lipschitz` (≥ 1, default {fmt(_LIPSCHITZ)})",
                   "algebraic surface g = 0, see below; unbounded"),
    "grid": ("path of a `.npy` 3D array", "`bounds` (**required**)",
             "trilinear level set, see below"),
}


def markdown() -> str:
    """The docs table of implicit node kinds, with each SDF kind's defaults."""
    rows = ["| node | value | extra keys | field (object space; negative inside) |",
            "|---|---|---|---|"]
    for kind, (value, extra, field) in _NODE_DOC.items():
        if kind in SDF_PARAMS:
            t = SDF_PARAMS[kind]
            mapping = ", ".join(f"{k}: {show_default(t.default(k))}" for k in t)
            value = f"`{{{mapping}}}`" + (f" {value}" if value else "")
        rows.append(f"| `{kind}` | {value} | {extra} | {field} |")
    return "\n".join(rows) + "\n"


_CSG_KINDS = ("union", "intersection", "difference", "smooth_union")
_IMPLICIT_NODE_KINDS = (*SDF_PARAMS, *_CSG_KINDS, "expression", "grid")
_IMPLICIT_NODE_EXTRA = {"smooth_union": ("k",), "expression": ("lipschitz",), "grid": ("bounds",)}
_MAX_IMPLICIT_DEPTH = 64


def box_bounds(v: Value, key: str, at: Context) -> tuple:
    """``[[lo x, y, z], [hi x, y, z]]`` with lo < hi on every axis."""
    if v.kind != "seq" or len(v.value) != 2:
        fail(v, key, f"expected [[lo x, y, z], [hi x, y, z]], got {got(v)}")
    lo = at.vec(v.value[0], join(key, 0))
    hi = at.vec(v.value[1], join(key, 1))
    if not all(h > l for l, h in zip(lo, hi)):
        fail(v, key, "bounds need lo < hi on every axis")
    return lo, hi


def _expression_node(v: Value, key: str, lipschitz: float):
    from ...geometry import implicit as imp
    text = string(v, key, "an expression string")
    try:
        return imp.Expression(text, lipschitz)
    except imp.ImplicitError as e:
        loc = v.loc
        if loc is not None and e.column is not None and "\n" not in v.text:
            loc = Location(loc.file, loc.line, loc.col + (0 if v.plain else 1) + e.column - 1)
        raise SceneError(f"invalid expression: {e.message}", location=loc, key=key) from None


_MAX_IMPLICIT_NODES = 10_000     # nodes of the tree with every YAML alias expanded


def _implicit_node(v: Value, key: str, at: Context, depth: int = 0,
                   memo: dict | None = None):
    """One node of an implicit tree (kinds: _IMPLICIT_NODE_KINDS) -> geometry.implicit node.

    A YAML alias (``*c0``) is one Value object used several times: ``memo`` (id -> (node,
    expanded node count)) builds it once.  The field program still holds every use, so
    the expanded count is bounded (an "alias bomb" of nested 8-way unions grows as 8^d).
    """
    memo = {} if memo is None else memo
    hit = memo.get(id(v))
    if hit is not None:
        return hit[0]
    node = _implicit_node_build(v, key, at, depth, memo)
    count = 1
    if v.kind == "map":
        for kind in _CSG_KINDS:
            c = v.value.get(kind, (None, None))[1]
            if c is not None and c.kind == "seq":
                count += sum(memo[id(x)][1] for x in c.value if id(x) in memo)
    if count > _MAX_IMPLICIT_NODES:
        fail(v, key, f"implicit tree has {count} nodes with its YAML aliases expanded; "
                      f"at most {_MAX_IMPLICIT_NODES}")
    memo[id(v)] = (node, count)
    return node


def _implicit_node_build(v: Value, key: str, at: Context, depth: int, memo: dict):
    from ...geometry import implicit as imp
    if depth > _MAX_IMPLICIT_DEPTH:
        fail(v, key, f"implicit tree nested deeper than {_MAX_IMPLICIT_DEPTH} levels")
    if v.kind == "scalar" and isinstance(v.value, str):
        return _expression_node(v, key, _LIPSCHITZ)   # shorthand for {expression: ...}
    raw = expect_map(v, key, "an implicit node")
    kinds = [k for k in _IMPLICIT_NODE_KINDS if k in raw]
    if len(kinds) != 1:
        found = "none of them" if not kinds else "several: " + ", ".join(kinds)
        fail(v, key, f"an implicit node needs exactly one kind key, got {found} "
                      f"(kinds: {', '.join(_IMPLICIT_NODE_KINDS)})")
    kind = kinds[0]
    f = fields_of(v, key, (kind, "transform", *_IMPLICIT_NODE_EXTRA.get(kind, ())),
                f"{article(kind)} node")
    kkey = join(key, kind)
    val = f[kind]
    if kind in SDF_PARAMS:
        spec = SDF_PARAMS[kind]
        pf = {} if (val.kind == "scalar" and val.value is None) else fields_of(
            val, kkey, spec, f"{article(kind)} node's parameters")
        p = spec.values(pf, kkey, at)
        if kind == "sphere":
            node = imp.Sphere(p["radius"])
        elif kind == "box":
            node = imp.Box(p["size"])
        elif kind == "rounded_box":
            if p["radius"] > 0.5 * min(p["size"]):
                fail(pf.get("radius", val), join(kkey, "radius"),
                      f"the edge radius must be <= half the smallest size "
                      f"({fmt(0.5 * min(p['size']))})")
            node = imp.RoundBox(p["size"], p["radius"])
        elif kind == "torus":
            node = imp.Torus(p["major"], p["minor"])
        elif kind == "plane":
            if math.hypot(*p["normal"]) == 0.0:
                fail(pf.get("normal", val), join(kkey, "normal"),
                     "the plane normal must be nonzero")
            node = imp.Plane(p["normal"], p["offset"])
        elif kind == "capsule":
            node = imp.Capsule(p["a"], p["b"], p["radius"])
        else:
            node = imp.Cylinder(p["radius"], p["height"])
    elif kind in _CSG_KINDS:
        need = 2 if kind == "difference" else 1
        if val.kind != "seq" or len(val.value) < need:
            fail(val, kkey, f"expected a list of {need} or more implicit nodes, got {got(val)}")
        children = tuple(_implicit_node(c, join(kkey, i), at, depth + 1, memo)
                         for i, c in enumerate(val.value))
        if kind == "union":
            node = imp.Union(children)
        elif kind == "intersection":
            node = imp.Intersection(children)
        elif kind == "difference":
            node = imp.Difference(children)
        else:
            k = at.real(f["k"], join(key, "k"), POS) if "k" in f else _SMOOTH_K
            node = imp.SmoothUnion(children, k)
    elif kind == "expression":
        lip = (at.real(f["lipschitz"], join(key, "lipschitz"), Range(lo=1.0))
               if "lipschitz" in f else _LIPSCHITZ)
        node = _expression_node(val, kkey, lip)
    else:
        path = at.path(val, kkey)
        if path.suffix.lower() != ".npy":
            fail(val, kkey, f"expected a .npy voxel grid file, got {path.name!r}")
        if "bounds" not in f:
            fail(v, join(key, "bounds"), "missing required key 'bounds' for a grid node")
        lo, hi = box_bounds(f["bounds"], join(key, "bounds"), at)
        try:
            node = imp.Grid(imp.load_grid(path), lo, hi)
        except imp.ImplicitError as e:
            fail(val, kkey, e.message)
    if "transform" in f:
        m = transform(f["transform"], join(key, "transform"), at)
        node = imp.Transformed(node, np.array(m))
    return node


def implicit_object(v: Value, key: str, raw: dict, at: Context) -> tuple[dict, dict]:
    """``implicit: <node>`` objects with optional ``bounds`` and ``resolution``."""
    from ...geometry import implicit as imp
    f = fields_of(v, key, ("implicit", "bounds", "resolution", *OBJECT_COMMON),
                "an implicit object")
    tree = _implicit_node(f["implicit"], join(key, "implicit"), at)
    box = box_bounds(f["bounds"], join(key, "bounds"), at) if "bounds" in f else None
    if box is None and imp.bounds(tree) is None:
        fail(f["implicit"], join(key, "bounds"), "the surface is unbounded (it has a plane "
              "or an expression outside an intersection with a bounded shape): give 'bounds'")
    res = integer(f["resolution"], join(key, "resolution"), 4, 1024) if "resolution" in f else 64
    return f, {"kind": schema.ImplicitObject, "tree": tree, "bounds": box, "resolution": res}

