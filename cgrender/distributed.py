"""Rendering spread over a Dask cluster (the one importer of dask / distributed).

Without ``workers`` or ``scheduler`` nothing here starts a cluster: :func:`executor`
yields an :class:`InProcess` runner and every task runs in this process, in order.

Tasks
-----
* ``trace``: one frame is cut into bands of whole rows (tiles); each worker renders its
  bands with :func:`cgrender.api.render` (``rows=``) and the client pastes them into one
  :class:`~cgrender.film.film.Film`.  Every pixel's samples are seeded by ``(seed, x, y)``
  and rows are traced independently, so the assembled film is bit-identical to a
  whole-frame render in one process.
  Where a worker runs on the client's machine (always for ``workers=N``), it does not
  send its tile back: the client keeps the frame in a file under :data:`SHARED_DIR`
  (``/dev/shm``, memory) that it maps, and the worker writes the tile's rows into that
  file (``os.pwrite``, one copy) and returns a :class:`TileWritten` receipt of a few
  bytes.  No film is pickled, sent, received or pasted: at 4K that was about 0.5 s of
  client CPU per frame, taken from the workers on this 2-core machine.  A worker that
  cannot open the file (another machine) returns its film, which the client pastes into
  the same frame.  The file is unlinked when the frame is done (the client's mapping, the
  returned film's buffers, stays valid); a client that dies mid-frame leaves a file
  ``cgrender-frame-*`` there.  Bands are sized by :func:`tile_bands`: large first,
  smaller towards the end of the frame, so that the workers finish together.
* ``raster``: the frame is one task (the rasterizer works on the whole frame).
* ``regress``: one task per scene of the suite (:mod:`cgrender.regress`).

How the scene reaches a worker (``ship``)
-----------------------------------------
* ``"path"`` (default): the task carries the scene file's absolute path and the
  command-line overrides; the worker loads and builds the scene itself, so the scene
  file and its meshes must be at the same path on every worker (a shared filesystem —
  always true for the local cluster).  Task messages stay a few hundred bytes.
* ``"data"``: the client builds the scene arrays once and scatters them (with the scene
  IR) to every worker; no files are needed on the workers.  The texels travel once:
  Textures.texels, a view of Textures.levels, is left out and made again on the worker.
  The payload is limited to
  :data:`SHIP_LIMIT_BYTES` (512 MiB); beyond that ship by path.

Either way a worker keeps the last :data:`_CACHE_SIZE` built scenes, so all tiles of a
frame that land on one worker load and build the scene once; the key of a scene shipped
by path covers the scene file and the files its objects read (path, size, mtime), so an
edited mesh is rebuilt.  The tracer's acceleration structure is kept per process too
(:func:`cgrender.accel.refit.cached_accel`, keyed by the mesh's content), so a worker
builds the BVH once for all its tiles of a frame; :func:`worker_counts` reports the
builds.

Workers
-------
``workers=N`` starts ``distributed.LocalCluster`` on 127.0.0.1 with N worker processes of
one thread each (one task at a time per process); each task runs its kernels on
``cores // N`` Numba threads (``numba.set_num_threads`` from the worker's
``CGRENDER_NUMBA_THREADS``, not ``NUMBA_NUM_THREADS``: Numba refuses a change of that
variable once its thread pool is up, and the worker environment is applied too late), so
the workers' ``prange`` threads do not oversubscribe the CPU.  Worker processes inherit
``NUMBA_CACHE_DIR``, so each compiles (or loads from the cache) the kernels once and
reuses them for every task.  Results do not depend on the thread count.
Workers of an existing cluster (``scheduler="tcp://host:port"``) may run several tasks in
threads: a per-process lock runs one render at a time, because the kernels already use
every core and Numba's workqueue threading layer is not thread-safe.

A worker that dies loses its running tasks and stored results; the scheduler reruns them
on the others (up to ``distributed.scheduler.allowed-failures`` times per task, 3 by
default), so the result is still complete and, by the determinism above, identical.
"""
from __future__ import annotations

import dataclasses
import logging
import mmap
import os
import threading
import time
import uuid
from collections import OrderedDict, deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import CgrenderError

SHIP_MODES = ("path", "data")
#: where the client keeps a tiled frame that workers on its machine write into (Linux:
#: tmpfs, memory); without it tiles travel back to the client as films
SHARED_DIR = "/dev/shm"
SHIP_LIMIT_BYTES = 512 * 2**20
_CACHE_SIZE = 2
_RENDER_LOCK = threading.Lock()
_SCENES: OrderedDict = OrderedDict()     # worker-side cache: key -> (scene IR, arrays)
_CACHE_LOCK = threading.Lock()
_BUILDS = [0]                            # scenes this process has loaded and built
_LOG_SIZE = 4096
_TASK_LOG: deque = deque(maxlen=_LOG_SIZE)  # TaskTimes of this process's render tasks


class DistributedError(CgrenderError):
    """Dask is missing, a scheduler cannot be reached, or a distributed option is wrong."""


# ---------------------------------------------------------------- scene sources

@dataclass(frozen=True)
class SceneSource:
    """What a task needs to get a built scene on a worker (see the module docstring).

    ``path`` mode: ``path``, ``overrides`` (keyword arguments of load_scene) and
    ``render``, the client's render settings, which replace those the worker loads (so
    the worker renders exactly what the client validated, command-line overrides
    included); ``data`` mode: ``scene`` (the IR) and ``arrays`` (its SceneArrays), built
    once.  ``key`` names the scene in the workers' caches.
    """

    key: str
    path: str | None = None
    overrides: dict = field(default_factory=dict)
    render: object = None
    scene: object = None
    arrays: object = None


def _nbytes(x) -> int:
    if isinstance(x, np.ndarray):
        return x.nbytes
    if isinstance(x, tuple):
        return sum(_nbytes(e) for e in x)
    return 0


def _file_stamp(path) -> str:
    st = os.stat(path)
    return f"{path}:{st.st_mtime_ns}:{st.st_size}"


def _scene_files(scene) -> list[str]:
    """The files the scene's objects read (meshes, patches, motions), which the cache key
    of a scene shipped by path must also cover: editing a mesh rebuilds on the workers."""
    files = []
    for obj in scene.objects:
        for attr in ("path", "motion"):
            v = getattr(obj, attr, None)
            if isinstance(v, (str, os.PathLike)) and os.path.isfile(v):
                files.append(os.path.abspath(v))
    return sorted(set(files))


def scene_source(scene, overrides: dict | None = None, ship: str = "path") -> SceneSource:
    """A source for ``scene`` (an already loaded and validated IR): by path, or with its
    arrays built here.  ``overrides`` are the load_scene keywords the worker repeats."""
    if ship not in SHIP_MODES:
        raise DistributedError(f"unknown ship mode {ship!r}; choose from {', '.join(SHIP_MODES)}")
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None and k != "output"}
    path = str(Path(scene.path).resolve())
    if ship == "path":
        key = (f"{_file_stamp(path)}:{sorted(overrides.items())!r}:{scene.render!r}:"
               + ";".join(_file_stamp(f) for f in _scene_files(scene)))
        return SceneSource(key=key, path=path, overrides=overrides, render=scene.render)
    from .scene.build import build_arrays

    arrays = build_arrays(scene)
    size = _nbytes(tuple(_untie(arrays)))
    if size > SHIP_LIMIT_BYTES:
        raise DistributedError(
            f"the scene's arrays are {size / 2**20:.0f} MiB, over the {SHIP_LIMIT_BYTES // 2**20} "
            "MiB limit for shipping scene data; ship by path (a shared filesystem) instead")
    return SceneSource(key="data:" + uuid.uuid4().hex, scene=scene, arrays=_untie(arrays))


def _untie(arrays):
    """``arrays`` to ship: Textures.texels, when it is a view of Textures.levels
    (scene.arrays.table_texels), is left out (None), since pickling the view would send
    every texel twice (a view pickles as a copy of its data); :func:`_tie` makes the
    view again on the worker."""
    tex = arrays.textures
    if (tex is not None and tex.levels is not None and tex.texels.size > 0
            and np.shares_memory(tex.texels, tex.levels)):
        return arrays._replace(textures=tex._replace(texels=None))
    return arrays


def _tie(arrays):
    """The inverse of :func:`_untie`."""
    tex = arrays.textures
    if tex is not None and tex.texels is None:
        from .scene.arrays import table_texels

        return arrays._replace(textures=tex._replace(
            texels=table_texels(tex.levels, len(tex.params))))
    return arrays


def _built(source: SceneSource):
    """(scene IR, arrays) for ``source``, from this process's cache when possible."""
    with _CACHE_LOCK:
        if source.key in _SCENES:
            _SCENES.move_to_end(source.key)
            return _SCENES[source.key]
    if source.path is None:
        built = (source.scene, _tie(source.arrays))
    else:
        from .scene.build import build_arrays
        from .scene.loader import load_scene

        scene = dataclasses.replace(load_scene(source.path, **source.overrides),
                                    render=source.render)
        built = (scene, build_arrays(scene))
        _BUILDS[0] += 1
    with _CACHE_LOCK:
        _SCENES[source.key] = built
        while len(_SCENES) > _CACHE_SIZE:
            _SCENES.popitem(last=False)
    return built


# ---------------------------------------------------------------- task functions (run on workers)

def _task_threads() -> int:
    """Limit this task's Numba threads to the worker's share of the cores (the setting is
    per thread: it holds for the task's thread) -> the task's Numba threads."""
    import numba

    n = os.environ.get("CGRENDER_NUMBA_THREADS")
    if n:
        numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))
    return numba.get_num_threads()


def render_task(source: SceneSource, backend: str, aovs=(), rows=None, target=None):
    """Render ``source`` (or the band ``rows`` of it) and return the Film, or, given a
    ``target`` (:class:`FrameTarget`) this process can open, write the band into it and
    return a :class:`TileWritten`; the task's times go to this process's
    :func:`task_log`."""
    from . import api

    t0, c0 = time.perf_counter(), time.process_time()
    builds = _BUILDS[0]
    scene, arrays = _built(source)
    t1 = time.perf_counter()
    stats: dict = {}
    with _RENDER_LOCK:
        t2 = time.perf_counter()
        threads = _task_threads()
        film = api.render(scene, backend=backend, aovs=tuple(aovs), arrays=arrays, rows=rows,
                          stats=stats)
    nbytes = film.rgb.nbytes + sum(a.nbytes for a in film.aovs.values())
    result = film
    if target is not None and rows is not None and target.write(film, rows[0]):
        result = TileWritten(tuple(rows), nbytes)
    t3 = time.perf_counter()
    _TASK_LOG.append(TaskTimes(
        rows=rows, scene=t1 - t0, built=_BUILDS[0] != builds, wait=t2 - t1,
        setup=stats.get("build", 0.0), kernel=stats.get("trace", 0.0), total=t3 - t0,
        cpu=time.process_time() - c0, threads=threads, nbytes=nbytes,
        shared=result is not film))
    return result


@dataclass(frozen=True)
class TileWritten:
    """What :func:`render_task` returns for a band it wrote into the client's frame file
    (:class:`FrameTarget`): its rows and the bytes written."""

    rows: tuple
    nbytes: int


@dataclass(frozen=True)
class FrameTarget:
    """A frame file (:class:`SharedFrame`) as tasks see it: ``path``, the frame's
    ``width`` and its buffers ``blocks``, ``(key, channels, byte offset)`` for "rgb" and
    each AOV key, each (height, width, channels) float32 row-major from its offset."""

    path: str
    width: int
    blocks: tuple

    def write(self, film, y0: int) -> bool:
        """Write ``film`` (a band of full rows) at row ``y0`` of each buffer -> False if
        the file is not there (this worker is on another machine: send the film)."""
        try:
            fd = os.open(self.path, os.O_WRONLY)
        except FileNotFoundError:
            return False
        try:
            if film.width != self.width:
                raise DistributedError(f"a tile {film.width} wide for a frame {self.width} wide")
            for key, channels, offset in self.blocks:
                buf = np.ascontiguousarray(film.rgb if key == "rgb" else film.aovs[key],
                                           np.float32)
                view = memoryview(buf).cast("B")
                pos = offset + y0 * self.width * channels * 4
                done = 0
                while done < len(view):                 # pwrite may write less than asked
                    done += os.pwrite(fd, view[done:], pos + done)
        finally:
            os.close(fd)
        return True


class SharedFrame:
    """A tiled frame that workers on this machine write into (module docstring): a file
    of :data:`SHARED_DIR` mapped here, ``film`` the Film whose buffers are views of the
    mapping, ``target`` what the tasks get.  :meth:`create` returns None where there is
    no such directory or not room for the frame (tiles then travel as films)."""

    def __init__(self, path: str, film, target: FrameTarget):
        self.path = path
        self.film = film
        self.target = target

    @classmethod
    def create(cls, width: int, height: int, aovs=()):
        from .film.film import Film

        film = Film(width, height, aovs)        # np.zeros / np.full: replaced below
        buffers = [("rgb", film.rgb)] + list(film.aovs.items())
        blocks, size = [], 0
        for key, buf in buffers:
            channels = buf.shape[2] if buf.ndim == 3 else 1
            blocks.append((key, channels, size))
            size += buf.nbytes
        try:
            fs = os.statvfs(SHARED_DIR)
        except OSError:
            return None
        if fs.f_bavail * fs.f_frsize < 2 * size:             # leave the rest room too
            return None
        path = os.path.join(SHARED_DIR, f"cgrender-frame-{os.getpid()}-{uuid.uuid4().hex}")
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            os.ftruncate(fd, size)
            mapping = mmap.mmap(fd, size)       # MAP_SHARED: sees the workers' writes
        except OSError:
            os.close(fd)
            os.unlink(path)
            return None
        os.close(fd)
        for (key, buf), (_, _, offset) in zip(buffers, blocks):
            view = np.frombuffer(mapping, np.float32, buf.size, offset).reshape(buf.shape)
            if key == "rgb":
                film.rgb = view
            else:
                film.aovs[key] = view
        return cls(path, film, FrameTarget(path, int(width), tuple(blocks)))

    def unlink(self) -> None:
        """Remove the file (the mapping, and so the film, stays valid)."""
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass


@dataclass(frozen=True)
class TaskTimes:
    """Where one :func:`render_task` spent its time on the worker (seconds): ``scene``
    getting the built scene (a cache lookup; loading and building it when ``built``),
    ``wait`` for the render lock, ``setup`` of the render before its kernels (the
    tracer's scene bundle and its cached BVH: ``stats["build"]``), ``kernel`` the
    tracing kernels (``stats["trace"]``), ``total`` the whole task on the worker, ``cpu``
    the worker process's CPU time meanwhile (its other threads, such as the one sending
    the previous result, included); ``threads`` the Numba threads it ran on; ``nbytes``
    of the film it returns.  What a task costs
    beyond ``total`` (serialising and sending the film, scheduling, the client's
    receiving and pasting) is measured by benchmarks/bench_distributed.py; ``shared``:
    the band was written into the client's frame file instead (:class:`FrameTarget`)."""

    rows: object
    scene: float
    built: bool
    wait: float
    setup: float
    kernel: float
    total: float
    cpu: float
    threads: int
    nbytes: int
    shared: bool = False


def task_log(clear: bool = False) -> list:
    """This process's :class:`TaskTimes`, oldest first (the last :data:`_LOG_SIZE`
    tasks); ``clear``: empty the log after reading it.  Run on every worker with
    ``client.run(task_log)``."""
    out = list(_TASK_LOG)
    if clear:
        _TASK_LOG.clear()
    return out


def worker_counts() -> dict:
    """This worker's build counts: scenes built (``scenes``), world meshes and mesh files
    (``scene.build.BUILD_COUNTS``) and acceleration structures built, refit or reused
    (``accel.refit.ACCEL_COUNTS``); tests check that a worker builds a scene once."""
    from .accel.refit import ACCEL_COUNTS
    from .scene.build import BUILD_COUNTS

    return {"scenes": _BUILDS[0], **{f"mesh_{k}": v for k, v in BUILD_COUNTS.items()},
            **{f"accel_{k}": v for k, v in ACCEL_COUNTS.items()}}


def worker_pid() -> int:
    """The worker's process id (tests kill workers by it)."""
    return os.getpid()


# ---------------------------------------------------------------- executors

class InProcess:
    """Runs tasks here, one after another: exactly today's behaviour."""

    workers = 1

    def map(self, fn, items, progress=None, scatter=None, sink=None):
        out = []
        for i, args in enumerate(items):
            r = fn(*args)
            if sink is not None:
                sink(i, r)
                r = None
            out.append(r)
            if progress is not None:
                progress(i + 1, len(items))
        return out


class DaskRunner:
    """Submits tasks to a ``distributed.Client`` and gathers them in order."""

    def __init__(self, client):
        self.client = client

    @property
    def workers(self) -> int:
        return max(1, len(self.client.nthreads()))

    def scatter(self, obj):
        """Send ``obj`` to every worker once; tasks take the returned future in its place."""
        return self.client.scatter(obj, broadcast=True, hash=False)

    def map(self, fn, items, progress=None, scatter=None, sink=None):
        """Run ``fn(*args)`` for each args tuple on the cluster; results in input order.

        ``scatter``: an object many tasks share (a scene source); it is sent to every
        worker once and replaces any argument that ``is`` it.  ``sink(i, result)``: called
        for each result as it arrives (in completion order), which then is not kept (the
        list holds None): a frame's tiles are pasted while the workers trace the others.
        """
        from distributed import as_completed

        shared = None
        if scatter is not None:
            shared = self.scatter(scatter)
            items = [tuple(shared if a is scatter else a for a in args) for args in items]
        token = uuid.uuid4().hex[:8]
        futures = [self.client.submit(fn, *args, key=f"cgrender-{fn.__name__}-{token}-{i}",
                                      pure=False)
                   for i, args in enumerate(items)]
        index = {f.key: i for i, f in enumerate(futures)}
        out = [None] * len(futures)
        done = 0
        try:
            for fut in as_completed(futures, loop=self.client.loop):
                i = index[fut.key]
                r = fut.result()
                fut.release()
                if sink is not None:
                    sink(i, r)
                    r = None
                out[i] = r
                done += 1
                if progress is not None:
                    progress(done, len(futures))
        finally:
            for f in futures:
                f.cancel()
            if shared is not None:
                shared.release()
        return out


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise DistributedError(
            "--workers and --scheduler need Dask: pip install 'cgrender[dask]' "
            "(dask and distributed)") from None
    return distributed


#: Dask settings of the LocalCluster of ``workers=N`` (kept while it runs, so that a
#: worker the nanny restarts gets them too).  One task per worker at a time: with
#: Dask's default 1.1 a worker of one thread was sent a second band while it traced the
#: first, and at the end of a frame that band waited there while the other worker
#: idled.  The rest are the diagnostics a render does not need, whose timers woke every
#: process many times a second (the statistical profiler every 10 ms, the event-loop
#: tick every 20 ms, the memory monitor every 100 ms, the system monitor every 500 ms):
#: an idle 2-worker cluster took 0.08 of a core (client, scheduler and nannies 0.03,
#: each worker 0.025), 0.01 with these (measured).
LOCAL_DASK_CONFIG = {
    "distributed.scheduler.worker-saturation": 1.0,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


def local_cluster_kwargs(workers: int, threads: int | None = None) -> dict:
    """The LocalCluster settings of ``workers=N`` (see the module docstring); ``threads``
    replaces the ``cores // N`` Numba threads of each task (benchmarks)."""
    cores = os.cpu_count() or 1
    n = max(1, cores // workers) if threads is None else max(1, int(threads))
    env = {"CGRENDER_NUMBA_THREADS": str(n)}
    if "NUMBA_CACHE_DIR" in os.environ:
        env["NUMBA_CACHE_DIR"] = os.environ["NUMBA_CACHE_DIR"]
    return dict(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None, silence_logs=logging.ERROR, env=env)


@contextmanager
def executor(workers: int | None = None, scheduler: str | None = None,
             threads: int | None = None):
    """Yield the runner for the options given: InProcess without either, a DaskRunner on
    a new LocalCluster of ``workers`` processes (``threads``: Numba threads per task,
    default cores // workers; Dask configured with :data:`LOCAL_DASK_CONFIG` in this
    process meanwhile), or on the cluster at ``scheduler`` (its own settings)."""
    if workers is None and scheduler is None:
        yield InProcess()
        return
    if workers is not None and scheduler is not None:
        raise DistributedError("give --workers (a local cluster) or --scheduler (an existing "
                               "one), not both")
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise DistributedError(f"--workers must be a positive integer, got {workers!r}")
    distributed = _import_distributed()
    if scheduler is not None:
        if "://" not in scheduler:
            raise DistributedError(f"--scheduler needs an address like tcp://HOST:PORT, "
                                   f"got {scheduler!r}")
        try:
            client = distributed.Client(scheduler, timeout=10, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise DistributedError(f"cannot reach the Dask scheduler at {scheduler}: "
                                   f"{err}") from None
        try:
            yield DaskRunner(client)
        finally:
            client.close()
        return
    import dask

    with dask.config.set(LOCAL_DASK_CONFIG):
        cluster = distributed.LocalCluster(**local_cluster_kwargs(int(workers), threads))
        try:
            client = distributed.Client(cluster, set_as_default=False)
            try:
                yield DaskRunner(client)
            finally:
                client.close()
        finally:
            cluster.close()


# ---------------------------------------------------------------- frames and tiles

def tile_bands(height: int, tile_rows: int | None, workers: int) -> list[tuple[int, int]]:
    """Bands of rows ``[(y0, y1), ...]`` covering ``0..height``, top to bottom.

    ``tile_rows`` given: bands of that many rows (the last may be shorter).  Otherwise
    shrinking bands (factoring, as in guided self-scheduling): rounds of ``workers``
    bands, each of ``ceil(rows left / (2 workers))`` rows rounded up to a multiple of the
    tracer's 16-row batch, so the first bands carry most of the frame (few tasks) and the
    last ones are 16 rows (the workers, taking bands as they finish, end within about one
    small band of each other; with equal bands the last worker ran on alone for up to a
    band's time, a third of a second at 4K with 16 bands).
    """
    from .backends.trace.render import ROW_BATCH

    if tile_rows is not None:
        if tile_rows < 1:
            raise DistributedError(f"--tile-rows must be >= 1, got {tile_rows}")
        return [(y0, min(height, y0 + tile_rows)) for y0 in range(0, height, tile_rows)]
    w = max(1, int(workers))
    bands: list[tuple[int, int]] = []
    y = 0
    while y < height:
        size = -(-(height - y) // (2 * w))
        size = max(ROW_BATCH, -(-size // ROW_BATCH) * ROW_BATCH)
        for _ in range(w):
            if y >= height:
                break
            bands.append((y, min(height, y + size)))
            y += size
    return bands


def render_frame(runner, scene, backend: str, aovs=(), overrides: dict | None = None,
                 ship: str = "path", tile_rows: int | None = None, progress=None):
    """Render one frame of ``scene`` on ``runner`` and return the assembled Film.

    trace: bands of rows (:func:`tile_bands`) rendered as separate tasks and pasted into
    the film, bit-identical to ``api.render``; raster: one task.
    """
    from .film.film import Film

    source = scene_source(scene, overrides, ship)
    share = source if ship == "data" else None
    if backend != "trace":
        (film,) = runner.map(render_task, [(source, backend, tuple(aovs), None)], progress,
                             scatter=share)
        return film
    width, height = scene.render.width, scene.render.height
    bands = tile_bands(height, tile_rows, runner.workers)
    shared = SharedFrame.create(width, height, aovs) if isinstance(runner, DaskRunner) else None
    film = Film(width, height, aovs) if shared is None else shared.film
    target = None if shared is None else shared.target

    def sink(i, tile):
        # a film (no shared frame, or a worker on another machine) is pasted as it
        # arrives: the copy overlaps the workers' tracing, and only the tiles in flight
        # are held, not the whole frame twice
        if isinstance(tile, TileWritten):
            if tile.rows != tuple(bands[i]):
                raise DistributedError(f"tile {i} wrote rows {tile.rows}, not {bands[i]}")
        else:
            film.paste(tile, bands[i][0])

    try:
        runner.map(render_task, [(source, backend, tuple(aovs), b, target) for b in bands],
                   progress, scatter=share, sink=sink)
    finally:
        if shared is not None:
            shared.unlink()
    return film


# ---------------------------------------------------------------- animation frames

def _animate_frame_task(scene_path, frame, options, warm_start, fps):
    """Worker task: one frame of an animation (cgrender.animate.render_frame)."""
    from .animate import render_frame as animate_frame

    with _RENDER_LOCK:
        _task_threads()
        return animate_frame(scene_path, frame, options, warm_start, fps)


class FramePrefetch:
    """``render_one`` for :func:`cgrender.animate.animate` on a cluster.

    On its first call it submits every frame still to render (``frames``, with the IK
    warm starts ``warm`` of the animation's pre-pass) as one task each, with the options
    and fps of that call; each call then waits for its own frame, so frames render in
    parallel while animate() writes them in order.  Frames reach the workers by path
    (the scene is loaded at the frame's time on the worker).
    """

    def __init__(self, runner: "DaskRunner", frames, warm):
        self.runner = runner
        self.frames = list(frames)
        self.warm = warm
        self.futures = None

    def _submit(self, scene_path, k, options, fps):
        return self.runner.client.submit(
            _animate_frame_task, scene_path, k, options, self.warm.get(k), fps,
            key=f"cgrender-frame-{uuid.uuid4().hex[:8]}-{k}", pure=False)

    def __call__(self, scene_path, frame, options, warm_start, fps):
        if self.futures is None:
            self.futures = {k: self._submit(scene_path, k, options, fps) for k in self.frames}
        fut = self.futures.pop(frame, None) or self._submit(scene_path, frame, options, fps)
        film = fut.result()
        fut.release()
        return film

    def cancel(self):
        for fut in (self.futures or {}).values():
            fut.cancel()


def animate(runner, scene_path, output, frames=None, *, resume: bool = False, **kwargs):
    """:func:`cgrender.api.animate` with one task per frame on ``runner`` (a DaskRunner;
    an InProcess runner renders in this process as usual).  ``kwargs``: those of
    api.animate (backend, shutter, aovs, bit_depth, video, progress, overrides)."""
    from . import animate as anim
    from . import api

    if isinstance(runner, InProcess):
        return api.animate(scene_path, output, frames, resume=resume, **kwargs)
    overrides = {k: v for k, v in kwargs.items()
                 if k not in ("backend", "shutter", "aovs", "bit_depth", "video", "progress")
                 and v is not None}
    scene0 = api.load_scene(scene_path, **overrides)
    fr = anim.parse_frames(frames) if frames is not None else anim.default_frames(scene0)
    pattern = anim.check_pattern(os.path.abspath(os.fspath(output)))
    todo = [k for k in fr.frames if not (resume and anim.frame_path(pattern, k).is_file())]
    warm, _ = anim.ik_warm_starts(scene_path, fr.frames, overrides)
    prefetch = FramePrefetch(runner, todo, warm)
    try:
        return api.animate(scene_path, output, frames, resume=resume, render_one=prefetch,
                           **kwargs)
    finally:
        prefetch.cancel()
