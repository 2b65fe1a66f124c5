"""Animation benchmarks: IK solve time per frame and skinning time per frame.

    python benchmarks/bench_animation.py                  # everything
    python benchmarks/bench_animation.py --only ik        # IK only
    python benchmarks/bench_animation.py --only skinning  # skinning only
    python benchmarks/bench_animation.py --only frames    # animate fps, 640x480 raster

IK (:func:`bench_ik`): a 7-joint chain (unit bones; free joints, and a second run with
Euler limits on every joint, and a third with swing-twist limits), the end effector following a target that moves along a
smooth closed curve inside the reach, one solve per frame warm-started from the previous
frame (``ik.solve_sequence``); per solver: median / mean / max ms per frame, the largest
error and the share of frames reached.

Skinning (:func:`bench_skinning`): the 31-joint skeleton of ``assets/walk.bvh`` with a
~20k-vertex mesh (capsules around its bones, automatic inverse-distance weights, 4 per
vertex), posed by every frame of the clip; ms per frame of the skinning kernel alone and
of FK + skinning matrices + kernel, for LBS and DQS.

Timings are after a warm-up (Numba compilation excluded) on whatever else the machine is
running; report the machine state with the numbers.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
# measure the checkout this script sits in, even where another cgrender is installed
sys.path.insert(0, os.path.dirname(HERE))

ROOT = os.path.dirname(HERE)


# --------------------------------------------------------------------------- IK


def ik_chain(limits):
    """limits: False, True / 'euler' (an Euler box per joint) or 'swing-twist' (a 70-degree
    swing cone and a +-45-degree twist about each bone)."""
    from cgrender.animation.skeleton import Skeleton

    n = 7
    names = [f"j{i}" for i in range(n)] + ["tip"]
    lim = st = None
    if limits is True or limits == "euler":
        box = [[-120, 120], [-60, 60], [-90, 90]]
        lim = [box] * n + [None]
    elif limits == "swing-twist":
        st = [(70.0, (-45.0, 45.0), None)] * n + [None]
    return Skeleton(names, [-1] + list(range(n)), [[0, 0, 0]] + [[0, 1.0, 0]] * n,
                    ["zxy"] * (n + 1), lim, swing_twist=st)


def ik_targets(frames: int):
    """A closed 3D curve inside the 7-unit reach (between 2.5 and 5.6 from the root)."""
    t = np.linspace(0.0, 2 * math.pi, frames, endpoint=False)
    return np.stack([3.0 * np.cos(t), 3.5 + 1.0 * np.sin(2 * t), 3.0 * np.sin(t) + 0.5 * np.cos(3 * t)], axis=1)


def bench_ik(frames: int = 240, repeats: int = 3) -> list[dict]:
    """Per solver and limit setting: ms per warm-started frame; returns the rows printed."""
    from cgrender.animation import ik
    from cgrender.animation import quaternion as Q

    targets = ik_targets(frames)
    rows = []
    for limits in (False, "euler", "swing-twist"):
        sk = ik_chain(limits)
        start = sk.rest_pose()
        start[1:7] = Q.from_axis_angle([1.0, 0.0, 0.0], 0.25)       # bent, like a real arm
        for method in ik.METHODS:
            ik.solve_sequence(sk, start, "tip", 7, targets[:3], method=method)   # compile / warm
            per_frame = []
            for _ in range(repeats):
                pose = start
                for tgt in targets:
                    t0 = time.perf_counter()
                    res = ik.solve(sk, pose, "tip", 7, tgt, method=method)
                    per_frame.append(time.perf_counter() - t0)
                    pose = res.pose
            _, reached, errors = ik.solve_sequence(sk, start, "tip", 7, targets, method=method)
            ms = np.array(per_frame) * 1e3
            rows.append(dict(method=method, limits=limits, median_ms=float(np.median(ms)),
                             mean_ms=float(ms.mean()), min_ms=float(ms.min()), max_ms=float(ms.max()),
                             reached=float(reached.mean()), max_error=float(errors.max())))
    print(f"IK: 7-joint chain, {frames} frames of a moving target, warm-started, tolerance 1e-6 x reach")
    print(f"{'solver':8} {'limits':11} {'median ms':>10} {'mean ms':>9} {'min ms':>8} {'max ms':>8} "
          f"{'reached':>8} {'max err':>9}")
    for r in rows:
        print(f"{r['method']:8} {str(r['limits']):11} {r['median_ms']:10.3f} {r['mean_ms']:9.3f} "
              f"{r['min_ms']:8.3f} {r['max_ms']:8.2f} {100 * r['reached']:7.1f}% {r['max_error']:9.2e}")
    # the same sequences without the DLS fallback of CCD and FABRIK (ik's docstring)
    plain = []
    for limits in (False, "euler", "swing-twist"):
        sk = ik_chain(limits)
        start = sk.rest_pose()
        start[1:7] = Q.from_axis_angle([1.0, 0.0, 0.0], 0.25)
        for method in ("ccd", "fabrik"):
            _, reached, _ = ik.solve_sequence(sk, start, "tip", 7, targets, method=method, fallback=False)
            plain.append(f"{method}/{limits}: {100 * reached.mean():.1f}%")
    print("reached without the DLS fallback: " + ", ".join(plain))
    return rows


# --------------------------------------------------------------------------- skinning


def skinning_setup(target_vertices: int = 20000):
    """The walk skeleton and a capsule mesh of about ``target_vertices`` vertices around it."""
    from cgrender.animation import mocap, skinning
    from cgrender.animation.skeleton import Skeleton, stick_figure

    motion = mocap.load(os.path.join(ROOT, "assets", "walk.bvh"))
    sk = Skeleton.from_motion(motion)
    bind = sk.fk(sk.rest_pose())
    segments = 8
    while True:
        fig = stick_figure(sk, bind, 0.8, 1.0, segments=segments)
        if len(fig.vertices) >= target_vertices or segments > 200:
            break
        segments += 2
    idx, w = skinning.automatic_weights_for_skeleton(fig.vertices, sk, bind, k=4)
    return motion, sk, bind, fig, idx, w


def bench_skinning(target_vertices: int = 20000, repeats: int = 3) -> list[dict]:
    from cgrender.animation import skinning

    motion, sk, bind, fig, idx, w = skinning_setup(target_vertices)
    rot = motion.local_rotations()
    rt = motion.root_translation()
    inv_bind = np.linalg.inv(bind)
    rows = []
    for method in skinning.METHODS:
        mats0 = skinning.skinning_matrices(sk.fk(rot[0], rt[0]), bind)
        skinning.skin(fig.vertices, fig.normals, idx, w, mats0, method)          # compile / warm
        kernel, full = [], []
        for _ in range(repeats):
            for f in range(motion.frame_count):
                t0 = time.perf_counter()
                world = sk.fk(rot[f], rt[f])
                mats = world @ inv_bind
                t1 = time.perf_counter()
                skinning.skin(fig.vertices, fig.normals, idx, w, mats, method)
                t2 = time.perf_counter()
                kernel.append(t2 - t1)
                full.append(t2 - t0)
        rows.append(dict(method=method, vertices=len(fig.vertices), joints=len(sk),
                         kernel_ms=1e3 * statistics.median(kernel), kernel_min_ms=1e3 * min(kernel),
                         full_ms=1e3 * statistics.median(full), full_min_ms=1e3 * min(full)))
    print(f"Skinning: {rows[0]['vertices']} vertices, {rows[0]['joints']} joints, 4 weights per vertex, "
          f"{motion.frame_count} frames x {repeats} (median / min ms per frame; on a busy machine "
          f"the min is the better estimate of the cost)")
    print(f"{'method':7} {'skin ms':>15} {'FK+mats+skin ms':>17}")
    for r in rows:
        print(f"{r['method']:7} {r['kernel_ms']:7.3f} /{r['kernel_min_ms']:6.3f} "
              f"{r['full_ms']:8.3f} /{r['full_min_ms']:6.3f}")
    return rows


# --------------------------------------------------------------------------- frames per second


FRAMES_SCENE = """\
render: {{width: {width}, height: {height}, background: [0.5, 0.6, 0.75]}}
animation: {{fps: 30}}
camera: {{position: [3.4, 1.25, -0.45], look_at: [0.3, 0.7, -0.45], fov: 40}}
lights:
  - {{type: ambient, intensity: [0.25, 0.25, 0.25]}}
  - {{type: point, position: [4, 6, 2], intensity: [40, 40, 40]}}
objects:
  - {{name: floor, primitive: plane, size: [10, 10]}}
  - name: body
    material: {{kd: [0.85, 0.6, 0.45], ks: [0.2, 0.2, 0.2]}}
    skin:
      mesh: {mesh}
      method: {method}
      influences: 4
      skeleton: {{motion: {bvh}, scale: 0.056444}}
  - name: bones
    material: {{kd: [0.2, 0.2, 0.25]}}
    skeleton: {{motion: {bvh}, scale: 0.056444, bone_radius: 0.01, joint_radius: 0.016}}
"""


def bench_frames(target_vertices: int = 20000, frames: int = 30, width: int = 640,
                 height: int = 480, method: str = "lbs") -> dict:
    """Frames per second of `cgrender animate` in raster: the 31-joint walk driving a
    ~20k-vertex skinned mesh (plus its stick figure and a floor) at 640x480.

    Per frame: the scene at t (animate parses the file once and evaluates only what moves;
    render_frame given a path still loads it whole), build (FK, skinning, stick figure,
    world mesh), rasterize, and write the PNG; the stage split comes from timing
    render_frame (no write), the loader alone and the template alone.
    """
    import tempfile

    from cgrender import animate as A
    from cgrender import api
    from cgrender.geometry import mesh_io  # noqa: F401  (the OBJ is written by hand below)

    _, _, _, fig, _, _ = skinning_setup(target_vertices)
    with tempfile.TemporaryDirectory() as tmp:
        mesh = os.path.join(tmp, "body.obj")
        with open(mesh, "w") as fh:
            for v in fig.vertices * 0.056444:
                fh.write(f"v {v[0]:.6f} {v[1]:.6f} {v[2]:.6f}\n")
            for f in fig.faces + 1:
                fh.write(f"f {f[0]} {f[1]} {f[2]}\n")
        scene = os.path.join(tmp, "walk.yaml")
        with open(scene, "w") as fh:
            fh.write(FRAMES_SCENE.format(width=width, height=height, mesh=mesh, method=method,
                                         bvh=os.path.join(ROOT, "assets", "walk.bvh")))
        opts = A.AnimateOptions(backend="raster")
        A.render_frame(scene, 0, opts)                                   # compile / warm caches
        t0 = time.perf_counter()
        for k in range(frames):
            api.load_scene(scene, time=k / 30)
        t_load = (time.perf_counter() - t0) / frames
        t_at = float("nan")
        try:                                  # parse once, evaluate per frame (new loader)
            from cgrender.scene.loader import load_template
        except ImportError:
            load_template = None
        if load_template is not None:
            tpl = load_template(scene)
            t0 = time.perf_counter()
            for k in range(frames):
                tpl.at(k / 30 + 1e-3)
            t_at = (time.perf_counter() - t0) / frames
        t0 = time.perf_counter()
        for k in range(frames):
            A.render_frame(scene, k, opts)
        t_render = (time.perf_counter() - t0) / frames
        out = os.path.join(tmp, "f_%03d.png")
        res = A.animate(scene, out, A.FrameRange(0, frames - 1), opts)
        t_all = res.seconds / frames
        # the same run with the file loaded whole for every frame (a caller's render_one
        # gets the path): animate before it parsed the scene once
        res = A.animate(scene, out, A.FrameRange(0, frames - 1), opts,
                        render_one=A.render_frame)
        t_all_reload = res.seconds / frames
        stages = stage_split(scene, frames, "raster")
        trace = stage_split(scene, max(4, frames // 3), "trace", size=(160, 120))
        tri = api.scene_info(api.load_scene(scene))["triangles"]
    row = dict(vertices=len(fig.vertices), triangles=tri, frames=frames, method=method,
               fps=1.0 / t_all, fps_no_write=1.0 / t_render, load_ms=1e3 * t_load,
               template_at_ms=1e3 * t_at,
               frame_ms=1e3 * t_all, fps_reload=1.0 / t_all_reload, stages=stages,
               trace=trace)
    print(f"Frames: 31-joint walk, skinned mesh {row['vertices']} vertices ({method}), scene "
          f"{tri} triangles, {width}x{height} raster, {frames} frames; load average "
          f"{os.getloadavg()[0]:.2f}")
    print(f"  animate (load + build + raster + PNG): {row['fps']:.2f} frames/s "
          f"({row['frame_ms']:.0f} ms/frame)")
    print(f"  animate, reloading the file per frame:  {row['fps_reload']:.2f} frames/s "
          f"(ratio parse-once / reload {row['fps'] / row['fps_reload']:.2f})")
    print(f"  render_frame without writing:          {row['fps_no_write']:.2f} frames/s; "
          f"of which loading the scene {row['load_ms']:.0f} ms/frame")
    print(f"  parsed once, template.at(t) per frame:  {row['template_at_ms']:.1f} ms/frame "
          "(what animate now pays instead of the load)")
    for name, st in (("raster 640x480", stages), ("trace 160x120", trace)):
        print(f"  per frame, {name} (median / min ms): " + ", ".join(
            f"{k} {v[0]:.1f} / {v[1]:.1f}" for k, v in st.items()))
    return row


def stage_split(scene_path, frames: int, backend: str, size=None) -> dict:
    """Median and min ms per frame of each stage of a frame, run one after another:
    load (the scene at t: ``load_template(...).at(t)`` where the loader has it, else
    ``load_scene``), build (scene arrays), the backend's stages (``stats`` of
    render_raster / render_trace: for the tracer ``build`` is the BVH, built, reused
    or refit by accel/refit.py) and the PNG write."""
    import tempfile

    from cgrender import api
    from cgrender.scene.build import build_arrays

    kw = {} if size is None else {"width": size[0], "height": size[1]}
    fps = api.load_scene(scene_path, **kw).animation.fps
    api.render(api.load_scene(scene_path, **kw), backend=backend)          # warm
    try:                            # parse once, evaluate per frame (as animate does)
        from cgrender.scene.loader import load_template
        at = load_template(scene_path, **kw).at
    except ImportError:
        at = lambda t: api.load_scene(scene_path, time=t, **kw)        # noqa: E731
    times: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(frames):
            t0 = time.perf_counter()
            sc = at(k / fps + 1e-3)
            t1 = time.perf_counter()
            arrays = build_arrays(sc)
            t2 = time.perf_counter()
            st: dict = {}
            film = api.render(sc, backend=backend, arrays=arrays, stats=st)
            t3 = time.perf_counter()
            film.save(os.path.join(tmp, "f.png"))
            t4 = time.perf_counter()
            row = {"load": t1 - t0, "build": t2 - t1, "render": t3 - t2, "write": t4 - t3}
            for name in ("vertex", "setup", "bin", "raster", "fragment", "build", "trace"):
                if name in st and isinstance(st[name], float):
                    row[f"{backend}.{name}"] = st[name]
            row["total"] = t4 - t0
            for name, v in row.items():
                times.setdefault(name, []).append(1e3 * v)
    return {k: (statistics.median(v), min(v)) for k, v in times.items()}


# --------------------------------------------------------------------------- main


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["ik", "skinning", "frames"], help="run one part only")
    ap.add_argument("--frames", type=int, default=240, help="IK frames (default 240)")
    ap.add_argument("--vertices", type=int, default=20000, help="skinned mesh size (default 20000)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    if args.only in (None, "ik"):
        bench_ik(args.frames, args.repeats)
    if args.only in (None, "skinning"):
        bench_skinning(args.vertices, args.repeats)
    if args.only in (None, "frames"):
        bench_frames(args.vertices)


if __name__ == "__main__":
    main()
