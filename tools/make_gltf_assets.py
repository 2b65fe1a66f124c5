"""Write the glTF assets of the scenes whose materials come from mesh files, with
cgrender's own :class:`cgrender.geometry.gltf.GltfWriter`:

- ``assets/pbr_spheres.glb``: a 5 x 5 grid of spheres, metallic 0 .. 1 bottom to top,
  roughness 0 .. 1 left to right, one material each (base colour a copper-like
  (0.95, 0.64, 0.54)); with a camera and two KHR_lights_punctual lights, so
  scenes/pbr_spheres.yaml takes its camera and lights from the file;
- ``assets/spot.glb``: Keenan Crane's Spot (assets/spot.obj, public domain) with
  assets/spot_texture_256.png embedded as its baseColorTexture.

Run from the repository root:  python tools/make_gltf_assets.py
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cgrender.geometry.gltf import GltfWriter
from cgrender.geometry.mesh_io import load_mesh
from cgrender.geometry.normals import vertex_normals
from cgrender.geometry.primitives import sphere

ASSETS = Path(__file__).resolve().parent.parent / "assets"
BASE = (0.95, 0.64, 0.54)
STEPS = (0.0, 0.25, 0.5, 0.75, 1.0)


def pbr_spheres(path=ASSETS / "pbr_spheres.glb"):
    w = GltfWriter()
    s = sphere(0.42, (0.0, 0.0, 0.0), 48)
    pos = w.accessor(s.positions)
    nrm = w.accessor(s.normals)
    idx = w.accessor(s.faces.reshape(-1).astype(np.uint32))
    w.doc["materials"], w.doc["meshes"], nodes = [], [], []
    for i, metallic in enumerate(STEPS):
        for j, roughness in enumerate(STEPS):
            w.doc["materials"].append({
                "name": f"metal{metallic:g}_rough{roughness:g}",
                "pbrMetallicRoughness": {"baseColorFactor": [*BASE, 1.0],
                                         "metallicFactor": metallic,
                                         "roughnessFactor": roughness}})
            w.doc["meshes"].append({"primitives": [{
                "attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx,
                "material": len(w.doc["materials"]) - 1}]})
            nodes.append({"mesh": len(w.doc["meshes"]) - 1,
                          "translation": [(j - 2) * 1.0, (i - 2) * 1.0, 0.0]})
    # camera on +z looking at the grid; lights: a warm point light (candela) up left and
    # a dim directional fill (lux) from the front
    nodes.append({"camera": 0, "translation": [0.0, 0.0, 9.0]})
    nodes.append({"translation": [-4.0, 4.0, 6.0],
                  "extensions": {"KHR_lights_punctual": {"light": 0}}})
    tilt = math.radians(-10.0)
    nodes.append({"rotation": [math.sin(tilt / 2), 0.0, 0.0, math.cos(tilt / 2)],
                  "extensions": {"KHR_lights_punctual": {"light": 1}}})
    w.doc["nodes"] = nodes
    w.doc["cameras"] = [{"type": "perspective", "name": "front",
                         "perspective": {"yfov": math.radians(36.0), "znear": 0.5, "zfar": 50.0}}]
    w.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    w.doc["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "point", "name": "key", "color": [1.0, 0.97, 0.92], "intensity": 70.0},
        {"type": "directional", "name": "fill", "color": [0.8, 0.85, 1.0], "intensity": 0.25}]}}
    w.doc["scenes"] = [{"nodes": list(range(len(nodes)))}]
    w.doc["scene"] = 0
    w.save(path)


def spot_glb(path=ASSETS / "spot.glb"):
    m = load_mesh(ASSETS / "spot.obj")
    w = GltfWriter()
    uv = np.stack([m.uvs[:, 0], 1.0 - m.uvs[:, 1]], axis=1)      # glTF: v down
    prim = {"attributes": {"POSITION": w.accessor(m.positions),
                           "NORMAL": w.accessor(vertex_normals(m.positions, m.faces)),
                           "TEXCOORD_0": w.accessor(uv)},
            "indices": w.accessor(m.faces.reshape(-1).astype(np.uint32)), "material": 0}
    img = w.image((ASSETS / "spot_texture_256.png").read_bytes())
    w.doc.update(
        materials=[{"name": "spot_hide", "pbrMetallicRoughness": {
            "baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 0.55}}],
        textures=[{"source": img, "sampler": 0}],
        samplers=[{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}],
        meshes=[{"primitives": [prim]}], nodes=[{"mesh": 0, "name": "spot"}],
        scenes=[{"nodes": [0]}], scene=0)
    w.save(path)


if __name__ == "__main__":
    pbr_spheres()
    spot_glb()
