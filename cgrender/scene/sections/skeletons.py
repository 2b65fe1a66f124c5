"""``skeleton:`` objects (a posed stick figure: joints or a BVH motion, poses, IK handles
and aim constraints) and ``skin:`` objects (a mesh or primitive deformed by one)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ...errors import SceneError
from .. import schema
from ..params import (
    INHERIT,
    NONNEG,
    POS,
    REQUIRED,
    Context,
    Param,
    Range,
    Table,
    Value,
    a_bool,
    choice,
    expect_map,
    fail,
    fields_of,
    fmt,
    got,
    int_in,
    integer,
    is_track,
    join,
    one_of,
    real_in,
    require,
    string,
    suggest,
)
from .primitives import OBJECT_COMMON, PRIMITIVES, param_owners
from .transform import EULER_ORDERS, rotation, transform

__all__ = ["skeleton_spec", "skeleton_object", "skin_object"]

def _given(v, k, at):        # read by skeleton_spec / skin_object themselves
    raise AssertionError("read by the skeleton parser")  # pragma: no cover


_IR = schema.SkeletonObject
_JOINT_RADIUS = 1.6          # x bone_radius when joint_radius is not given
SKELETON = Table("skeleton", [
    Param("motion", "path", _given, None,
          "a BVH file, played at the scene time (frames interpolated by slerp; time 0 = the "
          "first motion line). A joint's position channels are its local translation (they "
          "replace its `OFFSET` on their axes, for the root too); the `OFFSET`s are the rest "
          "pose", shown="—"),
    Param("scale", "number > 0", real_in(POS), INHERIT,
          "motion only: multiplies offsets and positions (0.056444: CMU units → metres)"),
    Param("root_motion", "`keep`, `remove_horizontal`, `remove`",
          one_of(("keep", "remove_horizontal", "remove")), INHERIT,
          "motion only: hold the root's x/z (or all) position channels at frame 0"),
    Param("loop", "bool", a_bool, INHERIT, "motion only: wrap the time around the clip"),
    Param("joints", "list of joints", _given, None,
          "a skeleton defined in the file (exactly one of `motion` / `joints`)", shown="—"),
    Param("poses", "mapping name → {joint: rotation}", _given, None, "a pose library",
          shown="{}"),
    Param("pose", "string, or mapping name → weight", _given, None,
          "the library entry applied: sets the local rotation of every joint it names. "
          "Weights (`pose: {relax: 0.3, reach: 0.7}`, each a number ≥ 0 or a keyframe track) "
          "blend entries instead: per joint, the weighted quaternion average (Markley's "
          "eigenvector method; for two rotations a point on their slerp arc) of each entry's "
          "rotation (the base pose's where an entry does not name the joint) and the base "
          "pose with weight max(0, 1 − Σw); weights summing past 1 are normalised; a joint "
          "with one nonzero weight takes that rotation exactly", shown="—"),
    Param("ik", "IK handle or list", _given, None,
          "inverse kinematics handles, solved in order", shown="[]"),
    Param("aim", "aim constraint or list", _given, None,
          "look-at constraints, applied after IK", shown="[]"),
    Param("bone_radius", "number > 0", real_in(POS), INHERIT, "cylinder radius"),
    Param("joint_radius", "number > 0", real_in(POS), None, "sphere radius",
          shown=f"{fmt(_JOINT_RADIUS)} × bone_radius"),
], defaults={**{f: getattr(_IR, f) for f in ("root_motion", "loop", "bone_radius")},
             "scale": _IR.motion_scale})
_SKELETON_KEYS = SKELETON.keys
_JOINT_KEYS = ("name", "parent", "offset", "rotation", "order", "limits", "swing", "twist",
               "twist_axis")
_IK_KEYS = ("name", "end", "chain", "target", "solver")
_AIM_KEYS = ("joint", "target", "axis")
_SKIN_METHODS = ("lbs", "dqs")
SKIN = Table("skin", [
    Param("skeleton", "a skeleton mapping (as above)", _given, REQUIRED,
          "the rig (not drawn; use a YAML anchor to share it with a `skeleton:` object)"),
    Param("mesh", "path", _given, None,
          "the mesh file (exactly one of `mesh` / `primitive`)", shown="—"),
    Param("primitive", "primitive name + its parameters", _given, None,
          "an analytic primitive as the mesh", shown="—"),
    Param("bind", "transform", _given, None,
          "places the mesh in the skeleton's space at bind time", shown="identity"),
    Param("method", "`lbs` or `dqs`", one_of(_SKIN_METHODS), INHERIT,
          "linear blend or dual-quaternion skinning"),
    Param("weights", "`auto` or mapping joint → list of per-vertex weights", _given, INHERIT,
          "`auto`: inverse-distance to the bones, `influences` nearest; explicit lists are "
          "normalised per vertex (one value per mesh vertex, in file order)"),
    Param("influences", "int in [1, 8]", int_in(1, 8), INHERIT,
          "bones per vertex for automatic weights"),
], defaults=schema.SkinnedObject)
_SKIN_KEYS = SKIN.keys


def _list_of_maps(v: Value, key: str, what: str) -> list[Value]:
    if v.kind == "map":           # a single entry may be written without the list
        return [v]
    if v.kind != "seq":
        fail(v, key, f"expected a list of {what}, got {got(v)}")
    return list(v.value)


def _limits(v: Value, key: str, at: Context) -> tuple:
    if v.kind != "seq" or len(v.value) != 3:
        fail(v, key, f"expected 3 [lo, hi] ranges in degrees (one per Euler angle), got {got(v)}")
    out = []
    for i, r in enumerate(v.value):
        lo, hi = at.vec(r, join(key, i), 2)
        if hi < lo:
            fail(r, join(key, i), f"the upper limit ({fmt(hi)}) is below the lower ({fmt(lo)})")
        out.append((lo, hi))
    return tuple(out)


def _swing_twist(jf: dict, key: str, at: Context) -> tuple | None:
    """A joint's ``swing`` (cone half-angle, degrees in [0, 180]), ``twist`` ([lo, hi]
    degrees within [-180, 180]) and ``twist_axis`` (nonzero vector) -> Joint.swing_twist."""
    if not any(k in jf for k in ("swing", "twist", "twist_axis")):
        return None
    if "swing" not in jf and "twist" not in jf:
        fail(jf["twist_axis"], join(key, "twist_axis"), "'twist_axis' needs 'swing' or 'twist'")
    cone = (at.real(jf["swing"], join(key, "swing"), Range(lo=0.0, hi=180.0))
            if "swing" in jf else None)
    tw = None
    if "twist" in jf:
        lo, hi = at.vec(jf["twist"], join(key, "twist"), 2, Range(lo=-180.0, hi=180.0))
        if hi < lo:
            fail(jf["twist"], join(key, "twist"), f"the upper twist limit ({fmt(hi)}) is "
                                                  f"below the lower ({fmt(lo)})")
        tw = (lo, hi)
    axis = None
    if "twist_axis" in jf:
        axis = at.vec(jf["twist_axis"], join(key, "twist_axis"))
        if not any(axis):
            fail(jf["twist_axis"], join(key, "twist_axis"), "the twist axis must be nonzero")
    return (cone, tw, axis)


def _motion_joints(path: Path, v: Value, key: str, at: Context) -> list[str]:
    """Joint names of a BVH file (read now so joint names in the scene can be checked);
    also records the motion's span in the scene's time range."""
    from ...animation import rig
    from ...errors import CgrenderError

    try:
        m = rig.motion(path)
    except CgrenderError as e:       # MocapError: the BVH file's own line and message
        fail(v, key, f"cannot read motion file: {e}")
    at.saw(0.0, float(m.duration))
    return list(m.joint_names)


def skeleton_spec(v: Value, key: str, at: Context) -> dict:
    """The skeleton mapping -> SkeletonObject keyword arguments (without the common keys)."""
    f = fields_of(v, key, _SKELETON_KEYS, "a skeleton")
    kw: dict[str, Any] = {"time": at.now()}
    if ("motion" in f) == ("joints" in f):
        fail(v, key, "a skeleton needs exactly one of 'motion' (a BVH file) or 'joints'")
    if "motion" in f:
        path = at.existing_file(f["motion"], join(key, "motion"), "motion file")
        names = _motion_joints(path, f["motion"], join(key, "motion"), at)
        kw["motion"] = path
        if "scale" in f:
            kw["motion_scale"] = SKELETON.check("scale", f["scale"], join(key, "scale"), at)
        if "root_motion" in f:
            kw["root_motion"] = SKELETON.check("root_motion", f["root_motion"],
                                               join(key, "root_motion"), at)
        if "loop" in f:
            kw["loop"] = SKELETON.check("loop", f["loop"], join(key, "loop"), at)
    else:
        for k in ("scale", "root_motion", "loop"):
            if k in f:
                fail(f[k], join(key, k), f"{k!r} is only for skeletons with a 'motion' file")
        joints = []
        names = []
        jkey = join(key, "joints")
        items = _list_of_maps(f["joints"], jkey, "joints")
        if not items:
            fail(f["joints"], jkey, "a skeleton needs at least one joint")
        for i, jv in enumerate(items):
            k = join(jkey, i)
            jf = fields_of(jv, k, _JOINT_KEYS, "a joint")
            require(jf, ("name",), jv, k, "a joint")
            name = string(jf["name"], join(k, "name"))
            if name in names:
                fail(jf["name"], join(k, "name"), f"duplicate joint name {name!r}")
            parent = None
            if "parent" in jf:
                parent = string(jf["parent"], join(k, "parent"))
                if parent not in names:
                    fail(jf["parent"], join(k, "parent"), f"unknown parent {parent!r}"
                          f"{suggest(parent, names)}; a parent must be listed before its children")
            elif i > 0:
                fail(jv, join(k, "parent"), "missing required key 'parent' (only the first "
                                              "joint is a root)")
            joints.append(schema.Joint(
                name=name, parent=parent,
                offset=(at.vec(jf["offset"], join(k, "offset")) if "offset" in jf
                        else (0.0, 0.0, 0.0)),
                rotation=(rotation(jf["rotation"], join(k, "rotation"), at) if "rotation" in jf
                          else np.eye(4)),
                order=(choice(jf["order"], join(k, "order"), EULER_ORDERS) if "order" in jf
                       else "xyz"),
                limits=_limits(jf["limits"], join(k, "limits"), at) if "limits" in jf else None,
                swing_twist=_swing_twist(jf, k, at),
                location=jv.loc))
            names.append(name)
        kw["joints"] = tuple(joints)

    def joint_name(jv: Value, k: str) -> str:
        n = string(jv, k)
        if n not in names:
            fail(jv, k, f"unknown joint {n!r}{suggest(n, names)}")
        return n

    library: dict[str, dict] = {}
    if "poses" in f:
        pkey = join(key, "poses")
        if f["poses"].kind != "map":
            fail(f["poses"], pkey, "expected a mapping of pose names to poses, got "
                                   f"{got(f['poses'])}")
        for pname, (_, pv) in f["poses"].value.items():
            k = join(pkey, pname)
            entries = expect_map(pv, k, "a pose (joint name -> rotation)")
            for jn, (jloc, _) in pv.value.items():
                if jn not in names:
                    raise SceneError(f"unknown joint {jn!r}{suggest(jn, names)}", location=jloc,
                                     key=join(k, jn))
            library[pname] = {jn: rotation(rv, join(k, jn), at) for jn, rv in entries.items()}
    if "pose" in f:
        pk = join(key, "pose")
        # a library entry's name (weight 1), or {name: weight} with keyframeable weights
        if f["pose"].kind == "map" and not is_track(f["pose"]):
            weights = expect_map(f["pose"], pk, "pose weights")
            chosen = [(pname, pv, join(pk, pname)) for pname, pv in weights.items()]
        else:
            chosen = [(string(f["pose"], pk), None, pk)]
        blend = []
        for pname, pv, k in chosen:
            if pname not in library:
                fail(pv or f["pose"], k, f"unknown pose {pname!r}{suggest(pname, library)}; "
                                          f"poses: {', '.join(library) or '(none defined)'}")
            blend.append((1.0 if pv is None else at.real(pv, k, NONNEG), library[pname]))
        kw["pose_weights"] = tuple(blend)
    depth = {}
    if "joints" in kw:
        for jt in kw["joints"]:
            depth[jt.name] = 0 if jt.parent is None else depth[jt.parent] + 1
    if "ik" in f:
        handles = []
        ikey = join(key, "ik")
        for i, hv in enumerate(_list_of_maps(f["ik"], ikey, "IK handles")):
            k = join(ikey, i)
            hf = fields_of(hv, k, _IK_KEYS, "an IK handle")
            require(hf, ("end", "target"), hv, k, "an IK handle")
            end = joint_name(hf["end"], join(k, "end"))
            chain = integer(hf["chain"], join(k, "chain"), 1, 1000) if "chain" in hf else 2
            if depth and chain > depth[end]:
                fail(hf.get("chain", hv), join(k, "chain"), f"joint {end!r} has only "
                      f"{depth[end]} ancestors, so the chain cannot be {chain} joints long")
            solver = choice(hf["solver"], join(k, "solver"), ("ccd", "dls", "fabrik")) \
                if "solver" in hf else "dls"
            name = string(hf["name"], join(k, "name")) if "name" in hf else end
            handles.append(schema.IKHandle(name=name, end=end, chain=chain,
                                           target=at.vec(hf["target"], join(k, "target")),
                                           solver=solver, location=hv.loc))
        kw["ik"] = tuple(handles)
    if "aim" in f:
        aims = []
        akey = join(key, "aim")
        for i, av in enumerate(_list_of_maps(f["aim"], akey, "aim constraints")):
            k = join(akey, i)
            af = fields_of(av, k, _AIM_KEYS, "an aim constraint")
            require(af, ("joint", "target"), av, k, "an aim constraint")
            axis = at.vec(af["axis"], join(k, "axis")) if "axis" in af else (0.0, 0.0, 1.0)
            if not any(axis):
                fail(af["axis"], join(k, "axis"), "the aim axis must be nonzero")
            aims.append(schema.AimConstraint(joint=joint_name(af["joint"], join(k, "joint")),
                                             target=at.vec(af["target"], join(k, "target")),
                                             axis=axis, location=av.loc))
        kw["aim"] = tuple(aims)
    if "bone_radius" in f:
        kw["bone_radius"] = SKELETON.check("bone_radius", f["bone_radius"],
                                           join(key, "bone_radius"), at)
    if "joint_radius" in f:
        kw["joint_radius"] = SKELETON.check("joint_radius", f["joint_radius"],
                                            join(key, "joint_radius"), at)
    else:
        bone = kw.get("bone_radius", SKELETON.default("bone_radius"))
        kw["joint_radius"] = _JOINT_RADIUS * bone
    return kw


def skeleton_object(v: Value, key: str, raw: dict, at: Context) -> tuple[dict, dict]:
    """``skeleton: {...}`` objects: a stick figure of a posed skeleton."""
    f = fields_of(v, key, ("skeleton", *OBJECT_COMMON), "a skeleton object")
    return f, {"kind": schema.SkeletonObject,
               **skeleton_spec(f["skeleton"], join(key, "skeleton"), at)}


def skin_object(v: Value, key: str, raw: dict, at: Context) -> tuple[dict, dict]:
    """``skin: {skeleton: {...}, mesh|primitive: ..., method, weights}`` objects."""
    f = fields_of(v, key, ("skin", *OBJECT_COMMON), "a skinned object")
    skey = join(key, "skin")
    sraw = expect_map(f["skin"], skey, "a skin")
    prim = choice(sraw["primitive"], join(skey, "primitive"), schema.PRIMITIVES) \
        if "primitive" in sraw else None
    params = PRIMITIVES[prim] if prim is not None else ()
    sf = fields_of(f["skin"], skey, (*_SKIN_KEYS, *params), "a skin", param_owners(prim))
    require(sf, ("skeleton",), f["skin"], skey, "a skin")
    if ("mesh" in sf) == (prim is not None):
        fail(f["skin"], skey, "a skin needs exactly one of 'mesh' (a file) or 'primitive'")
    kw: dict[str, Any] = {"kind": schema.SkinnedObject}
    spec = skeleton_spec(sf["skeleton"], join(skey, "skeleton"), at)
    kw["skeleton"] = schema.SkeletonObject(material=schema.Material(name="skeleton"),
                                           transform=np.eye(4), **spec,
                                           location=sf["skeleton"].loc)
    if "mesh" in sf:
        path = at.existing_file(sf["mesh"], join(skey, "mesh"), "mesh file")
        kw["path"] = path
    else:
        kw["primitive"] = prim
        kw["params"] = params.values(sf, skey, at)
    if "method" in sf:
        kw["method"] = SKIN.check("method", sf["method"], join(skey, "method"), at)
    if "influences" in sf:
        kw["influences"] = SKIN.check("influences", sf["influences"], join(skey, "influences"),
                                      at)
    if "bind" in sf:
        kw["bind"] = transform(sf["bind"], join(skey, "bind"), at)
    if "weights" in sf:
        wv = sf["weights"]
        wk = join(skey, "weights")
        if wv.kind == "scalar" and wv.value == "auto":
            pass
        elif wv.kind == "map":
            names = ([j.name for j in spec["joints"]] if "joints" in spec
                     else _motion_joints(spec["motion"], sf["skeleton"], skey, at))
            weights = {}
            for jn, (jloc, wl) in wv.value.items():
                if jn not in names:
                    raise SceneError(f"unknown joint {jn!r}{suggest(jn, names)}",
                                     location=jloc, key=join(wk, jn))
                if wl.kind != "seq" or not wl.value:
                    fail(wl, join(wk, jn), f"expected a list of per-vertex weights, got {got(wl)}")
                weights[jn] = tuple(at.real(e, join(join(wk, jn), i), NONNEG)
                                    for i, e in enumerate(wl.value))
            kw["weights"] = weights
        else:
            fail(wv, wk, f"expected 'auto' or a mapping of joint names to per-vertex "
                          f"weights, got {got(wv)}")
    return f, kw
