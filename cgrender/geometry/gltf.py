"""glTF 2.0 (.gltf / .glb) meshes, materials, cameras and punctual lights (json + numpy).

Geometry (:func:`read_gltf_parts`, used by :func:`cgrender.geometry.mesh_io.load_mesh`)
-----------------------------------------------------------------------------------
The default scene (``scene``, else scene 0, else every root node) is walked; every mesh
primitive of mode TRIANGLES, TRIANGLE_STRIP or TRIANGLE_FAN becomes a part placed by its
node's world matrix (``matrix`` or T * R * S, column-major in the file).  Attributes:
``POSITION``, ``NORMAL``, ``TEXCOORD_n`` (the set the material's base colour texture
names, with its KHR_texture_transform applied: ``uv' = T R S uv``), ``COLOR_0``
(multiplies kd; normalised integers decoded).  glTF's texture origin is the top-left, so
``v`` is flipped to the OBJ convention (v up) after the transform.  Points and lines are
skipped with a warning.  A mesh with morph targets shows its default weights (the
node's ``weights``, else the mesh's), as Blender shows shape keys at their values:
POSITION, NORMAL and the uv set's TEXCOORD deltas are added (:func:`morph_primitive`).
A skinned mesh is read in its bind pose, placed by its node (playing a skin or a clip is
:mod:`cgrender.animation.gltf_animation`'s).

Materials (metallic-roughness core, mapped by
:func:`cgrender.geometry.file_material.pbr_to_blinn_phong`)
-------------------------------------------------------------------------------------
- ``baseColorFactor`` x ``baseColorTexture`` (sRGB) x ``COLOR_0`` -> kd (and ks for
  metals), per shading point when a texture is involved;
  the factor's alpha and the texture's alpha channel -> the cut-out alpha;
- ``normalTexture`` with ``scale`` -> the normal map (tangent space, OpenGL convention,
  which glTF uses);
- ``metallicFactor`` / ``roughnessFactor`` x ``metallicRoughnessTexture`` (B, G) -> ks,
  shininess per texel (the texture's mean gives the constants: Gouraud, reflectance);
- ``emissiveFactor`` x ``emissiveTexture`` x KHR_materials_emissive_strength -> ke;
- ``alphaMode`` MASK with ``alphaCutoff`` (default 0.5) -> a cut-out; BLEND is treated
  as MASK at 0.5 with a warning; OPAQUE ignores alpha;
- samplers: ``wrapS`` -> wrap (REPEAT, CLAMP_TO_EDGE -> clamp, MIRRORED_REPEAT ->
  mirror), ``minFilter`` -> filter (NEAREST*/LINEAR -> nearest/bilinear, *_MIPMAP_* ->
  trilinear).
Images: external files (relative to the glTF), ``data:`` URIs and bufferViews (GLB).

Cameras and lights (:func:`read_gltf_cameras`, :func:`read_gltf_lights`): in the file's
world space, placed by each node's world matrix (the product of the local matrices from
the scene root down: parents apply last, as in every glTF viewer).  A camera looks down
its node's -z with +y up; ``yfov`` (radians) -> ``fov`` (degrees); orthographic ``ymag``
-> height 2 * ymag.  KHR_lights_punctual: point and spot lights -> point lights (spot
cones are not modelled: a warning), directional -> directional (the node's -z).  Units:
glTF gives point/spot intensity in candela and directional in lux; cgrender's point
light gives irradiance I / r^2 and a directional light irradiance E, so ``intensity =
color * candela`` and ``intensity = color * lux`` go in unchanged (unit exposure, no 683
lm/W factor: the convention of the Khronos sample viewer and three.js).

Errors are MeshError naming the file: bad JSON or GLB framing, an accessor / bufferView /
buffer index out of range or reading past its buffer, an unsupported required extension,
and KHR_draco_mesh_compression when DracoPy (the optional ``draco`` extra) is not
installed; with it, Draco primitives are decoded (every attribute; integer ones
normalised as their accessors say).

:class:`GltfWriter` writes small glTF / GLB files from numpy arrays (tools/ and tests).
"""
from __future__ import annotations

import base64
import json
import math
import struct
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import MeshError
from .file_material import FileMaterial, FileTexture, pbr_to_blinn_phong
from .gltf_schema import check as check_document

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
               5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_WRAP = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
_FILTER = {9728: "nearest", 9729: "bilinear", 9984: "trilinear", 9985: "trilinear",
           9986: "trilinear", 9987: "trilinear"}
#: Extensions whose meaning is read (or harmlessly ignorable) when a file requires them.
SUPPORTED_EXTENSIONS = ("KHR_texture_transform", "KHR_materials_emissive_strength",
                        "KHR_lights_punctual", "KHR_mesh_quantization")
DRACO = "KHR_draco_mesh_compression"
DRACO_MESSAGE = (f"{DRACO} is not supported without DracoPy: pip install 'cgrender[draco]' "
                 "(or decompress the meshes first, e.g. with gltf-transform or Blender)")


def _draco_available() -> bool:
    try:
        import DracoPy  # noqa: F401
    except ImportError:
        return False
    return True


class GltfFile:
    """A parsed glTF document with its buffers, and bounds-checked accessors."""

    def __init__(self, path: Path, location=None):
        self.path = Path(path)
        self.location = location
        raw = self.path.read_bytes()
        bin_chunk = None
        if raw[:4] == b"glTF":
            if len(raw) < 12:
                raise self.fail("cannot parse GLB file (truncated header)")
            _, version, length = struct.unpack_from("<III", raw, 0)
            if version != 2:
                raise self.fail(f"glTF version {version}; only 2.0 is supported")
            off, doc = 12, None
            while off + 8 <= min(length, len(raw)):
                clen, ctype = struct.unpack_from("<II", raw, off)
                chunk = raw[off + 8: off + 8 + clen]
                if ctype == 0x4E4F534A and doc is None:
                    doc = self._json(chunk, "GLB")
                elif ctype == 0x004E4942 and bin_chunk is None:
                    bin_chunk = chunk
                off += 8 + clen
            if doc is None:
                raise self.fail("cannot parse GLB file (no JSON chunk)")
        else:
            doc = self._json(raw, "GLTF" if self.path.suffix.lower() == ".gltf" else "GLB")
        if not isinstance(doc, dict):
            raise self.fail("cannot parse GLTF file (the JSON is not an object)")
        self.doc = doc
        self._bin = bin_chunk
        self._buffers: dict[int, bytes] = {}
        asset = doc.get("asset", {})
        version = str(asset.get("version", "2.0")) if isinstance(asset, dict) else "2.0"
        if not version.startswith("2"):
            raise self.fail(f"glTF version {version}; only 2.0 is supported")
        wrong = check_document(doc)
        if wrong:
            raise self.fail(f"malformed document: {wrong}")
        required = doc.get("extensionsRequired", []) or []
        if (DRACO in required or self._uses_draco()) and not _draco_available():
            raise self.fail(DRACO_MESSAGE)
        bad = [e for e in required if e not in (*SUPPORTED_EXTENSIONS, DRACO)]
        if bad:
            raise self.fail(f"requires the unsupported extension{'s' if len(bad) > 1 else ''} "
                            f"{', '.join(map(str, bad))}")

    def _uses_draco(self) -> bool:
        return any(DRACO in (prim.get("extensions") or {})
                   for mesh in self.list("meshes") for prim in mesh.get("primitives", []))

    def _json(self, data: bytes, kind: str):
        try:
            return json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise self.fail(f"cannot parse {kind} file (bad JSON: {exc})") from None

    def fail(self, reason: str) -> MeshError:
        return MeshError(f"glTF file {self.path}: {reason}", location=self.location)

    def list(self, key: str) -> list:
        v = self.doc.get(key, [])
        if not isinstance(v, list):
            raise self.fail(f"'{key}' must be a list")
        return v

    def item(self, key: str, i, what: str | None = None) -> dict:
        items = self.list(key)
        if not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < len(items):
            raise self.fail(f"{what or key} index {i!r} is out of range ({len(items)} {key})")
        if not isinstance(items[i], dict):
            raise self.fail(f"{key}[{i}] is not an object")
        return items[i]

    def buffer(self, i: int) -> bytes:
        if i not in self._buffers:
            b = self.item("buffers", i, "buffer")
            uri = b.get("uri")
            if uri is None:
                if self._bin is None:
                    raise self.fail(f"buffer {i} has no uri and there is no GLB binary chunk")
                data = self._bin
            else:
                data = self.uri_bytes(uri, f"buffer {i}")
            if len(data) < int(b.get("byteLength", 0)):
                raise self.fail(f"buffer {i} has {len(data)} bytes, byteLength says "
                                f"{b.get('byteLength')}")
            self._buffers[i] = data
        return self._buffers[i]

    def uri_bytes(self, uri: str, what: str) -> bytes:
        if uri.startswith("data:"):
            try:
                return base64.b64decode(uri.split(",", 1)[1])
            except (IndexError, ValueError):
                raise self.fail(f"{what}: bad data URI") from None
        from urllib.parse import unquote
        p = self.path.parent / unquote(uri)
        try:
            return p.read_bytes()
        except OSError as exc:
            raise self.fail(f"{what}: cannot read {p} ({exc.strerror or exc})") from None

    def view_bytes(self, i: int) -> tuple[bytes, int, int, int | None]:
        """(buffer data, start, length, byteStride) of bufferView i, bounds-checked."""
        v = self.item("bufferViews", i, "bufferView")
        data = self.buffer(v.get("buffer", -1))
        start = int(v.get("byteOffset", 0))
        length = int(v.get("byteLength", 0))
        if start < 0 or start + length > len(data):
            raise self.fail(f"bufferView {i} reads bytes {start}..{start + length} of a "
                            f"{len(data)}-byte buffer")
        return data, start, length, v.get("byteStride")

    def accessor(self, i) -> np.ndarray:
        """Accessor i as (count, width) float64 (normalised integers decoded) or int64."""
        acc = self.item("accessors", i, "accessor")
        try:
            dtype = np.dtype(_COMPONENTS[acc["componentType"]]).newbyteorder("<")
            width, count = _WIDTH[acc["type"]], int(acc["count"])
        except (KeyError, TypeError, ValueError):
            raise self.fail(f"accessor {i} has a bad componentType, type or count") from None
        if "bufferView" in acc:
            data, start, length, stride = self.view_bytes(acc["bufferView"])
            start += int(acc.get("byteOffset", 0))
            item = dtype.itemsize * width
            stride = int(stride or item)
            need = (count - 1) * stride + item if count else 0
            if start + need > (start - int(acc.get("byteOffset", 0))) + length:
                raise self.fail(f"accessor {i} reads past the end of bufferView "
                                f"{acc['bufferView']}")
            if stride == item:
                out = np.frombuffer(data, dtype, width * count, start).reshape(count, width)
            else:
                raw = np.frombuffer(data, np.uint8, need, start)
                rows = np.lib.stride_tricks.as_strided(raw, (count, item), (stride, 1))
                out = np.ascontiguousarray(rows).view(dtype).reshape(count, width)
        else:
            out = np.zeros((count, width), dtype)
        if "sparse" in acc:
            out = out.copy()
            sp = acc["sparse"]
            try:
                n = int(sp["count"])
                idx_t = np.dtype(_COMPONENTS[sp["indices"]["componentType"]]).newbyteorder("<")
                d, s, _, _ = self.view_bytes(sp["indices"]["bufferView"])
                idx = np.frombuffer(d, idx_t, n, s + int(sp["indices"].get("byteOffset", 0)))
                d, s, _, _ = self.view_bytes(sp["values"]["bufferView"])
                vals = np.frombuffer(d, dtype, n * width,
                                     s + int(sp["values"].get("byteOffset", 0)))
                if idx.size and idx.max() >= count:
                    raise self.fail(f"accessor {i}: a sparse index is out of range")
                out[idx.astype(np.int64)] = vals.reshape(n, width)
            except (KeyError, TypeError, ValueError):
                raise self.fail(f"accessor {i} has a malformed sparse block") from None
        if np.issubdtype(dtype, np.integer):
            if acc.get("normalized"):
                return np.maximum(out.astype(np.float64) / np.iinfo(dtype).max, -1.0)
            return out.astype(np.int64)
        return out.astype(np.float64)

    # ------------------------------------------------------------------ scene graph

    def world_nodes(self):
        """(node index, 4x4 world matrix) for every node of the default scene."""
        scenes = self.list("scenes")
        nodes = self.list("nodes")
        if scenes:
            s = self.doc.get("scene", 0)
            roots = self.item("scenes", s, "scene").get("nodes", [])
        else:
            children = {c for n in nodes if isinstance(n, dict) for c in n.get("children", [])}
            roots = [i for i in range(len(nodes)) if i not in children]
        out, stack, seen = [], [(r, np.eye(4)) for r in reversed(roots)], set()
        while stack:
            i, parent = stack.pop()
            if i in seen:
                raise self.fail(f"node {i} is its own ancestor (a cycle in the node graph)")
            node = self.item("nodes", i, "node")
            m = parent @ node_matrix(node)
            out.append((i, m))
            seen.add(i)
            stack += [(c, m) for c in reversed(node.get("children", []))]
        return out


def node_matrix(n: dict) -> np.ndarray:
    """A node's local 4x4 matrix: ``matrix`` (column-major in the file), else T R S from
    ``translation``, ``rotation`` (x, y, z, w) and ``scale``."""
    if "matrix" in n:
        return np.asarray(n["matrix"], dtype=np.float64).reshape(4, 4).T
    t = np.asarray(n.get("translation", [0, 0, 0]), dtype=np.float64)
    x, y, z, w = np.asarray(n.get("rotation", [0, 0, 0, 1]), dtype=np.float64)
    s = np.asarray(n.get("scale", [1, 1, 1]), dtype=np.float64)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r * s
    m[:3, 3] = t
    return m


# ---------------------------------------------------------------------- materials


def _texture(g: GltfFile, info, colorspace: str, warnings: list, channel: str = "rgb",
             strength: float = 1.0) -> FileTexture | None:
    if not isinstance(info, dict) or "index" not in info:
        return None
    tex = g.item("textures", info["index"], "texture")
    src = tex.get("source")
    if src is None:
        warnings.append(f"texture {info['index']} has no image source (an extension's "
                        "image format?): ignored")
        return None
    img = g.item("images", src, "image")
    if "uri" in img and not str(img["uri"]).startswith("data:"):
        from urllib.parse import unquote

        from .mtl import find_file
        path = find_file(g.path.parent, unquote(img["uri"]), warnings, "glTF image")
        if path is None:
            warnings.append(f"texture image not found: {img['uri']!r} (next to {g.path}); "
                            "the material's constant colour is used")
            return None
        data = None
    else:
        mime = img.get("mimeType", "image/png")
        suffix = ".jpg" if "jpeg" in mime else ".png"
        if "uri" in img:
            data = g.uri_bytes(img["uri"], f"image {src}")
        elif "bufferView" in img:
            d, s, n, _ = g.view_bytes(img["bufferView"])
            data = bytes(d[s:s + n])
        else:
            raise g.fail(f"image {src} has neither uri nor bufferView")
        path = g.path.parent / f"{g.path.name}#image{src}{suffix}"
    wrap, filt = "repeat", None
    if "sampler" in tex:
        smp = g.item("samplers", tex["sampler"], "sampler")
        ws, wt = smp.get("wrapS", 10497), smp.get("wrapT", 10497)
        wrap = _WRAP.get(ws, "repeat")
        if wt != ws:
            warnings.append(f"sampler {tex['sampler']}: wrapS {ws} != wrapT {wt}; "
                            f"both use {wrap}")
        if "minFilter" in smp:
            filt = _FILTER.get(smp["minFilter"])
        elif smp.get("magFilter") == 9728:
            filt = "nearest"
    ext = (info.get("extensions") or {}).get("KHR_texture_transform") or {}
    return FileTexture(path=path, data=data, colorspace=colorspace, channel=channel,
                       wrap=wrap, filter=filt,
                       uv_scale=tuple(float(x) for x in ext.get("scale", (1.0, 1.0))),
                       uv_offset=tuple(float(x) for x in ext.get("offset", (0.0, 0.0))),
                       uv_rotation=float(ext.get("rotation", 0.0)),
                       texcoord=int(ext.get("texCoord", info.get("texCoord", 0))),
                       strength=strength)


def _material(g: GltfFile, i: int, warnings: list) -> FileMaterial:
    m = g.item("materials", i, "material")
    name = str(m.get("name") or f"material{i}")
    pbr = m.get("pbrMetallicRoughness") or {}
    base = [float(x) for x in pbr.get("baseColorFactor", (1, 1, 1, 1))]
    if len(base) != 4:
        raise g.fail(f"materials[{i}].baseColorFactor needs 4 numbers")
    metallic = float(pbr.get("metallicFactor", 1.0))
    roughness = float(pbr.get("roughnessFactor", 1.0))
    bp = pbr_to_blinn_phong(base[:3], metallic, roughness)
    kd_map = _texture(g, pbr.get("baseColorTexture"), "srgb", warnings)
    mr_map = _texture(g, pbr.get("metallicRoughnessTexture"), "linear", warnings)
    nt = m.get("normalTexture")
    normal_map = _texture(g, nt, "linear", warnings,
                          strength=float(nt.get("scale", 1.0)) if isinstance(nt, dict) else 1.0)
    ke_map = _texture(g, m.get("emissiveTexture"), "srgb", warnings)
    strength = float(((m.get("extensions") or {}).get("KHR_materials_emissive_strength") or {})
                     .get("emissiveStrength", 1.0))
    ke = tuple(float(c) * strength for c in m.get("emissiveFactor", (0.0, 0.0, 0.0)))
    mode = m.get("alphaMode", "OPAQUE")
    r3 = lambda v: "(" + ", ".join(f"{c:.3g}" for c in v) + ")"     # noqa: E731
    notes = [f"baseColor {r3(base)}, metallic {metallic:g}, roughness {roughness:g} -> "
             f"kd {r3(bp['kd'])}, ks {r3(bp['ks'])}, shininess {bp['shininess']:.4g}"
             + (f", reflectance {r3(bp['reflectance'])}" if any(bp["reflectance"]) else "")]
    alpha, cutoff, alpha_map = 1.0, 0.0, None
    if mode in ("MASK", "BLEND"):
        cutoff = float(m.get("alphaCutoff", 0.5)) if mode == "MASK" else 0.5
        if mode == "BLEND":
            warnings.append(f"material {name!r}: alphaMode BLEND is rendered as MASK with "
                            "alphaCutoff 0.5")
        alpha = base[3]
        if kd_map is not None:
            alpha_map = replace(kd_map, colorspace="linear", channel="alpha")
        notes.append(f"alphaMode {mode}: cut-out below {cutoff:g}")
    elif mode != "OPAQUE":
        warnings.append(f"material {name!r}: unknown alphaMode {mode!r}, treated as OPAQUE")
    if mr_map is not None:
        notes.append("metallicRoughnessTexture: sampled per texel (G roughness, B metallic)")
    return FileMaterial(
        name=name, kd=bp["kd"], ks=bp["ks"], shininess=bp["shininess"],
        reflectance=bp["reflectance"], ke=ke, alpha=alpha, alpha_cutoff=cutoff,
        kd_map=kd_map, ks_map=None, normal_map=normal_map, alpha_map=alpha_map,
        ke_map=ke_map, source=f"{g.path}: materials[{i}]", notes=tuple(notes),
        pbr=(tuple(base[:3]), metallic, roughness, mr_map))


def _uv_transform(uv: np.ndarray, tex: FileTexture | None) -> np.ndarray:
    """KHR_texture_transform in glTF uv space: uv' = T * R * S * uv, with
    R = [[cos r, sin r], [-sin r, cos r]] (the extension's definition)."""
    if tex is None or not tex.has_transform:
        return uv
    c, s = math.cos(tex.uv_rotation), math.sin(tex.uv_rotation)
    su, sv = tex.uv_scale
    x, y = uv[:, 0] * su, uv[:, 1] * sv
    return np.stack([c * x + s * y + tex.uv_offset[0], -s * x + c * y + tex.uv_offset[1]],
                    axis=1)


# ---------------------------------------------------------------------- geometry


def primitive_material(g: GltfFile, mi, mat_row: dict, materials: list, warnings: list):
    """(row, texture) of a primitive's ``material`` index ``mi``: ``row`` indexes
    ``materials`` (the file materials in order of first use, appended to here; -1 for a
    primitive without a material) and ``texture`` is the one whose texCoord set and
    transform the primitive's uvs follow (the base colour texture, else the first map)."""
    if mi is None:
        return -1, None
    if mi not in mat_row:
        mat_row[mi] = len(materials)
        fm = _material(g, mi, warnings)
        materials.append(fm)
        key = lambda t: (t.texcoord, t.uv_scale, t.uv_offset, t.uv_rotation)  # noqa: E731
        ref = fm.kd_map or next(iter(fm.maps), None)
        if ref is not None and any(key(t) != key(ref) for t in fm.maps):
            warnings.append(f"material {fm.name!r}: its textures use different "
                            "texCoord sets or transforms; all use the base colour "
                            "texture's")
    fm = materials[mat_row[mi]]
    return mat_row[mi], fm.kd_map or next(iter(fm.maps), None)


def primitive_uv_set(attr: dict, tex: FileTexture | None, warnings: list) -> str | None:
    """The ``TEXCOORD_n`` attribute a primitive's uvs come from: the set ``tex`` names
    (TEXCOORD_0 when that set is absent, with a warning), or None without uvs."""
    tc = f"TEXCOORD_{tex.texcoord if tex is not None else 0}"
    if tc not in attr and "TEXCOORD_0" in attr:
        warnings.append(f"{tc} not found: TEXCOORD_0 used")
        tc = "TEXCOORD_0"
    return tc if tc in attr else None


def texcoords_to_uvs(tc: np.ndarray, tex: FileTexture | None) -> np.ndarray:
    """glTF texture coordinates (n, 2) in cgrender's convention (v up): ``tex``'s
    KHR_texture_transform applied in glTF's uv space, then ``v -> 1 - v``."""
    uv = _uv_transform(tc[:, :2], tex)
    return np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)


class Targets(NamedTuple):
    """A primitive's morph targets (glTF 2.0 "Morph Targets"), T of them over V vertices:
    positions (T, V, 3) POSITION deltas (0 where a target has none); normals: T NORMAL
    delta arrays (V, 3) or None; uvs: T uv deltas (V, 2) in cgrender's uv convention or
    None (deltas of the TEXCOORD_n set the primitive's uvs come from, taken through the
    same texture transform and v flip: an affine map, so a delta maps exactly)."""

    positions: np.ndarray
    normals: list
    uvs: list


def primitive_targets(read, prim: dict, n_vertices: int, uv_set: str | None,
                      texcoords: np.ndarray | None, tex: FileTexture | None, fail) -> Targets:
    """Read ``prim``'s ``targets`` with ``read`` (accessor -> (n, k) array; targets are
    plain accessors even in a Draco primitive); ``texcoords``: the primitive's own
    ``uv_set`` coordinates as in the file.  ``fail`` makes the MeshError for a target
    whose accessor count is not ``n_vertices``."""
    targets = prim.get("targets") or []
    dp = np.zeros((len(targets), n_vertices, 3))
    dn, du = [], []
    def delta(ti, tg, name, width):
        if name is None or name not in tg:
            return None
        d = read(tg[name])
        if d.shape[1] != width:
            raise fail(f"morph target {ti}: {name} has {d.shape[1]} components, not {width}")
        if len(d) != n_vertices:
            raise fail(f"morph target {ti}: {name} has {len(d)} values for {n_vertices} "
                       "vertices")
        return d

    for ti, tg in enumerate(targets):
        if not isinstance(tg, dict):
            raise fail(f"morph target {ti} is not an object")
        d = delta(ti, tg, "POSITION", 3)
        if d is not None:
            dp[ti] = d
        dn.append(delta(ti, tg, "NORMAL", 3))
        d = delta(ti, tg, uv_set, 2)
        if d is not None:
            tc = texcoords[:, :2]
            d = texcoords_to_uvs(tc + d, tex) - texcoords_to_uvs(tc, tex)
        du.append(d)
    return Targets(dp, dn, du)


def morph(base, deltas, weights) -> np.ndarray:
    """``base + sum_i weights[i] deltas[i]``: base (V, k), deltas (T, V, k) (or a list
    of T (V, k) arrays, None where a target has none), weights (T,)."""
    base = np.asarray(base, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    out = base.copy()
    for i in np.flatnonzero(w):
        if deltas[i] is not None:
            out += w[i] * np.asarray(deltas[i], dtype=np.float64)
    return out


def morph_primitive(positions, normals, uvs, targets: Targets, weights):
    """(positions, normals, uvs) of a primitive at morph ``weights`` (T,):
    ``p = POSITION + sum_i w_i dPOSITION_i``, uvs likewise, and
    ``n = normalize(NORMAL + sum_i w_i dNORMAL_i)`` when every target with ``w_i != 0``
    has NORMAL deltas, else None: a target that moves vertices without saying how the
    normals turn leaves them to be recomputed from the morphed triangles."""
    w = np.asarray(weights, dtype=np.float64)[: len(targets.positions)]
    if not np.any(w):
        return positions, normals, uvs
    pos = morph(positions, targets.positions, w)
    uv = None if uvs is None else morph(uvs, targets.uvs, w)
    nrm = None
    used = np.flatnonzero(w)
    if normals is not None and all(targets.normals[i] is not None for i in used):
        nrm = morph(normals, targets.normals, w)
        ln = np.linalg.norm(nrm, axis=1, keepdims=True)
        nrm = nrm / np.where(ln > 0, ln, 1.0)
    return pos, nrm, uv


def read_gltf_parts(p: Path, warnings: list, location=None):
    """Parts for mesh_io (see the module docstring) and the file's materials."""
    g = GltfFile(p, location)
    materials: list[FileMaterial] = []
    mat_row: dict[int, int] = {}
    parts = []
    for node_i, world in g.world_nodes():
        node = g.item("nodes", node_i, "node")
        if "mesh" not in node:
            continue
        mesh = g.item("meshes", node["mesh"], "mesh")
        for k, prim in enumerate(mesh.get("primitives", [])):
            mode = prim.get("mode", 4)
            what = f"meshes[{node['mesh']}].primitives[{k}]"
            vertex, attr, faces = primitive_reader(g, prim, what)
            pos = vertex("POSITION")
            if mode not in (4, 5, 6):
                parts.append(("points" if mode == 0 else "other", len(pos)))
                continue
            faces = primitive_faces(g, prim, mode, len(pos), faces, what, warnings)
            row, tex = primitive_material(g, prim.get("material"), mat_row, materials,
                                          warnings)
            fm = None if row < 0 else np.full(len(faces), row, np.int32)
            nrm = vertex("NORMAL")
            uv_set = primitive_uv_set(attr, tex, warnings)
            tc = vertex(uv_set)
            uv = None if tc is None else texcoords_to_uvs(tc, tex)
            # at rest a mesh shows its default morph weights (the node's, else the mesh's),
            # as Blender shows shape keys at their values
            w = node.get("weights", mesh.get("weights"))
            if prim.get("targets") and w is not None and np.any(np.asarray(w, float)):
                t = primitive_targets(g.accessor, prim, len(pos), uv_set, tc, tex,
                                      lambda r: g.fail(f"{what}: {r}"))    # noqa: B023
                pos, nrm, uv = morph_primitive(pos, nrm, uv, t, _weights(g, w, t, what))
            col = vertex("COLOR_0")
            if col is not None:
                col = col[:, :3]
            parts.append(("mesh", (pos, faces, nrm, uv, world, col, fm)))
    return parts, tuple(materials)


def _weights(g: GltfFile, w, targets: Targets, what: str) -> np.ndarray:
    # gltf_schema has checked that ``w`` is a list of finite numbers
    w = np.asarray(w, dtype=np.float64)
    if len(w) != len(targets.positions):
        raise g.fail(f"{what}: {len(w)} morph weights for {len(targets.positions)} targets")
    return w


#: Each vertex attribute semantic's allowed widths (glTF 2.0 "Meshes", attribute table).
ATTRIBUTE_WIDTHS = {"POSITION": (3,), "NORMAL": (3,), "TANGENT": (4,), "TEXCOORD": (2,),
                    "COLOR": (3, 4), "JOINTS": (4,), "WEIGHTS": (4,)}


def primitive_reader(g: GltfFile, prim: dict, what: str):
    """(vertex, attributes, faces) of a primitive.  ``vertex(name)`` is attribute ``name``
    as (V, k) float64 (None when absent), checked: k one of ATTRIBUTE_WIDTHS for its
    semantic and V equal to POSITION's count.  Plain primitives read ``g``'s accessors
    and return faces None (the caller reads ``indices``).  Draco-compressed ones
    (KHR_draco_mesh_compression) read the decoded data and return its triangles;
    ``attributes`` then maps each name the data holds to itself.  Morph targets stay
    plain accessors in the decoded vertex order, which encoders keep for meshes with
    targets (sequential encoding)."""
    attr = prim.get("attributes", {})
    if "POSITION" not in attr:
        raise g.fail(f"{what} has no POSITION")
    draco = (prim.get("extensions") or {}).get(DRACO)
    read, faces = g.accessor, None
    if draco is not None:
        decoded, faces = _draco_decode(g, draco, attr, what)
        attr = {n: n for n in attr if n in decoded}
        if "POSITION" not in attr:
            raise g.fail(f"{what}: the Draco extension does not list POSITION among its "
                         "attributes")
        read = decoded.__getitem__
    count = []

    def vertex(name):
        if name is None or name not in attr:
            return None
        a = np.asarray(read(attr[name]), dtype=np.float64)
        widths = ATTRIBUTE_WIDTHS.get(name.split("_")[0] if name[-1].isdigit() else name)
        if widths is not None and a.shape[1] not in widths:
            raise g.fail(f"{what}: {name} has {a.shape[1]} components, glTF gives it "
                         f"{' or '.join(map(str, widths))}")
        if count and len(a) != count[0]:
            raise g.fail(f"{what}: {name} has {len(a)} values for {count[0]} vertices")
        return a

    count.append(len(vertex("POSITION")))
    return vertex, attr, faces


def _draco_decode(g: GltfFile, ext: dict, accessors: dict, what: str):
    """KHR_draco_mesh_compression through DracoPy (the ``draco`` extra): ({attribute
    name: (n, k) float64}, faces (m, 3) int64).  Integer attributes are normalised as
    the primitive's accessor says (``normalized``, by its componentType's maximum), and
    integer colours always (the spec requires them normalised)."""
    import DracoPy

    d, s, n, _ = g.view_bytes(ext.get("bufferView", -1))
    try:
        mesh = DracoPy.decode(bytes(d[s:s + n]))
    except Exception as exc:        # DracoPy raises its own exception types
        raise g.fail(f"{what}: cannot decode its Draco data ({type(exc).__name__}: "
                     f"{exc})") from None
    out = {}
    for name, uid in (ext.get("attributes") or {}).items():
        a = mesh.get_attribute_by_unique_id(uid)
        if a is None:
            raise g.fail(f"{what}: Draco attribute {uid} ({name}) is not in the data")
        arr = np.asarray(a["data"])
        arr = arr.reshape(len(arr), -1)
        if np.issubdtype(arr.dtype, np.integer):
            acc = g.item("accessors", accessors[name], "accessor") if name in accessors else {}
            kind = _COMPONENTS.get(acc.get("componentType"), arr.dtype.type)
            if acc.get("normalized") or name.startswith("COLOR"):
                arr = np.maximum(arr.astype(np.float64) / np.iinfo(kind).max, -1.0)
        out[name] = arr.astype(np.float64)
    faces = np.asarray(mesh.faces, np.int64).reshape(-1, 3)
    return out, faces


def primitive_faces(g: GltfFile, prim: dict, mode: int, n_vertices: int, faces, what: str,
                    warnings: list) -> np.ndarray:
    """(m, 3) int64 triangles of a primitive (mode 4, 5 or 6) with ``n_vertices``
    vertices: ``faces`` when :func:`primitive_reader` decoded them (Draco), else its
    ``indices`` (or 0 .. V-1 without) through :func:`primitive_triangles`.  A list whose
    count is not a multiple of 3 (invalid by the specification) loses its trailing
    partial triangle, and a triangle with an index outside 0 .. V-1 is dropped (as the
    OBJ and PLY readers' cleaning pass drops one), each with a note in ``warnings``.
    Both readers (static and played) read faces through here."""
    if faces is None:
        idx = (g.accessor(prim["indices"]).reshape(-1) if "indices" in prim
               else np.arange(n_vertices, dtype=np.int64))
        if mode == 4 and len(idx) % 3:
            warnings.append(f"{what} has {len(idx)} indices, not a multiple of 3: the last "
                            f"{len(idx) % 3} are dropped")
        faces = primitive_triangles(idx.astype(np.int64), mode)
    bad = ((faces < 0) | (faces >= n_vertices)).any(axis=1)
    if bad.any():
        warnings.append(f"{what}: {int(bad.sum())} triangles with indices outside "
                        f"0..{n_vertices - 1} are dropped")
        faces = faces[~bad]
    return faces


def primitive_triangles(idx: np.ndarray, mode: int) -> np.ndarray:
    """(m, 3) triangles of a primitive's indices: mode 4 a list (a trailing partial
    triangle dropped), 5 a strip (triangle i is (i, i+1, i+2), odd ones as (i, i+2, i+1)
    to keep the winding), 6 a fan around the first index."""
    if mode == 4:
        n = len(idx) - len(idx) % 3
        return idx[:n].reshape(-1, 3)
    if len(idx) < 3:
        return np.zeros((0, 3), np.int64)
    i = np.arange(len(idx) - 2)
    if mode == 5:            # strip: every other triangle flips to keep the winding
        a, b, c = idx[i], idx[i + 1], idx[i + 2]
        odd = i % 2 == 1
        return np.stack([a, np.where(odd, c, b), np.where(odd, b, c)], axis=1)
    return np.stack([np.full(len(i), idx[0]), idx[i + 1], idx[i + 2]], axis=1)   # fan


# ---------------------------------------------------------------------- cameras / lights


def read_gltf_cameras(path, location=None) -> list[dict]:
    """Every camera node of the default scene, in order: dicts with ``name``, ``type``
    ("perspective" | "orthographic"), ``position``, ``look_at``, ``up``, ``fov``
    (degrees), ``height`` (orthographic), ``near``, ``far`` (None when infinite)."""
    g = GltfFile(Path(path), location)
    out = []
    for node_i, world in g.world_nodes():
        node = g.item("nodes", node_i, "node")
        if "camera" not in node:
            continue
        cam = g.item("cameras", node["camera"], "camera")
        eye = world[:3, 3]
        fwd = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
        up = world[:3, :3] @ np.array([0.0, 1.0, 0.0])
        fwd /= np.linalg.norm(fwd)
        up /= np.linalg.norm(up)
        f3 = lambda a: tuple(float(x) for x in a)     # noqa: E731
        c = {"name": str(cam.get("name") or node.get("name") or f"camera{node['camera']}"),
             "position": f3(eye), "look_at": f3(eye + fwd), "up": f3(up)}
        if cam.get("type") == "orthographic":
            o = cam.get("orthographic", {})
            c.update(type="orthographic", height=2.0 * float(o.get("ymag", 1.0)),
                     near=float(o.get("znear", 0.01)), far=float(o.get("zfar", 1000.0)))
        else:
            pp = cam.get("perspective", {})
            c.update(type="perspective", fov=math.degrees(float(pp.get("yfov", 0.8))),
                     near=float(pp.get("znear", 0.01)),
                     far=float(pp["zfar"]) if "zfar" in pp else None)
        out.append(c)
    return out


def read_gltf_lights(path, warnings: list, location=None) -> list[dict]:
    """KHR_lights_punctual lights placed by their nodes: dicts with ``type`` ("point" |
    "directional"), ``intensity`` (3 floats, color x intensity, see the module
    docstring), ``position`` or ``direction`` (unit, the direction light travels)."""
    g = GltfFile(Path(path), location)
    defs = ((g.doc.get("extensions") or {}).get("KHR_lights_punctual") or {}).get("lights", [])
    out = []
    for node_i, world in g.world_nodes():
        node = g.item("nodes", node_i, "node")
        ref = (node.get("extensions") or {}).get("KHR_lights_punctual")
        if not isinstance(ref, dict) or "light" not in ref:
            continue
        li = ref["light"]
        if not isinstance(li, int) or not 0 <= li < len(defs):
            raise g.fail(f"node {node_i}: KHR_lights_punctual light {li!r} is out of range "
                         f"({len(defs)} lights)")
        d = defs[li]
        color = np.asarray(d.get("color", (1.0, 1.0, 1.0)), np.float64)
        inten = tuple(float(x) for x in color * float(d.get("intensity", 1.0)))
        typ = d.get("type")
        name = str(d.get("name") or f"light{li}")
        if typ == "directional":
            dv = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
            out.append({"name": name, "type": "directional", "intensity": inten,
                        "direction": tuple(float(x) for x in dv / np.linalg.norm(dv))})
        elif typ in ("point", "spot"):
            if typ == "spot":
                warnings.append(f"{g.path}: spot light {name!r} is rendered as a point light "
                                "(cones are not modelled)")
            if "range" in d:
                warnings.append(f"{g.path}: light {name!r}: 'range' is ignored")
            out.append({"name": name, "type": "point", "intensity": inten,
                        "position": tuple(float(x) for x in world[:3, 3])})
        else:
            raise g.fail(f"KHR_lights_punctual light {li} has unknown type {typ!r}")
    return out


# ---------------------------------------------------------------------- writing


class GltfWriter:
    """Build a glTF 2.0 file from numpy arrays: ``w.accessor(array)`` appends the data
    to one buffer and returns the accessor index; fill ``w.doc`` (meshes, materials,
    nodes, ...) yourself; ``w.save(path)`` writes ``.glb`` (binary chunk) or ``.gltf``
    (the buffer as a base64 ``data:`` URI)."""

    _TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
    _CODES = {np.dtype(np.float32): 5126, np.dtype(np.uint32): 5125,
              np.dtype(np.uint16): 5123, np.dtype(np.uint8): 5121}

    def __init__(self):
        self.doc: dict = {"asset": {"version": "2.0", "generator": "cgrender GltfWriter"},
                          "buffers": [{}], "bufferViews": [], "accessors": []}
        self.blob = bytearray()

    def _view(self, data: bytes, target: int | None = None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.blob += data
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array, normalized: bool = False) -> int:
        """Append ``array`` as an accessor whose type follows its shape and dtype (float64
        stored as float32, other integers as uint32; a 1-d unsigned array is an index
        buffer); float accessors carry min/max.  Returns its index."""
        a = np.ascontiguousarray(array)
        if a.dtype == np.float64:
            a = a.astype(np.float32)
        if a.dtype.kind in "iu" and a.dtype not in self._CODES:
            a = a.astype(np.uint32)
        width = 1 if a.ndim == 1 else a.shape[1]
        index = a.ndim == 1 and a.dtype.kind == "u"
        bounds = None
        if a.dtype == np.float32 and not index and len(a):
            bounds = (np.atleast_1d(a.min(axis=0)).astype(float).tolist(),
                      np.atleast_1d(a.max(axis=0)).astype(float).tolist())
        return self.typed_accessor(a, self._TYPES[width], self._CODES[a.dtype],
                                   normalized=normalized, bounds=bounds,
                                   target=34963 if index else 34962)

    def typed_accessor(self, a, kind: str, component: int, *, normalized: bool = False,
                       bounds=None, target: int | None = None) -> int:
        """Append the array ``a`` as an accessor of glTF type ``kind`` ('SCALAR', 'VEC3',
        'MAT4', ...) and component type code ``component`` (its rows are the elements;
        stored little-endian), with ``bounds`` = (min list, max list) if given and the
        bufferView ``target`` if given.  Returns its index."""
        a = np.ascontiguousarray(a)
        acc = {"bufferView": self._view(a.astype(a.dtype.newbyteorder("<")).tobytes(), target),
               "componentType": int(component), "count": int(a.shape[0]), "type": kind}
        if normalized:
            acc["normalized"] = True
        if bounds is not None:
            acc["min"], acc["max"] = list(bounds[0]), list(bounds[1])
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def image(self, encoded: bytes, mime: str = "image/png") -> int:
        """An embedded image (bufferView); returns its index in ``images``."""
        self.doc.setdefault("images", []).append({"bufferView": self._view(encoded),
                                                  "mimeType": mime})
        return len(self.doc["images"]) - 1

    def save(self, path) -> Path:
        """Write ``.glb`` (binary chunk) or ``.gltf`` (base64 buffer); returns the path."""
        path = Path(path)
        # the caller may have replaced doc wholesale: the one buffer is this writer's blob
        buffers = self.doc.setdefault("buffers", [])
        if not buffers:
            buffers.append({})
        buffers[0]["byteLength"] = len(self.blob)
        if path.suffix.lower() == ".glb":
            self.doc["buffers"][0].pop("uri", None)
            js = json.dumps(self.doc).encode("utf-8")
            js += b" " * (-len(js) % 4)
            binary = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
            total = 12 + 8 + len(js) + 8 + len(binary)
            out = (struct.pack("<III", 0x46546C67, 2, total)
                   + struct.pack("<II", len(js), 0x4E4F534A) + js
                   + struct.pack("<II", len(binary), 0x004E4942) + binary)
            path.write_bytes(out)
        else:
            self.doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                             + base64.b64encode(bytes(self.blob)).decode())
            path.write_text(json.dumps(self.doc, indent=1))
        return path
