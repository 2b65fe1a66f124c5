"""glTF 2.0 animation: node TRS channels, skins and morph-target weights, played at a time.

A glTF file is parsed as the static reader parses it (:class:`cgrender.geometry.gltf.
GltfFile`: ``.gltf`` with external or base64 ``data:`` buffers, ``.glb`` with its binary
chunk, the same bounds checks and required extensions, Draco-compressed primitives
through the optional DracoPy).

Samplers (glTF 2.0 spec, "Animation Samplers" and Appendix C "Interpolation")
--------------------------------------------------------------------------------
Keys ``t_0 < ... < t_{K-1}`` (seconds).  For a time ``t`` with ``t_k <= t < t_{k+1}``,
``td = t_{k+1} - t_k`` and ``s = (t - t_k) / td``::

    STEP         v(t) = v_k
    LINEAR       v(t) = (1 - s) v_k + s v_{k+1}
                 rotations: slerp(q_k, q_{k+1}, s), shortest arc (q_{k+1} negated when
                 q_k . q_{k+1} < 0)
    CUBICSPLINE  each key stores (a_k in-tangent, v_k value, b_k out-tangent);
                 v(t) = (2s^3 - 3s^2 + 1) v_k + td (s^3 - 2s^2 + s) b_k
                      + (-2s^3 + 3s^2) v_{k+1} + td (s^3 - s^2) a_{k+1}
                 (tangents are per second, hence the factor td); rotations are
                 normalised afterwards.  The first key's in-tangent a_0 and the last key's
                 out-tangent b_{K-1} are never used.

Before ``t_0`` a sampler holds ``v_0``; at or after ``t_{K-1}`` it holds ``v_{K-1}``.

Clips
-----
Each ``animations[i]`` is a clip named ``name`` (``clip<i>`` when unnamed) whose
``duration`` is its largest key time; clip time 0 is the file's time 0.  A scene time
``t`` maps to clip time ``clip_time(t) = min(max(t, 0), duration)`` (``wrap='clamp'``) or
``t mod duration`` (``wrap='loop'``; ``duration`` itself then plays as 0, so a cycle whose
last key repeats the first loops seamlessly).

Nodes, skins, morph targets
---------------------------
A node's local matrix is ``T(translation) @ R(rotation) @ S(scale)`` (its rest TRS with
the clip's channels substituted) or its static ``matrix``; ``world = world_parent @
local``, from the roots of the default scene (``scene``, else scene 0, else every
parentless node).  For every node with a mesh, each triangle primitive becomes::

    p = POSITION + sum_i w_i dPOSITION_i                  (morph targets first)
    n = normalize(NORMAL + sum_i w_i dNORMAL_i)           (when every target with w_i != 0
                                                           has NORMAL; else recomputed)
    uv = TEXCOORD + sum_i w_i dTEXCOORD_i                 (the uv set the material uses)
    skinned (node has "skin"):  p' = sum_j W_j (world(joint_j) @ IBM_j) p
                                (JOINTS_n / WEIGHTS_n, normalised; the mesh node's own
                                transform is ignored, as the spec requires)
    not skinned:                p' = world(node) @ p

Weights ``w`` are the node's animated ``weights`` channel, else ``node.weights``, else
``mesh.weights``, else 0; overrides by target name (``mesh.extras.targetNames``, or the
index as a string) replace them.  Results are in the glTF scene's space, which the scene
object's ``transform`` then places in the world.  A node whose matrix mirrors
(negative determinant) has its triangles' winding reversed, so fronts stay
counter-clockwise.

Materials, colours, uvs: as the static reader (:mod:`cgrender.geometry.gltf`) gives
them, so a played file looks as it does at rest: each primitive keeps its ``material``
(the same FileMaterial rows, in order of first use), ``COLOR_0`` (linear), and the
``TEXCOORD_n`` set its base colour texture names with KHR_texture_transform applied and
``v -> 1 - v`` (glTF's origin is the top-left).  Morph targets move positions, normals
and that uv set (TEXCOORD deltas go through the same transform); COLOR_n deltas are
ignored.

Primitives: triangle lists, strips and fans (as the static reader turns them into
triangles).  Not supported (MeshError): points and lines, animating a node that has a
``matrix``, KHR extensions that change these rules (e.g. ``KHR_animation_pointer``).
"""
from __future__ import annotations

import functools
import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import Location, MeshError
from ..geometry.gltf import GltfWriter

INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
WRAP_MODES = ("clamp", "loop")
PATHS = ("translation", "rotation", "scale", "weights")

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
               5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


# --------------------------------------------------------------------------- samplers


class Sampler(NamedTuple):
    """Keyframes of one channel.

    times : (K,) float64, strictly increasing seconds.
    values : (K, n) float64 for STEP / LINEAR; (K, 3, n) for CUBICSPLINE
        (``[:, 0]`` in-tangents, ``[:, 1]`` values, ``[:, 2]`` out-tangents).
        Rotations are (x, y, z, w) as in the file.
    interpolation : one of INTERPOLATIONS.
    rotation : True for a rotation channel (slerp / normalisation).
    """

    times: np.ndarray
    values: np.ndarray
    interpolation: str
    rotation: bool = False


def _slerp(a, b, u: float) -> np.ndarray:
    """Shortest-arc slerp of two quaternions (any component order), scalar math: one call
    per channel per frame, where :func:`.quaternion.slerp`'s broadcasting costs ~0.5 ms."""
    a = a / math.sqrt(float(a @ a))
    b = b / math.sqrt(float(b @ b))
    d = float(a @ b)
    if d < 0.0:
        b, d = -b, -d
    if d > 1.0 - 1e-12:
        q = (1.0 - u) * a + u * b            # nearly equal: lerp agrees to rounding
    else:
        th = math.acos(min(d, 1.0))
        st = math.sin(th)
        q = (math.sin((1.0 - u) * th) / st) * a + (math.sin(u * th) / st) * b
    return q / math.sqrt(float(q @ q))


def sample(s: Sampler, t: float) -> np.ndarray:
    """The sampler's value ``(n,)`` at time ``t`` (module docstring: the spec's rules)."""
    times = s.times
    cubic = s.interpolation == "CUBICSPLINE"
    vals = s.values[:, 1] if cubic else s.values
    if t <= times[0] or len(times) == 1:
        return vals[0].copy()
    if t >= times[-1]:
        return vals[-1].copy()
    k = int(np.searchsorted(times, t, side="right")) - 1
    td = times[k + 1] - times[k]
    u = (t - times[k]) / td
    if s.interpolation == "STEP":
        return vals[k].copy()
    if s.interpolation == "LINEAR":
        if s.rotation:
            return _slerp(vals[k], vals[k + 1], u)
        return (1.0 - u) * vals[k] + u * vals[k + 1]
    u2, u3 = u * u, u * u * u
    v = ((2 * u3 - 3 * u2 + 1) * s.values[k, 1] + td * (u3 - 2 * u2 + u) * s.values[k, 2]
         + (-2 * u3 + 3 * u2) * s.values[k + 1, 1] + td * (u3 - u2) * s.values[k + 1, 0])
    if s.rotation:
        v = v / np.linalg.norm(v)
    return v


class Channel(NamedTuple):
    node: int
    path: str            # one of PATHS
    sampler: Sampler


class Clip(NamedTuple):
    """One glTF animation: ``name``, ``channels`` and ``duration`` (largest key time, s)."""

    name: str
    channels: tuple
    duration: float

    def clip_time(self, t: float, wrap: str = "clamp") -> float:
        """Scene time -> clip time (module docstring)."""
        if wrap == "loop" and self.duration > 0:
            return float(t) % self.duration
        return min(max(float(t), 0.0), self.duration)


# --------------------------------------------------------------------------- asset


class Primitive(NamedTuple):
    """A triangle primitive: positions (V, 3), normals (V, 3) | None, uvs (V, 2) | None,
    faces (M, 3) int32, morph targets (:class:`cgrender.geometry.gltf.Targets`: POSITION,
    NORMAL and uv deltas), joints (V, k) int32 | None, weights
    (V, k) float64 | None (normalised), colors (V, 3) float64 linear | None (COLOR_0),
    material: its row in Asset.materials (-1: none)."""

    positions: np.ndarray
    normals: np.ndarray | None
    uvs: np.ndarray | None
    faces: np.ndarray
    targets: object             # geometry.gltf.Targets
    joints: np.ndarray | None
    weights: np.ndarray | None
    colors: np.ndarray | None = None
    material: int = -1


class Asset(NamedTuple):
    """What playing a glTF needs.

    rest_t (N, 3), rest_r (N, 4) (x, y, z, w), rest_s (N, 3): each node's rest TRS;
    matrix: list of N (4, 4) arrays or None (nodes given by ``matrix``); parents (N,) int64
    (-1 for roots); order: node indices parents-first, restricted to the default scene;
    node_mesh (N,) int64 (-1: none); node_skin (N,) int64 (-1: none); node_weights: list of
    N default morph weights (or None); meshes: list of (list of Primitive, default weights,
    target names); skins: list of (joint nodes (J,) int64, inverse bind (J, 4, 4));
    clips: list of Clip; source: the path; materials: the file materials
    (geometry.file_material.FileMaterial, in order of first use, as the static reader
    gives them); warnings: what reading them noted.
    """

    rest_t: np.ndarray
    rest_r: np.ndarray
    rest_s: np.ndarray
    matrix: list
    parents: np.ndarray
    order: np.ndarray
    node_mesh: np.ndarray
    node_skin: np.ndarray
    node_weights: list
    meshes: list
    skins: list
    clips: list
    source: str
    materials: tuple = ()
    warnings: tuple = ()

    def clip(self, name: str | None) -> Clip | None:
        if name is None:
            return None
        for c in self.clips:
            if c.name == name:
                return c
        names = ", ".join(c.name for c in self.clips) or "(none)"
        raise MeshError(f"glTF {self.source}: no animation named {name!r}; clips: {names}")

    def target_names(self) -> list:
        """Morph target names of the first mesh with targets (``[]`` if none)."""
        for prims, _, names in self.meshes:
            if prims and len(prims[0].targets.positions):
                return list(names)
        return []


def _node_parents(nodes, fail):
    parents = np.full(len(nodes), -1, dtype=np.int64)
    for i, n in enumerate(nodes):
        for c in n.get("children", []):
            if not 0 <= int(c) < len(nodes) or parents[c] >= 0:
                raise fail(f"node {i} has a bad or shared child {c}")
            parents[c] = i
    return parents


def load(path, *, location: Location | None = None) -> Asset:
    """Read a glTF / GLB file into an :class:`Asset` (memoised on path and mtime).

    Raises MeshError naming the file (and ``location``, the scene key) for a missing or
    malformed file or an unsupported feature (module docstring).
    """
    p = Path(path).absolute()
    if not p.is_file():
        raise MeshError(f"glTF {p}: {'file not found' if not p.exists() else 'is not a file'}",
                        location=location)
    try:
        return _load(str(p), os.path.getmtime(p))
    except MeshError as e:
        if location is not None and e.location is None:
            raise MeshError(str(e), location=location) from None
        raise


@functools.lru_cache(maxsize=8)
def _load(path: str, mtime: float) -> Asset:
    p = Path(path)

    def fail(reason: str) -> MeshError:
        return MeshError(f"glTF {p}: {' '.join(str(reason).split())}")

    from ..geometry.gltf import (
        GltfFile,
        primitive_faces,
        primitive_material,
        primitive_reader,
        primitive_targets,
        primitive_uv_set,
        texcoords_to_uvs,
    )
    # the static reader's parser: the same framing, bounds checks and required extensions
    gfile = GltfFile(p)
    doc = gfile.doc

    @functools.lru_cache(maxsize=None)
    def acc(i):
        try:
            out = gfile.accessor(i).astype(np.float64)
        except (TypeError, ValueError) as exc:
            raise fail(f"bad accessor {i} ({type(exc).__name__}: {exc})") from None
        out.setflags(write=False)
        return out
    nodes = doc.get("nodes", [])
    n = len(nodes)
    parents = _node_parents(nodes, fail)
    rest_t = np.zeros((n, 3))
    rest_r = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    rest_s = np.ones((n, 3))
    matrix = [None] * n
    node_mesh = np.full(n, -1, dtype=np.int64)
    node_skin = np.full(n, -1, dtype=np.int64)
    node_weights = [None] * n
    try:
        for i, nd in enumerate(nodes):
            if "matrix" in nd:
                matrix[i] = np.asarray(nd["matrix"], dtype=np.float64).reshape(4, 4).T
            rest_t[i] = nd.get("translation", rest_t[i])
            rest_r[i] = nd.get("rotation", rest_r[i])
            rest_s[i] = nd.get("scale", rest_s[i])
            node_mesh[i] = nd.get("mesh", -1)
            node_skin[i] = nd.get("skin", -1)
            if "weights" in nd:
                node_weights[i] = np.asarray(nd["weights"], dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise fail(f"bad node ({exc})") from None

    # ---- default scene, parents first
    order = [i for i, _ in gfile.world_nodes()]

    # ---- meshes, with their materials read as the static path reads them
    # (geometry/gltf.py), so a clip plays a file with its own look
    materials: list = []
    mat_row: dict = {}
    notes: list = []
    meshes = []
    for mi, mesh in enumerate(doc.get("meshes", [])):
        prims = []
        for k, prim in enumerate(mesh.get("primitives", [])):
            mode = prim.get("mode", 4)
            if mode not in (4, 5, 6):
                raise fail(f"mesh {mi} primitive {k} is not made of triangles "
                           f"(mode {mode}: points or lines)")
            what = f"mesh {mi} primitive {k}"
            vertex, attr, dfaces = primitive_reader(gfile, prim, what)
            pos = vertex("POSITION")
            v = len(pos)
            nrm = vertex("NORMAL")
            row, tex = -1, None
            if prim.get("material") is not None:
                row, tex = primitive_material(gfile, prim["material"], mat_row, materials,
                                              notes)
            uv_set = primitive_uv_set(attr, tex, notes)
            tc = vertex(uv_set)
            uv = None if tc is None else texcoords_to_uvs(tc, tex)
            col = vertex("COLOR_0")
            col = None if col is None else col[:, :3]
            faces = primitive_faces(gfile, prim, mode, v, dfaces, what, notes)
            targets = primitive_targets(acc, prim, v, uv_set, tc, tex,
                                        lambda r: fail(f"{what}: {r}"))    # noqa: B023
            joints = weights = None
            sets = sorted(int(a.split("_")[1]) for a in attr if a.startswith("JOINTS_"))
            if any(f"WEIGHTS_{s}" not in attr for s in sets):
                raise fail(f"{what} has JOINTS_n without its WEIGHTS_n")
            if sets:
                joints = np.concatenate([vertex(f"JOINTS_{s}") for s in sets],
                                        axis=1).astype(np.int32)
                weights = np.concatenate([vertex(f"WEIGHTS_{s}") for s in sets], axis=1)
                tot = weights.sum(axis=1, keepdims=True)
                weights = np.where(tot > 0, weights / np.where(tot > 0, tot, 1.0), 0.0)
                weights[tot[:, 0] <= 0, 0] = 1.0          # unweighted vertex: first joint
            prims.append(Primitive(pos, nrm, uv, faces.astype(np.int32), targets, joints,
                                   weights, col, row))
        ntargets = {len(pr.targets.positions) for pr in prims}
        if len(ntargets) > 1:
            raise fail(f"mesh {mi}: its primitives have different numbers of morph targets")
        t = ntargets.pop() if ntargets else 0
        # extras are free-form application data: names only from a list of t strings
        extras = mesh.get("extras")
        names = extras.get("targetNames") if isinstance(extras, dict) else None
        if not (isinstance(names, list) and len(names) == t
                and all(isinstance(x, str) for x in names)):
            names = [str(i) for i in range(t)]
        default = np.asarray(mesh.get("weights", np.zeros(t)), dtype=np.float64)
        if default.shape != (t,):
            raise fail(f"mesh {mi}: 'weights' has {default.size} values for {t} morph targets")
        meshes.append((prims, default, names))

    # ---- skins
    skins = []
    for si, skin in enumerate(doc.get("skins", [])):
        joints = np.asarray(skin.get("joints", []), dtype=np.int64)
        if joints.size == 0 or joints.min() < 0 or joints.max() >= n:
            raise fail(f"skin {si} has no joints or a joint that is not a node")
        if "inverseBindMatrices" in skin:
            ibm = acc(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
            if len(ibm) != len(joints):
                raise fail(f"skin {si}: {len(ibm)} inverse bind matrices for {len(joints)} joints")
        else:
            ibm = np.tile(np.eye(4), (len(joints), 1, 1))
        skins.append((joints, np.ascontiguousarray(ibm)))
    for i in range(n):
        if node_mesh[i] >= len(meshes) or node_skin[i] >= len(skins):
            raise fail(f"node {i} refers to a mesh or skin that does not exist")
        if node_skin[i] >= 0:
            kmax = max(((int(pr.joints.max()) if pr.joints is not None and pr.joints.size
                         else -1) for pr in meshes[node_mesh[i]][0]),
                       default=-1) if node_mesh[i] >= 0 else -1
            if kmax >= len(skins[node_skin[i]][0]):
                raise fail(f"node {i}: JOINTS values reach {kmax}, its skin has "
                           f"{len(skins[node_skin[i]][0])} joints")

    # ---- animations
    clips = []
    for ai, anim in enumerate(doc.get("animations", [])):
        name = str(anim.get("name") or f"clip{ai}")
        samplers = anim.get("samplers", [])
        chans = []
        duration = 0.0
        for ci, ch in enumerate(anim.get("channels", [])):
            tgt = ch.get("target", {})
            path_ = tgt.get("path")
            if path_ not in PATHS:
                raise fail(f"animation {name!r} channel {ci}: unsupported target path {path_!r}")
            node = tgt.get("node")
            if node is None:
                continue            # the spec: a channel without a node is ignored
            if not 0 <= int(node) < n:
                raise fail(f"animation {name!r} channel {ci} targets node {node}, which does "
                           "not exist")
            if matrix[int(node)] is not None:
                raise fail(f"animation {name!r} channel {ci} animates node {node}, which has "
                           "a 'matrix'")
            try:
                smp = samplers[ch["sampler"]]
                interp = smp.get("interpolation", "LINEAR")
                times = acc(smp["input"])[:, 0].astype(np.float64)
                out = acc(smp["output"])
            except (KeyError, IndexError, TypeError):
                raise fail(f"animation {name!r} channel {ci} has a bad sampler") from None
            if interp not in INTERPOLATIONS:
                raise fail(f"animation {name!r} sampler {ch['sampler']}: unknown "
                           f"interpolation {interp!r}")
            if len(times) == 0 or np.any(np.diff(times) <= 0) or times[0] < 0:
                raise fail(f"animation {name!r} sampler {ch['sampler']}: key times must be >= 0 "
                           f"and strictly increasing")
            k = len(times)
            per = 3 if interp == "CUBICSPLINE" else 1
            if interp == "CUBICSPLINE" and k < 2:
                raise fail(f"animation {name!r} sampler {ch['sampler']}: CUBICSPLINE needs "
                           "two keys")
            width = out.size // (k * per) if k * per else 0
            if width * k * per != out.size or width == 0:
                raise fail(f"animation {name!r} sampler {ch['sampler']}: {out.size} output numbers "
                           f"do not fit {k} keys")
            values = out.reshape(k, 3, width) if per == 3 else out.reshape(k, width)
            want = {"translation": 3, "scale": 3, "rotation": 4}.get(path_)
            if want is not None and width != want:
                raise fail(f"animation {name!r} channel {ci}: {path_} needs {want} numbers "
                           f"per key, got {width}")
            sampler = Sampler(times, np.array(values), interp, path_ == "rotation")
            chans.append(Channel(int(node), path_, sampler))
            duration = max(duration, float(times[-1]))
        clips.append(Clip(name, tuple(chans), duration))

    return Asset(rest_t, rest_r, rest_s, matrix, parents, np.asarray(order, dtype=np.int64),
                 node_mesh, node_skin, node_weights, meshes, skins, clips, str(p),
                 tuple(materials), tuple(dict.fromkeys(notes)))


# --------------------------------------------------------------------------- evaluation


def _trs(t, r, s) -> np.ndarray:
    x, y, z, w = r / math.sqrt(float(r @ r))
    m = np.eye(4)
    m[:3, :3] = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                          [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                          [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]) * s
    m[:3, 3] = t
    return m


class NodeState(NamedTuple):
    """Nodes at one time: ``world (N, 4, 4)`` float64 and ``weights`` (N entries: the
    node's morph weights (T,) or None)."""

    world: np.ndarray
    weights: list


def evaluate(asset: Asset, clip: Clip | None, clip_time: float) -> NodeState:
    """World matrices and morph weights of every node with ``clip`` played at
    ``clip_time`` seconds (no clip: the rest pose)."""
    t, r, s = asset.rest_t.copy(), asset.rest_r.copy(), asset.rest_s.copy()
    weights = [None if w is None else w.copy() for w in asset.node_weights]
    for i in range(len(weights)):
        if weights[i] is None and asset.node_mesh[i] >= 0:
            weights[i] = asset.meshes[asset.node_mesh[i]][1].copy()
    if clip is not None:
        for ch in clip.channels:
            v = sample(ch.sampler, clip_time)
            if ch.path == "translation":
                t[ch.node] = v
            elif ch.path == "rotation":
                r[ch.node] = v
            elif ch.path == "scale":
                s[ch.node] = v
            else:
                weights[ch.node] = v
    world = np.tile(np.eye(4), (len(t), 1, 1))
    for i in asset.order:
        local = asset.matrix[i] if asset.matrix[i] is not None else _trs(t[i], r[i], s[i])
        p = asset.parents[i]
        world[i] = local if p < 0 else world[p] @ local
    return NodeState(world, weights)


class Geometry(NamedTuple):
    positions: np.ndarray       # (V, 3) float64
    faces: np.ndarray           # (M, 3) int32
    normals: np.ndarray         # (V, 3) float64
    uvs: np.ndarray | None      # (V, 2) float64; parts without uvs get (0, 0)
    colors: np.ndarray | None = None        # (V, 3) linear COLOR_0; parts without get 1
    face_material: np.ndarray | None = None  # (M,) int32 rows of Asset.materials, -1: none


def geometry(asset: Asset, clip: Clip | None = None, time: float = 0.0, wrap: str = "clamp",
             weights: dict | None = None) -> Geometry:
    """Every mesh node of the default scene, posed at scene ``time`` (module docstring),
    concatenated in node order.  ``weights``: target name -> weight overrides."""
    from ..geometry.gltf import morph_primitive
    from ..geometry.mesh_io import stack_parts
    from ..geometry.normals import vertex_normals
    from . import skinning

    ct = clip.clip_time(time, wrap) if clip is not None else 0.0
    state = evaluate(asset, clip, ct)
    ps, fs, ns, uvs, cols, fms = [], [], [], [], [], []
    base = 0
    for node in asset.order:
        mi = asset.node_mesh[node]
        if mi < 0:
            continue
        prims, _, names = asset.meshes[mi]
        w = state.weights[node]
        w = np.zeros(len(names)) if w is None else np.asarray(w, dtype=np.float64)
        if weights:
            w = w.copy()
            for name, val in weights.items():
                if name in names:
                    w[names.index(name)] = val
        si = asset.node_skin[node]
        mats = None
        if si >= 0:
            joints, ibm = asset.skins[si]
            mats = state.world[joints] @ ibm
        for pr in prims:
            pos, nrm, uv = morph_primitive(pr.positions, pr.normals, pr.uvs, pr.targets, w)
            if nrm is None:
                nrm = vertex_normals(pos, pr.faces)
            if mats is not None and pr.joints is not None:
                pos, nrm = skinning.linear_blend(pos, nrm, pr.joints, pr.weights, mats)
            faces = pr.faces
            if mats is None or pr.joints is None:
                m = state.world[node]
                pos = pos @ m[:3, :3].T + m[:3, 3]
                cof = np.linalg.inv(m[:3, :3]).T
                nrm = nrm @ cof.T
                ln = np.linalg.norm(nrm, axis=1, keepdims=True)
                nrm = nrm / np.where(ln > 0, ln, 1.0)
                if np.linalg.det(m[:3, :3]) < 0.0:
                    faces = faces[:, ::-1]      # a mirror flips the winding; keep fronts CCW
            ps.append(pos)
            ns.append(nrm)
            fs.append(faces.astype(np.int64) + base)
            base += len(pos)
            uvs.append(uv)
            cols.append(pr.colors)
            fms.append(np.full(len(faces), pr.material, np.int32))
    if not ps:
        raise MeshError(f"glTF {asset.source}: the default scene has no mesh")
    # parts without uvs / colours filled as a static file's parts are
    sizes = [len(q) for q in ps]
    uv = stack_parts(uvs, sizes, 2, 0.0)
    col = stack_parts(cols, sizes, 3, 1.0)
    fm = np.concatenate(fms)
    return Geometry(np.ascontiguousarray(np.concatenate(ps)),
                    np.ascontiguousarray(np.concatenate(fs), dtype=np.int32),
                    np.ascontiguousarray(np.concatenate(ns)),
                    None if uv is None else np.ascontiguousarray(uv),
                    None if col is None else np.ascontiguousarray(col),
                    None if (fm < 0).all() else fm)


# --------------------------------------------------------------------------- writing


class Writer(GltfWriter):
    """geometry/gltf.GltfWriter with accessors named by their glTF type and component
    code (tests, benchmarks and generated assets): fill ``doc`` (nodes, meshes, skins,
    animations, ...), then :meth:`save` as ``.gltf`` (base64 buffer) or ``.glb``."""

    def accessor(self, array, kind: str, component: int = 5126, minmax: bool = False) -> int:
        """Append ``array`` (count, width) as accessor type ``kind`` ('SCALAR', 'VEC3',
        'MAT4' (column-major: pass matrices transposed) ...); returns its index."""
        dtype = np.dtype(_COMPONENTS[component])
        a = np.ascontiguousarray(np.asarray(array).reshape(-1, _WIDTH[kind]), dtype=dtype)
        bounds = (a.min(axis=0).tolist(), a.max(axis=0).tolist()) if minmax else None
        return self.typed_accessor(a, kind, component, bounds=bounds)


def describe(path) -> list[tuple[str, float, int]]:
    """``[(clip name, duration s, channel count)]`` of a glTF file."""
    return [(c.name, c.duration, len(c.channels)) for c in load(path).clips]
