"""glTF character benchmark: animation + morph targets + skinning per frame, and raster fps.

    python benchmarks/bench_gltf_animation.py              # both parts
    python benchmarks/bench_gltf_animation.py --only eval  # evaluation only
    python benchmarks/bench_gltf_animation.py --frames 24  # frames for the raster part

The script writes its own character (nothing is downloaded): 50 joints (a 10-joint spine
and four 10-joint limbs hanging from it), a tube of 25 rings x 16 segments around every
bone (20,000 vertices, LBS weights to the bone's joint and its parent), four morph targets
(bulges on the four limbs), and one clip of 2 s: LINEAR rotation keys every 0.1 s on every
joint and a weights channel driving all four targets.

- eval: ``gltf_animation.geometry`` per frame (clip sampling, node matrices, morph blend,
  normals, LBS), ms per frame (median / mean / max over 60 frames at 30 fps), and the
  share of that spent in ``evaluate`` (sampling + hierarchy) alone;
- raster: ``cgrender animate``'s own path (``api.animate``), 640 x 480, ssaa 1, PNG
  frames to a temporary folder: frames per second end to end (scene load, animation,
  skinning, build, raster, PNG), after one warm-up frame (Numba compilation excluded).
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))       # measure this checkout

from cgrender.animation import gltf_animation as G  # noqa: E402

RINGS, SEGMENTS, CHAIN = 25, 16, 10


def _quat(axis, rad):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([axis * math.sin(rad / 2), [math.cos(rad / 2)]])


def character(path: Path) -> Path:
    """Write the benchmark character (module docstring) to ``path``; returns it."""
    # joints: spine 0..9 up the y axis; limbs hang from spine joints 2 and 8, left/right
    parents, offsets = [], []
    for k in range(CHAIN):
        parents.append(k - 1)
        offsets.append([0, 0.0 if k == 0 else 0.3, 0])
    for attach, side in ((2, -1), (2, 1), (8, -1), (8, 1)):
        for k in range(CHAIN):
            parents.append(attach if k == 0 else len(parents) - 1)
            offsets.append([side * 0.25, -0.05, 0] if k == 0 else [side * 0.05, -0.2, 0])
    j = len(parents)
    rest_world = np.zeros((j, 3))
    for i, (p, o) in enumerate(zip(parents, offsets)):
        rest_world[i] = (rest_world[p] if p >= 0 else 0) + np.asarray(o)
    # a tube around each bone (parent -> joint; the root's bone is a short stub)
    pos, faces, jidx, wts, limb = [], [], [], [], []
    ang = np.linspace(0, 2 * math.pi, SEGMENTS, endpoint=False)
    for i, p in enumerate(parents):
        a = rest_world[p] if p >= 0 else rest_world[i] - [0, 0.3, 0]
        b = rest_world[i]
        d = b - a
        d = d / np.linalg.norm(d)
        u = np.cross(d, [0, 0, 1.0])
        u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0, 0])
        v = np.cross(d, u)
        base = len(pos) * 0 + sum(len(x) for x in pos)
        ring_pts = []
        for r in range(RINGS):
            s = r / (RINGS - 1)
            c = a + s * (b - a)
            ring_pts.append(c + 0.06 * (np.outer(np.cos(ang), u) + np.outer(np.sin(ang), v)))
            w_child = min(1.0, 0.5 + s)      # blend towards the parent near the bone's start
            for _ in range(SEGMENTS):
                jidx.append([i, max(p, 0), 0, 0])
                wts.append([w_child, 1 - w_child, 0, 0])
                limb.append(-1 if i < CHAIN else (i - CHAIN) // CHAIN)
        pos.append(np.concatenate(ring_pts))
        for r in range(RINGS - 1):
            for s_ in range(SEGMENTS):
                q0 = base + r * SEGMENTS + s_
                q1 = base + r * SEGMENTS + (s_ + 1) % SEGMENTS
                faces += [(q0, q1, q1 + SEGMENTS), (q0, q1 + SEGMENTS, q0 + SEGMENTS)]
    pos = np.concatenate(pos)
    limb = np.asarray(limb)
    w = G.Writer()
    targets = []
    for t in range(4):      # bulge limb t outwards from its bones
        dp = np.zeros_like(pos)
        sel = limb == t
        dp[sel, 0] = 0.05 * np.sign(pos[sel, 0])
        dp[sel, 2] = 0.04
        targets.append({"POSITION": w.accessor(dp.astype(np.float32), "VEC3", minmax=True)})
    prim = {"attributes": {"POSITION": w.accessor(pos.astype(np.float32), "VEC3", minmax=True),
                           "JOINTS_0": w.accessor(np.asarray(jidx, np.uint8), "VEC4", component=5121),
                           "WEIGHTS_0": w.accessor(np.asarray(wts, np.float32), "VEC4")},
            "indices": w.accessor(np.asarray(faces, np.uint32), "SCALAR", component=5125),
            "targets": targets}
    w.doc["meshes"] = [{"primitives": [prim], "weights": [0, 0, 0, 0],
                        "extras": {"targetNames": ["a", "b", "c", "d"]}}]
    nodes = [{"name": "body", "mesh": 0, "skin": 0}]
    children = [[] for _ in range(j)]
    for i, p in enumerate(parents):
        if p >= 0:
            children[p].append(i + 1)
    for i in range(j):
        n = {"name": f"j{i}", "translation": list(map(float, offsets[i]))}
        if children[i]:
            n["children"] = children[i]
        nodes.append(n)
    w.doc["nodes"] = nodes
    w.doc["scenes"] = [{"nodes": [0, 1]}]
    ibm = np.tile(np.eye(4), (j, 1, 1))
    ibm[:, :3, 3] = -rest_world
    w.doc["skins"] = [{"joints": list(range(1, j + 1)),
                       "inverseBindMatrices": w.accessor(ibm.transpose(0, 2, 1).astype(np.float32), "MAT4")}]
    times = np.arange(21) * 0.1
    inp = w.accessor(times.astype(np.float32), "SCALAR", minmax=True)
    samplers, channels = [], []
    rng = np.random.default_rng(14)
    for i in range(j):
        amp, phase = rng.uniform(0.1, 0.4), rng.uniform(0, 2 * math.pi)
        axis = rng.normal(size=3)
        q = np.array([_quat(axis, amp * math.sin(2 * math.pi * t / 2.0 + phase)) for t in times])
        samplers.append({"input": inp, "output": w.accessor(q.astype(np.float32), "VEC4")})
        channels.append({"sampler": i, "target": {"node": i + 1, "path": "rotation"}})
    wv = 0.5 + 0.5 * np.sin(2 * math.pi * times[:, None] / 2.0 + np.arange(4)[None] * 1.3)
    samplers.append({"input": inp, "output": w.accessor(wv.astype(np.float32), "SCALAR")})
    channels.append({"sampler": j, "target": {"node": 0, "path": "weights"}})
    w.doc["animations"] = [{"name": "Dance", "samplers": samplers, "channels": channels}]
    return w.save(path)


def bench_eval(path: Path):
    asset = G.load(path)
    clip = asset.clip("Dance")
    prim = asset.meshes[0][0][0]
    print(f"character: {len(prim.positions)} vertices, {len(prim.faces)} triangles, "
          f"{len(asset.skins[0][0])} joints, {len(prim.d_positions)} morph targets, "
          f"clip {clip.name} {clip.duration:g} s, {len(clip.channels)} channels")
    G.geometry(asset, clip, 0.0)                 # warm-up (Numba LBS kernel)
    full, ev = [], []
    for k in range(60):
        t = k / 30.0
        t0 = time.perf_counter()
        G.evaluate(asset, clip, clip.clip_time(t, "loop"))
        t1 = time.perf_counter()
        G.geometry(asset, clip, t, "loop")
        t2 = time.perf_counter()
        ev.append((t1 - t0) * 1e3)
        full.append((t2 - t1) * 1e3)
    print(f"animation + morph + normals + skinning per frame: median {statistics.median(full):.2f} ms, "
          f"mean {statistics.mean(full):.2f}, max {max(full):.2f}")
    print(f"  of which clip sampling + node hierarchy (evaluate): median {statistics.median(ev):.2f} ms")


def bench_raster(path: Path, frames: int):
    from cgrender import api

    d = path.parent
    scene = d / "bench.yaml"
    scene.write_text(f"""\
render: {{width: 640, height: 480, ssaa: 1}}
animation: {{fps: 30}}
camera: {{position: [0, 1.5, 6], look_at: [0, 1.3, 0], fov: 40}}
lights: [{{type: point, position: [3, 5, 6], intensity: [60, 60, 60]}}, {{type: ambient, intensity: [0.2, 0.2, 0.2]}}]
objects:
  - {{mesh: {path.name}, animation: {{clip: Dance, wrap: loop}}}}
""")
    out = str(d / "f_%04d.png")
    api.animate(scene, out, "0:0")            # warm-up: compile
    t0 = time.perf_counter()
    res = api.animate(scene, out, f"1:{frames}")
    dt = time.perf_counter() - t0
    n = len(res.written) if hasattr(res, "written") else frames
    print(f"raster 640x480 end to end (load, animate, skin, build, raster, PNG): "
          f"{n / dt:.2f} frames/s ({dt / n * 1e3:.0f} ms/frame over {n} frames)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("eval", "raster"))
    ap.add_argument("--frames", type=int, default=24)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = character(Path(tmp) / "character.glb")
        print(f"wrote {path.stat().st_size / 2**20:.1f} MiB character")
        if a.only in (None, "eval"):
            bench_eval(path)
        if a.only in (None, "raster"):
            bench_raster(path, a.frames)


if __name__ == "__main__":
    main()
