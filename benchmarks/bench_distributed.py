#!/usr/bin/env python3
"""Scaling of distributed rendering on a Dask LocalCluster vs in-process.

    python benchmarks/bench_distributed.py                        # defaults below
    python benchmarks/bench_distributed.py --width 960 --height 720 --spp 8 --frames 60

Two workloads:

* tiled ``trace``: one frame of scenes/whitted.yaml (default 640x480, 4 spp), split into
  row bands (``--tiles`` per run, default 16) with :func:`cgrender.distributed.render_frame`;
* ``animate``: ``--frames`` (default 60) frames of scenes/wheel.yaml with the rasterizer
  (one task per frame) through :func:`cgrender.distributed.animate`.

Each workload runs in-process (``InProcess``: today's code path, all cores through
Numba's threads) and on LocalClusters of 1 and 2 worker processes of one thread each
(``cores // workers`` Numba threads per task).  Every run is repeated ``--repeats`` times
after one untimed warm-up (worker start, kernel loading from the Numba cache); the best
time is reported.  The per-task overhead is measured with empty tasks (submit, schedule,
run, gather) and, for tiles, as ``(T_1worker - T_inprocess_serial_equivalent) / tasks``.

Model for the estimate at 8, 64 and 512 workers (Amdahl with a per-task cost), each
worker a machine like this one (its cores used by that worker's Numba threads)::

    T(W) = T_in / min(W, n) + o_w * ceil(n / W) + o_sched * n,   S(W) = T_in / T(W)

    T_in     = the in-process time (all the work; the client's serial part, pasting
               tiles or writing frames, is inside o_sched and measured to be small);
    o        = the whole overhead per task with 1 worker: small tasks (one-row tiles,
               single frames) run one at a time on the cluster minus the same run here
               (less sensitive to CPU noise than (T_1 - T_in) / n, printed beside it;
               the table's "overhead/task" column is (T_W - T_in) / n for each W: on
               this machine W workers share the same 2 cores as the in-process run);
    o_sched  = the serial cost per task on the scheduler and client, measured with empty
               tasks (submit, schedule, run, gather), paid for every task whatever W;
    o_w      = o - o_sched, the part paid on the workers, in waves of W tasks (worker-side
               scene cache lookup, result serialisation, one BVH build per tile);
    n        = tasks (tiles or frames).

Per-task breakdown (``--4k`` prints it for every cluster): each worker logs its render
tasks (:func:`cgrender.distributed.task_log`: scene lookup, render set-up with the cached
BVH, tracing kernels, the task's wall and process CPU time, the film's bytes); the bench
adds what lies outside the tasks: per task ``(W * T_frame - sum of task times) / n``
(sending the film, scheduling, the client receiving it, idle workers at the end of the
frame), the client's paste of a tile and a (de)serialisation round trip of one tile.

Scaling pairs (``--pairs N``): the LocalClusters of 1 and of 2 workers are both kept up
and frames alternate between them (1 worker, then 2 workers, N times), so load that
drifts during the run moves both halves of a pair alike; the median ratio of the pairs
and their spread are printed with the load average of each pair, beside the CPU-bound
speed-up (what the 2 workers would reach with a core each and an idle client) from the
process CPU times of the tasks: the sum over the 1 worker's tasks / the larger of the 2
workers' sums (under load the wall times say more about the other processes), and the
ratio of the frames' times on cores of their own, estimated from whole-process CPU
times: ``max(largest worker process CPU, (sum of the worker processes' CPU + the
client's) / W)`` for each cluster (the client's CPU includes the scheduler's).

With n fixed, tasks run out before workers do: beyond W = n the speed-up is flat, so the
estimate also gives n = W tasks of the same total work (the ``--tiles`` a user would pick
for that cluster), where each task is n/W times smaller and ``o`` still applies.  On this
shared 2-core VM other processes compete for the CPU: the numbers are noisy (run it on
a quiet machine and compare runs, not single timings).
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _noop(i):
    return i


def tile_rows(scene, tiles):
    """The --tile-rows of ``tiles`` equal bands; None for tiles == 0: the default bands
    of cgrender.distributed.tile_bands (what ``--workers N`` renders with)."""
    return -(-scene.render.height // tiles) if tiles else None


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def bench_trace(runner, scene, tiles, repeats):
    from cgrender import distributed as D

    rows = tile_rows(scene, tiles)
    D.render_frame(runner, scene, "trace", (), tile_rows=rows)          # warm-up
    return best_of(lambda: D.render_frame(runner, scene, "trace", (), tile_rows=rows), repeats)


def bench_animate(runner, scene_path, frames, size, repeats):
    from cgrender import distributed as D

    out = Path(tempfile.mkdtemp(prefix="cgrender-bench-anim-"))

    def once():
        D.animate(runner, scene_path, str(out / "f_%04d.png"), f"0:{frames - 1}",
                  backend="raster", width=size[0], height=size[1])

    try:
        D.animate(runner, scene_path, str(out / "f_%04d.png"), "0:1", backend="raster",
                  width=size[0], height=size[1])                       # warm-up
        return best_of(once, repeats)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def round_trip_overhead(runner, fn, args_list):
    """Seconds per task of running ``fn(*args)`` one at a time on the cluster minus
    running it here: the full per-task overhead (serialisation both ways, scheduling,
    worker-side scene cache lookup), measured on small tasks so that CPU noise from other
    processes matters less than in the whole-run difference."""
    for args in args_list[:2]:                                       # warm both sides
        fn(*args)
        runner.client.submit(fn, *args, pure=False).result()
    t0 = time.perf_counter()
    for args in args_list:
        fn(*args)
    local = time.perf_counter() - t0
    t0 = time.perf_counter()
    for args in args_list:
        runner.client.submit(fn, *args, pure=False).result()
    remote = time.perf_counter() - t0
    return max(remote - local, 0.0) / len(args_list)


def task_overhead(client, n=200):
    """Seconds per empty task (submit -> result), serial cost on scheduler and client."""
    futs = client.map(_noop, range(20), pure=False)
    client.gather(futs)
    t0 = time.perf_counter()
    futs = client.map(_noop, range(n), pure=False)
    client.gather(futs)
    return (time.perf_counter() - t0) / n


def frame_breakdown(runner, scene, tiles, workers, frames=1):
    """Render ``frames`` tiled frames on ``runner`` and return the per-task breakdown
    (medians over tasks, seconds) from the workers' task logs (see the docstring)."""
    import statistics as st

    from cgrender import distributed as D

    rows = tile_rows(scene, tiles)
    runner.client.run(D.task_log, True)
    w0 = runner.client.run(time.process_time)
    c0 = time.process_time()
    walls = []
    for _ in range(frames):
        t0 = time.perf_counter()
        D.render_frame(runner, scene, "trace", (), tile_rows=rows)
        walls.append(time.perf_counter() - t0)
    client_cpu = (time.process_time() - c0) / frames
    w1 = runner.client.run(time.process_time)
    proc_cpu = {w: (w1[w] - w0[w]) / frames for w in w0}
    logs = runner.client.run(D.task_log, True)
    tasks = [t for log in logs.values() for t in log]
    n = len(tasks) / frames
    busy = {w: sum(t.total for t in log) / frames for w, log in logs.items()}
    busy_cpu = {w: sum(t.cpu for t in log) / frames for w, log in logs.items()}
    wall = st.median(walls)
    return dict(
        wall=wall, walls=walls, n=n, client_cpu=client_cpu,
        scene=st.median(t.scene for t in tasks), setup=st.median(t.setup for t in tasks),
        kernel=st.median(t.kernel for t in tasks), total=st.median(t.total for t in tasks),
        cpu=st.median(t.cpu for t in tasks), mb=st.median(t.nbytes for t in tasks) / 2**20,
        built=sum(t.built for t in tasks), threads=sorted({t.threads for t in tasks}), busy=busy, busy_sum=sum(busy.values()),
        busy_cpu=busy_cpu, proc_cpu=proc_cpu,
        # the frame on ``workers`` cores of its own: no worker process (task threads and
        # Dask's alike) finishes before its CPU time, and the client's (scheduler
        # included) shares the cores with them
        two_core=max(max(proc_cpu.values()), (sum(proc_cpu.values()) + client_cpu) / workers),
        outside=(workers * wall - sum(busy.values())) / n)


def print_breakdown(label, b):
    print(f"  {label}: frame {b['wall']:.3f} s (frames {', '.join(f'{w:.2f}' for w in b['walls'])}"
          f"), {b['n']:.0f} tasks; per task (median): scene lookup {1e3 * b['scene']:.2f} ms, "
          f"set-up {1e3 * b['setup']:.1f} ms, kernels {1e3 * b['kernel']:.0f} ms, task "
          f"{1e3 * b['total']:.0f} ms (process CPU {1e3 * b['cpu']:.0f} ms), film "
          f"{b['mb']:.1f} MiB; outside the tasks {1e3 * b['outside']:.1f} ms per task; "
          f"workers busy {', '.join(f'{v:.2f}' for v in b['busy'].values())} s; client CPU "
          f"{b['client_cpu']:.2f} s per frame; scenes built {b['built']}; Numba threads per "
          f"task {b['threads']}")


def tile_round_trip(scene, tiles):
    """Client-side seconds per tile: Dask's (de)serialisation of a film tile and its paste
    into the frame (the serialisation runs on the worker, the rest on the client)."""
    from distributed.protocol import deserialize, serialize

    from cgrender import api
    from cgrender.film.film import Film

    rows = tile_rows(scene, tiles) or -(-scene.render.height // 16)
    tile = api.render(scene, backend="trace", rows=(0, rows))
    film = Film(scene.render.width, scene.render.height)
    t0 = time.perf_counter()
    for _ in range(5):
        deserialize(*serialize(tile))
    ser = (time.perf_counter() - t0) / 5
    t0 = time.perf_counter()
    for y in range(0, scene.render.height - rows + 1, rows):
        film.paste(tile, y)
    paste = (time.perf_counter() - t0) / len(range(0, scene.render.height - rows + 1, rows))
    return ser, paste


def scaling_pairs(scene, tiles, pairs, threads):
    """Alternate frames between live clusters of 1 and 2 workers (see the docstring)."""
    import statistics as st

    from cgrender import distributed as D

    rows = tile_rows(scene, tiles)
    with D.executor(workers=1, threads=threads) as one, \
            D.executor(workers=2, threads=threads) as two:
        one.client.wait_for_workers(1)
        two.client.wait_for_workers(2)
        for r in (one, two):                                    # warm-up: kernels, scene
            D.render_frame(r, scene, "trace", (), tile_rows=rows)
        ratios, loads, cpu_bound, cores = [], [], [], []
        for _ in range(pairs):
            load = os.getloadavg()[0]
            b1 = frame_breakdown(one, scene, tiles, 1)
            b2 = frame_breakdown(two, scene, tiles, 2)
            ratios.append(b1["wall"] / b2["wall"])
            cpu_bound.append(sum(b1["busy_cpu"].values()) / max(b2["busy_cpu"].values()))
            cores.append(b1["two_core"] / b2["two_core"])
            loads.append((load, os.getloadavg()[0]))
            print(f"  pair: 1 worker {b1['wall']:.2f} s, 2 workers {b2['wall']:.2f} s -> "
                  f"x{ratios[-1]:.2f} (CPU-bound x{cpu_bound[-1]:.2f}, on cores of their own "
                  f"x{cores[-1]:.2f}; {b1['n']:.0f} / "
                  f"{b2['n']:.0f} tasks of {1e3 * b1['total']:.0f} / {1e3 * b2['total']:.0f} ms, "
                  f"outside them {1e3 * b1['outside']:.1f} / {1e3 * b2['outside']:.1f} ms per "
                  f"task; workers busy {b1['busy_sum']:.2f} / "
                  f"{', '.join(f'{v:.2f}' for v in b2['busy'].values())} s; client CPU "
                  f"{b1['client_cpu']:.2f} / {b2['client_cpu']:.2f} s); load "
                  f"{load:.2f} -> {loads[-1][1]:.2f}")
    print(f"2 workers against 1 worker, {pairs} interleaved pairs: median x{st.median(ratios):.2f} "
          f"(min {min(ratios):.2f}, max {max(ratios):.2f}); CPU-bound median "
          f"x{st.median(cpu_bound):.2f}; on cores of their own (process CPU times, client "
          f"included) median x{st.median(cores):.2f}; load average "
          f"{min(l[0] for l in loads):.2f}.."
          f"{max(l[1] for l in loads):.2f}")


def model(t_in, o_w, o_sched, n, workers):
    """S(W) of the docstring's model."""
    t = t_in / min(workers, n) + o_w * math.ceil(n / workers) + o_sched * n
    return t_in / t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--tiles", type=int, default=16,
                    help="equal row bands per frame; 0: the default bands of "
                         "distributed.tile_bands (shrinking, about 2 log2(rows) per worker)")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--frame-size", type=int, nargs=2, default=(160, 120))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--skip-animate", action="store_true")
    ap.add_argument("--threads-per-worker", type=int, default=None,
                    help="Numba threads of each worker's tasks (default cores // workers; "
                         "1 compares W workers of one core each, the scaling of a cluster "
                         "of equal machines)")
    ap.add_argument("--4k", dest="uhd", action="store_true",
                    help="the trace at 3840x2160, 1 spp (the Dask target: >= 1.8x at 2 workers)")
    ap.add_argument("--pairs", type=int, default=0,
                    help="only the scaling pairs: N frames alternating between live "
                         "clusters of 1 and 2 workers (see the docstring)")
    args = ap.parse_args(argv)

    import distributed  # noqa: F401  (fail early without the dask extra)

    import cgrender
    from cgrender import api
    from cgrender import distributed as D

    if args.uhd:
        args.width, args.height, args.spp = 3840, 2160, 1
    os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    scene = cgrender.load_scene(ROOT / "scenes" / "whitted.yaml", width=args.width,
                                height=args.height, spp=args.spp)
    wheel = ROOT / "scenes" / "wheel.yaml"
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} "
          "(other processes share the CPU: noisy); Numba threads per worker: "
          f"{args.threads_per_worker or 'cores // workers'}")
    print(f"tiled trace: whitted.yaml {args.width}x{args.height}, {args.spp} spp, "
          f"{args.tiles} tiles;  animate: wheel.yaml {args.frames} frames "
          f"{args.frame_size[0]}x{args.frame_size[1]} raster")

    if args.pairs:
        api.render(scene, backend="trace", rows=(0, 16))                # compile here
        scaling_pairs(scene, args.tiles, args.pairs, args.threads_per_worker)
        return
    results = {}
    api.render(scene, backend="trace")                                  # JIT warm-up
    ser, paste = tile_round_trip(scene, args.tiles)
    print(f"per tile on the client: (de)serialise {1e3 * ser:.1f} ms, paste {1e3 * paste:.1f} ms")
    if args.threads_per_worker:
        import numba

        n0 = numba.get_num_threads()
        numba.set_num_threads(args.threads_per_worker)
        results[("trace", "in1")] = bench_trace(D.InProcess(), scene, args.tiles, args.repeats)
        numba.set_num_threads(n0)
        print(f"  in-process tiles on {args.threads_per_worker} Numba thread(s): best "
              f"{results[('trace', 'in1')][0]:.3f} s, median {results[('trace', 'in1')][1]:.3f} s")
    t_whole = best_of(lambda: api.render(scene, backend="trace"), args.repeats)[0]
    results[("trace", 0)] = bench_trace(D.InProcess(), scene, args.tiles, args.repeats)
    if not args.skip_animate:
        results[("animate", 0)] = bench_animate(D.InProcess(), wheel, args.frames,
                                                args.frame_size, args.repeats)
    overhead = {}
    for w in args.workers:
        t0 = time.perf_counter()
        with D.executor(workers=w, threads=args.threads_per_worker) as runner:
            runner.client.wait_for_workers(w)
            start = time.perf_counter() - t0
            overhead[w] = task_overhead(runner.client)
            results[("trace", w)] = bench_trace(runner, scene, args.tiles, args.repeats)
            print_breakdown(f"{w} worker(s)", frame_breakdown(runner, scene, args.tiles, w))
            builds = runner.client.run(D.worker_counts)
            print(f"  {w} worker(s) after {args.repeats + 1} tiled frames of "
                  f"{args.tiles} tiles: " + "; ".join(
                      f"scenes built {c['scenes']}, BVH built {c['accel_build']} / reused "
                      f"{c['accel_hit']}" for c in builds.values()))
            src = D.scene_source(scene)
            rows = tile_rows(scene, args.tiles) or 16
            small = [(src, "trace", (), (y, y + 1)) for y in range(0, rows * 20, rows)
                     if y + 1 <= scene.render.height][:20]
            overhead[("trace", w)] = round_trip_overhead(runner, D.render_task, small)
            if not args.skip_animate:
                from cgrender import animate as anim
                opts = anim.AnimateOptions(backend="raster", overrides={
                    "width": args.frame_size[0], "height": args.frame_size[1]})
                fps = cgrender.load_scene(wheel).animation.fps
                frames = [(wheel, k, opts, None, fps) for k in range(10)]
                overhead[("animate", w)] = round_trip_overhead(
                    runner, D._animate_frame_task, frames)
            if not args.skip_animate:
                results[("animate", w)] = bench_animate(runner, wheel, args.frames,
                                                        args.frame_size, args.repeats)
        print(f"  LocalCluster({w} workers) start {start:.2f} s, empty task "
              f"{1e3 * overhead[w]:.2f} ms")

    print(f"\nwhole-frame trace in-process (no tiles): {t_whole:.3f} s")
    print(f"{'workload':<10} {'workers':>8} {'best s':>8} {'median s':>9} {'speed-up':>9} "
          f"{'vs 1 worker':>12} {'overhead/task ms':>17}")
    for kind, n in (("trace", args.tiles), ("animate", args.frames)):
        if (kind, 0) not in results:
            continue
        t_in = results[(kind, 0)][0]
        for w in [0] + args.workers:
            best, med = results[(kind, w)]
            label = "in-proc" if w == 0 else str(w)
            ovh = "" if w == 0 else f"{1e3 * (best - t_in) / n:17.2f}"
            one = results.get((kind, 1))
            vs1 = f"{one[0] / best:12.2f}" if one is not None and w else " " * 12
            print(f"{kind:<10} {label:>8} {best:8.3f} {med:9.3f} {t_in / best:9.2f} {vs1} {ovh}")

    print("\nestimate, T(W) = T_in/min(W, n) + o_w*ceil(n/W) + o_sched*n (see the docstring):")
    o_sched = overhead[max(args.workers)]
    for kind, n in (("trace", args.tiles), ("animate", args.frames)):
        if (kind, 0) not in results or (kind, 1) not in results:
            continue
        t_in = results[(kind, 0)][0]
        # with 1 worker process the work is the same as in-process but with one
        # Numba thread per core // 1 = all cores: the difference is the task overhead
        whole = max((results[(kind, 1)][0] - t_in) / n, 0.0)
        o_task = overhead[(kind, 1)]
        o_w = max(o_task - o_sched, 0.0)
        print(f"  {kind}: T_in {t_in:.3f} s, n {n}, o {1e3 * o_task:.2f} ms/task from "
              f"one-at-a-time small tasks (o_w {1e3 * o_w:.2f}, o_sched {1e3 * o_sched:.2f}); "
              f"(T_1 - T_in)/n = {1e3 * whole:.2f} ms")
        for w in (8, 64, 512):
            fixed = model(t_in, o_w, o_sched, n, w)
            # n = W tasks of the same total work
            scaled = model(t_in, o_w, o_sched, max(n, w), w)
            print(f"    W={w:<4} speed-up {fixed:7.2f} with n={n} tasks; "
                  f"{scaled:7.2f} with n={max(n, w)} tasks")
    print("  (speed-ups are relative to the in-process run on this machine's "
          f"{os.cpu_count()} cores: W workers with the same cores each)")


if __name__ == "__main__":
    main()
