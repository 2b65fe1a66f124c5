"""Regenerate assets/creature_face.glb (run from the repository root).

    PYTHONPATH=. python tools/make_face.py

A cartoon creature head for scenes/expressions.yaml: a unit sphere (64 x 44 grid, front
+z) with two bulging eyes and a mouth groove, three morph targets and a two-joint skin.

- morph targets (differences from the base, as glTF stores them; no NORMAL, so the
  renderer recomputes normals): ``smile`` bends the mouth groove up at the corners,
  ``open`` widens and deepens it, ``blink`` flattens the eye bulges;
- skin: joint ``neck`` at (0, -1, 0), joint ``head`` at the centre; vertices below the
  centre blend from neck to head, the rest follow the head; inverse bind matrices are the
  inverses of the joints' rest world matrices;
- clip ``Expressions`` (4 s, LINEAR): neutral -> smile (1 s) -> surprised, open mouth
  (2 s) -> blink (3 s) -> neutral (4 s, equal to 0 s, so it loops), while the head nods
  and turns a little (rotation keys on ``head``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cgrender.animation.gltf_animation import Writer

OUT = Path(__file__).resolve().parent.parent / "assets" / "creature_face.glb"
EYES = [np.array([s * 0.36, 0.30, 0.88]) for s in (-1.0, 1.0)]


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def head(smile=0.0, open_=0.0, blink=0.0, nu=64, nv=44):
    """Vertices (V, 3) and faces of the head with the given expression."""
    theta = np.linspace(0.0, math.pi, nv + 1)               # polar, from +y
    phi = np.linspace(-math.pi, math.pi, nu + 1)             # azimuth, 0 = front (+z)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(th) * np.sin(ph), np.cos(th), np.sin(th) * np.cos(ph)], axis=-1)
    r = np.ones(th.shape)
    for e in EYES:
        ang = np.arccos(np.clip(d @ _unit(e), -1, 1))
        r += (0.16 - 0.12 * blink) * np.exp(-(ang / 0.2) ** 2)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    curve = -0.38 + 1.3 * smile * x ** 2                      # the mouth line, corners up
    width = 0.045 + 0.08 * open_
    depth = 0.09 + 0.16 * open_
    along = np.clip(1.0 - (np.abs(x) / 0.5) ** 4, 0.0, 1.0) * (z > 0)
    r -= depth * along * np.exp(-((y - curve) / width) ** 2)
    verts = (d * r[..., None]).reshape(-1, 3)
    faces = []
    for i in range(nv):
        for j in range(nu):
            a, b = i * (nu + 1) + j, i * (nu + 1) + j + 1
            c, e = a + nu + 1, b + nu + 1
            if i > 0:
                faces.append((a, c, b))          # counter-clockwise seen from outside
            if i < nv - 1:
                faces.append((b, c, e))
    return verts, np.array(faces, np.uint32)


def _quat(axis, deg):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    h = math.radians(deg) / 2
    return [*(axis * math.sin(h)), math.cos(h)]


def main():
    base, faces = head()
    targets = {"smile": head(smile=1.0)[0], "open": head(open_=1.0)[0], "blink": head(blink=1.0)[0]}
    w = Writer()
    # skin weights: head 1 above the centre, blending to the neck at the bottom
    t = np.clip((base[:, 1] + 1.0) / 1.0, 0.0, 1.0)
    weights = np.stack([1.0 - t, t, 0 * t, 0 * t], axis=1).astype(np.float32)
    joints = np.tile(np.array([0, 1, 0, 0], np.uint8), (len(base), 1))
    prim = {"attributes": {"POSITION": w.accessor(base.astype(np.float32), "VEC3", minmax=True),
                           "JOINTS_0": w.accessor(joints, "VEC4", component=5121),
                           "WEIGHTS_0": w.accessor(weights, "VEC4")},
            "indices": w.accessor(faces, "SCALAR", component=5125),
            "targets": [{"POSITION": w.accessor((tp - base).astype(np.float32), "VEC3",
                                                minmax=True)}
                        for tp in targets.values()]}
    w.doc["meshes"] = [{"name": "head", "primitives": [prim], "weights": [0.0, 0.0, 0.0],
                        "extras": {"targetNames": list(targets)}}]
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[0, 1, 3] = 1.0            # neck's rest world is T(0, -1, 0)
    w.doc["skins"] = [{"joints": [1, 2],
                       "inverseBindMatrices": w.accessor(ibm.transpose(0, 2, 1), "MAT4")}]
    w.doc["nodes"] = [{"name": "creature", "mesh": 0, "skin": 0},
                      {"name": "neck", "translation": [0, -1, 0], "children": [2]},
                      {"name": "head", "translation": [0, 1, 0]}]
    w.doc["scenes"] = [{"nodes": [0, 1]}]
    w.doc["scene"] = 0
    times = w.accessor(np.array([0, 1, 2, 3, 4], np.float32), "SCALAR", minmax=True)
    wts = np.array([[0, 0, 0], [1, 0, 0], [0.2, 1, 0], [0.3, 0, 1], [0, 0, 0]], np.float32)
    rot = np.array([_quat([0, 1, 0], 0), _quat([1, 0, 0], 8), _quat([1, -0.3, 0], -10),
                    _quat([0, 1, 0], 12), _quat([0, 1, 0], 0)], np.float32)
    w.doc["animations"] = [{"name": "Expressions",
                            "samplers": [{"input": times, "output": w.accessor(wts, "SCALAR")},
                                         {"input": times, "output": w.accessor(rot, "VEC4")}],
                            "channels": [{"sampler": 0,
                                          "target": {"node": 0, "path": "weights"}},
                                         {"sampler": 1,
                                          "target": {"node": 2, "path": "rotation"}}]}]
    w.save(OUT)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes, {len(base)} vertices, "
          f"{len(faces)} triangles)")


if __name__ == "__main__":
    main()
