"""Distributed rendering: tiles assembled bit-identically, suites and frames on a Dask
LocalCluster (2 worker processes on 127.0.0.1), a worker killed mid-run."""
from __future__ import annotations

import dataclasses
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from texture_helpers import TEXTURED_SPHERE

import cgrender
from cgrender import api
from cgrender import distributed as D
from cgrender.cli import main
from cgrender.film import image_io
from cgrender.film.film import Film

SCENE = """
render: {width: 48, height: 40, background: [0.2, 0.3, 0.5], spp: 4, seed: 11}
camera: {position: [0, 1, 4], look_at: [0, 0.4, 0], fov: 45}
lights:
  - {type: ambient, intensity: [0.1, 0.1, 0.1]}
  - {type: point, position: [-2, 4, 3], intensity: [30, 30, 30]}
materials:
  floor: {ka: [0.5, 0.5, 0.5], kd: [0.5, 0.5, 0.5], ks: [0, 0, 0], shininess: 1}
  mirror: {ka: [0, 0, 0], kd: [0.1, 0.1, 0.1], ks: [0.8, 0.8, 0.8], shininess: 100,
           reflectance: [0.8, 0.8, 0.8]}
  red: {ka: [0.7, 0.1, 0.1], kd: [0.7, 0.1, 0.1], ks: [0.3, 0.3, 0.3], shininess: 40}
objects:
  - {primitive: plane, size: [6, 6], material: floor}
  - {primitive: sphere, radius: 0.5, center: [-0.6, 0.5, 0], material: mirror}
  - {primitive: sphere, radius: 0.4, center: [0.6, 0.4, 0.4], material: red, segments: 24}
"""
AOVS = ("depth", "normal", "albedo")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("dist") / "scene.yaml"
    p.write_text(SCENE)
    return p


@pytest.fixture(scope="module")
def whole(scene_file):
    """The in-process whole-frame render every distributed result must equal."""
    return api.render(cgrender.load_scene(scene_file), backend="trace", aovs=AOVS)


def assert_same_film(a: Film, b: Film):
    assert a.rgb.shape == b.rgb.shape
    assert np.array_equal(a.rgb, b.rgb)
    assert set(a.aovs) == set(b.aovs)
    for k in a.aovs:
        assert np.array_equal(a.aovs[k], b.aovs[k]), k      # inf == inf for background Z


# ---------------------------------------------------------------- no cluster needed

def test_tile_bands_cover_the_image_in_row_batches():
    # rounds of 2 bands of ceil(rows left / 4) rows, rounded up to 16: 480 rows
    # -> 120 -> 128, then 224 left -> 56 -> 64, 96 -> 24 -> 32, 32 -> 8 -> 16
    bands = D.tile_bands(480, None, 2)
    assert [b - a for a, b in bands] == [128, 128, 64, 64, 32, 32, 16, 16]
    assert bands[0][0] == 0 and all(b[1] == c[0] for b, c in zip(bands, bands[1:]))
    assert bands[-1][1] == 480
    assert D.tile_bands(100, None, 2) == [(0, 32), (32, 64), (64, 80), (80, 96), (96, 100)]
    for h, w in ((2160, 1), (2160, 2), (2160, 8), (1, 3), (17, 2)):
        bands = D.tile_bands(h, None, w)
        assert [y for b in bands for y in range(*b)] == list(range(h))   # each row once
        assert all(y0 % 16 == 0 for y0, _ in bands)        # whole row batches
        sizes = [b - a for a, b in bands]
        assert sizes == sorted(sizes, reverse=True)          # shrinking
    assert D.tile_bands(10, 3, 8) == [(0, 3), (3, 6), (6, 9), (9, 10)]
    with pytest.raises(D.DistributedError):
        D.tile_bands(10, 0, 1)


def test_tiles_assembled_in_the_film_are_bit_identical(scene_file, whole):
    sc = cgrender.load_scene(scene_file)
    with D.executor() as runner:                           # in-process: no dask involved
        assert isinstance(runner, D.InProcess)
        film = D.render_frame(runner, sc, "trace", AOVS, tile_rows=7)
    assert_same_film(film, whole)
    # the whole frame is not trivially uniform: both spheres and the floor show
    assert np.unique(film.rgb.reshape(-1, 3), axis=0).shape[0] > 200
    assert np.isinf(film.aovs["Z"]).any() and np.isfinite(film.aovs["Z"]).any()


def test_a_sink_takes_each_result_as_it_arrives_and_the_list_keeps_none():
    got = []
    out = D.InProcess().map(lambda a, b: a * b, [(1, 2), (3, 4), (5, 6)],
                            sink=lambda i, r: got.append((i, r)))
    assert got == [(0, 2), (1, 12), (2, 30)] and out == [None, None, None]
    assert D.InProcess().map(lambda a: -a, [(1,), (2,)]) == [-1, -2]      # no sink: kept


def test_paste_rejects_a_tile_that_does_not_fit():
    f = Film(4, 4, ("depth",))
    with pytest.raises(ValueError):
        f.paste(Film(4, 2, ("depth",)), 3)
    with pytest.raises(ValueError):
        f.paste(Film(4, 2), 0)                              # lacks the depth AOV


def test_without_dask_workers_is_a_clear_user_error(scene_file, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "distributed", None)   # import distributed fails
    with pytest.raises(D.DistributedError, match=r"pip install 'cgrender\[dask\]'"):
        with D.executor(workers=2):
            pass
    r = run("trace", scene_file, "-o", tmp_path / "x.png", "--workers", "2", "-q")
    assert r.exit_code == 2 and "need Dask" in r.output
    assert not (tmp_path / "x.png").exists()


# ---------------------------------------------------------------- on a LocalCluster

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    """2 worker processes of one thread, loopback only (the settings of --workers 2)."""
    c = distributed.LocalCluster(**D.local_cluster_kwargs(2))
    client = distributed.Client(c, set_as_default=False)
    client.wait_for_workers(2)
    yield c, client
    client.close()
    c.close()


@pytest.mark.parametrize("ship", D.SHIP_MODES)
def test_tiles_on_two_workers_equal_the_in_process_render(cluster, scene_file, whole, ship):
    _, client = cluster
    assert all(addr.startswith("tcp://127.0.0.1:") for addr in client.nthreads())
    seen = []
    film = D.render_frame(D.DaskRunner(client), cgrender.load_scene(scene_file), "trace",
                          AOVS, ship=ship, tile_rows=8,
                          progress=lambda done, total: seen.append((done, total)))
    assert_same_film(film, whole)
    assert seen == [(k, 5) for k in range(1, 6)]           # progress over completed tiles


def test_tiles_are_written_into_the_shared_frame_and_nothing_is_left_behind(cluster,
                                                                           scene_file, whole):
    """Workers on this machine write their bands into the client's frame file (every
    task logs shared=True), the film is right, and the file is gone afterwards."""
    _, client = cluster
    client.run(D.task_log, True)
    before = set(os.listdir(D.SHARED_DIR))
    film = D.render_frame(D.DaskRunner(client), cgrender.load_scene(scene_file), "trace",
                          AOVS, tile_rows=8)
    assert_same_film(film, whole)
    tasks = [t for log in client.run(D.task_log, True).values() for t in log]
    assert len(tasks) == 5 and all(t.shared for t in tasks)
    assert set(os.listdir(D.SHARED_DIR)) == before


def test_a_frame_target_writes_rows_of_each_buffer_or_says_it_cannot():
    shared = D.SharedFrame.create(6, 5, ("depth", "normal"))
    try:
        tile = Film(6, 2, ("depth", "normal"))
        tile.rgb[...] = np.arange(36, dtype=np.float32).reshape(2, 6, 3)
        tile.aovs["Z"][...] = 7.0
        tile.aovs["N"][...] = -1.0
        assert shared.target.write(tile, 3)
        film = shared.film
        assert np.array_equal(film.rgb[3:5], tile.rgb) and not film.rgb[:3].any()
        assert (film.aovs["Z"][3:5] == 7.0).all() and not film.aovs["Z"][:3].any()
        assert (film.aovs["N"][3:5] == -1.0).all() and not film.aovs["N"][:3].any()
    finally:
        shared.unlink()
    assert not os.path.exists(shared.path)
    assert film.rgb[4, 5, 2] == 35.0                        # the mapping outlives the file
    assert not shared.target.write(tile, 0)                 # another machine: no file


def test_a_worker_that_cannot_reach_the_frame_file_sends_its_film(cluster, scene_file,
                                                                  whole, monkeypatch):
    """As a worker on another machine does: its bands travel back and are pasted."""
    _, client = cluster
    real = D.SharedFrame.create

    def elsewhere(*args):
        shared = real(*args)
        return D.SharedFrame(shared.path, shared.film, dataclasses.replace(
            shared.target, path=shared.path + "-not-here"))

    monkeypatch.setattr(D.SharedFrame, "create", staticmethod(elsewhere))
    client.run(D.task_log, True)
    film = D.render_frame(D.DaskRunner(client), cgrender.load_scene(scene_file), "trace",
                          AOVS, tile_rows=16)
    assert_same_film(film, whole)
    tasks = [t for log in client.run(D.task_log, True).values() for t in log]
    assert len(tasks) == 3 and not any(t.shared for t in tasks)


@pytest.mark.parametrize("ship", D.SHIP_MODES)
def test_a_worker_builds_the_scene_and_its_bvh_once_for_all_its_tiles(cluster, tmp_path,
                                                                      ship):
    _, client = cluster
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE.replace("seed: 11", "seed: 12"))   # a scene no worker has seen
    before = client.run(D.worker_counts)
    D.render_frame(D.DaskRunner(client), cgrender.load_scene(path), "trace", (), ship=ship,
                   tile_rows=4)                             # 10 tiles
    after = client.run(D.worker_counts)
    tasks = 0
    for w, c in after.items():
        d = {k: v - before[w][k] for k, v in c.items()}
        assert d["scenes"] <= (1 if ship == "path" else 0)
        assert d["accel_build"] + d["accel_refit"] <= 1
        tasks += d["accel_build"] + d["accel_refit"] + d["accel_hit"]
    assert tasks == 10                                      # one structure per tile asked for


def test_the_task_log_times_each_tile_and_marks_the_one_build(cluster, tmp_path):
    """Each worker logs its render tasks (benchmarks/bench_distributed.py prints the
    breakdown): one entry per tile with its rows, the film's bytes, the Numba threads of
    the task (cores // 2 = 1 here), and the scene loaded and built by the first tile of
    each worker only; the parts fit inside the task's time."""
    _, client = cluster
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE.replace("seed: 11", "seed: 13"))   # a scene no worker has seen
    client.run(D.task_log, True)
    D.render_frame(D.DaskRunner(client), cgrender.load_scene(path), "trace", ("depth",),
                   tile_rows=8)                             # 5 tiles of 48 x 8 (the last 8)
    logs = client.run(D.task_log, True)
    tasks = [t for log in logs.values() for t in log]
    assert sorted(t.rows for t in tasks) == [(y, y + 8) for y in range(0, 40, 8)]
    for log in logs.values():
        assert not log or [t.built for t in log] == [True] + [False] * (len(log) - 1)
    for t in tasks:
        assert t.nbytes == 48 * 8 * (3 + 1) * 4                # rgb + depth, float32
        assert t.threads == max(1, (os.cpu_count() or 1) // 2)
        assert 0.0 < t.kernel and t.scene + t.wait + t.setup + t.kernel <= t.total
    assert client.run(D.task_log) == {w: [] for w in logs}    # cleared


def test_the_path_key_covers_the_files_the_scene_reads(tmp_path):
    (tmp_path / "t.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE + f"  - {{mesh: {tmp_path / 't.obj'}, material: red}}\n")
    scene = cgrender.load_scene(path)
    k1 = D.scene_source(scene).key
    st = os.stat(tmp_path / "t.obj")
    (tmp_path / "t.obj").write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    os.utime(tmp_path / "t.obj", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert D.scene_source(scene).key != k1                  # an edited mesh: built again


def test_cli_trace_and_regress_with_scheduler_address(cluster, scene_file, tmp_path):
    c, _ = cluster
    local = tmp_path / "local.png"
    remote = tmp_path / "remote.png"
    assert run("trace", scene_file, "-o", local, "-q").exit_code == 0
    r = run("trace", scene_file, "-o", remote, "--scheduler", c.scheduler_address,
            "--tile-rows", "16", "-q")
    assert r.exit_code == 0, r.output
    assert local.read_bytes() == remote.read_bytes()
    # a suite of 3 scenes, one task per scene on the 2 workers, against references
    # made in this process
    suite = tmp_path / "suite.yaml"
    suite.write_text(f"defaults: {{backend: trace, tolerance: {{max_abs: 0}}}}\nscenes:\n"
                     f"  - {{scene: {scene_file}, name: a}}\n"
                     f"  - {{scene: {scene_file}, name: b, options: {{seed: 5}}}}\n"
                     f"  - {{scene: {scene_file}, name: c, backend: raster}}\n")
    assert run("regress", suite, "--update", "-q").exit_code == 0
    r = run("regress", suite, "--scheduler", c.scheduler_address, "--ship", "data", "-q")
    assert r.exit_code == 0, r.output
    assert r.output.count("PSNR inf dB") == 3
    # seeds matter: b differs from a
    a = image_io.read_image(tmp_path / "refs" / "a.png").rgb
    b = image_io.read_image(tmp_path / "refs" / "b.png").rgb
    assert not np.array_equal(a, b)
    r = run("trace", scene_file, "--scheduler", "tcp://127.0.0.1:1", "-q",
            "-o", tmp_path / "never.png")
    assert r.exit_code == 2 and "cannot reach the Dask scheduler" in r.output


def test_cli_workers_starts_a_local_cluster(scene_file, tmp_path):
    local = tmp_path / "local.png"
    dist = tmp_path / "dist.png"
    assert run("trace", scene_file, "-o", local, "-q").exit_code == 0
    r = run("trace", scene_file, "-o", dist, "--workers", "2", "-q")
    assert r.exit_code == 0, r.output
    assert local.read_bytes() == dist.read_bytes()


def test_a_killed_worker_has_its_tiles_rerun(cluster, scene_file, whole):
    _, client = cluster
    killed = []

    def kill_a_busy_worker(done, total):
        if killed:
            return
        # one snapshot: asking the scheduler twice races with the tiles it hands out
        processing = client.processing()
        busy = [w for w, keys in processing.items() if keys]
        if not busy:
            return
        pid = client.run(D.worker_pid, workers=[busy[0]])[busy[0]]
        killed.append((busy[0], processing[busy[0]]))
        os.kill(pid, signal.SIGKILL)

    sc = cgrender.load_scene(scene_file, spp=64)       # tiles slow enough to be caught
    film = D.render_frame(D.DaskRunner(client), sc, "trace", AOVS, tile_rows=4,
                          progress=kill_a_busy_worker)
    assert killed and killed[0][1], "no worker was busy when the first tile finished"
    expected = api.render(sc, backend="trace", aovs=AOVS)
    assert_same_film(film, expected)
    client.wait_for_workers(2, timeout=60)                  # the nanny restarted it


def test_animate_frames_on_the_cluster_equal_in_process(cluster, tmp_path):
    c, _ = cluster
    scene = Path(__file__).resolve().parent.parent / "scenes" / "wheel.yaml"
    common = ["--frames", "0:3", "--width", "32", "--height", "24", "-q"]
    assert run("animate", scene, "-o", tmp_path / "a_%02d.png", *common).exit_code == 0
    r = run("animate", scene, "-o", tmp_path / "b_%02d.png", "--scheduler",
            c.scheduler_address, *common)
    assert r.exit_code == 0, r.output
    frames = [(tmp_path / f"a_{k:02d}.png", tmp_path / f"b_{k:02d}.png") for k in range(4)]
    assert all(a.read_bytes() == b.read_bytes() for a, b in frames)
    assert frames[0][0].read_bytes() != frames[3][0].read_bytes()     # the wheel turns




def test_shipped_arrays_carry_the_texels_once(tmp_path):
    """Textures.texels is a view of Textures.levels: a scene shipped as data leaves the
    view out (it would pickle as a second copy) and the worker's arrays make it again."""
    import pickle

    from cgrender.film.image_io import write_png

    png = tmp_path / "t.png"
    rng = np.random.default_rng(1)
    write_png(png, rng.uniform(0, 1, (64, 64, 3)))
    path = tmp_path / "scene.yaml"
    path.write_text(TEXTURED_SPHERE.format(png=png))
    scene = cgrender.load_scene(path)
    src = D.scene_source(scene, ship="data")
    tex = src.arrays.textures
    assert tex.texels is None and tex.levels.nbytes > 64 * 64 * 3 * 4   # the mip chain
    assert len(pickle.dumps(src.arrays.textures)) < 1.2 * tex.levels.nbytes
    shipped = pickle.loads(pickle.dumps(src))
    _, arrays = D._built(shipped)
    from cgrender.scene.build import build_arrays

    full = build_arrays(scene).textures
    assert np.array_equal(arrays.textures.texels, full.texels)
    assert np.shares_memory(arrays.textures.texels, arrays.textures.levels)
    assert np.array_equal(api.render(scene, backend="trace", arrays=arrays).rgb,
                          api.render(scene, backend="trace").rgb)
