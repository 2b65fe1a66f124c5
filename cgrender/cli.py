"""The command line: a thin layer over :mod:`cgrender.api` (the one importer of click).

Exit status: 0 success; 1 internal error, or ``compare`` outside tolerance; 2 user error
(bad scene, bad option, unreadable or mismatched images).
"""
from __future__ import annotations

import math
import os
import sys
import traceback
import warnings
from functools import wraps

import click

from .core import numba_lean
from .errors import EXIT_FAILURE, EXIT_USER_ERROR, CgrenderError


def _guarded(fn):
    """Run a command: user errors exit 2 with their message, anything else exits 1 with
    one line (and the traceback with --debug)."""

    @wraps(fn)
    def wrapper(*args, debug=False, quiet=False, **kwargs):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                code = fn(*args, quiet=quiet, **kwargs)
            except CgrenderError as err:
                _flush_warnings(caught, quiet)
                click.echo(f"cgrender: error: {_one_line(err)}", err=True)
                if debug:
                    traceback.print_exc()
                sys.exit(EXIT_USER_ERROR)
            except KeyboardInterrupt:
                click.echo("cgrender: interrupted", err=True)
                sys.exit(130)
            except Exception as err:  # an internal error: a bug in cgrender
                _flush_warnings(caught, quiet)
                if debug:
                    traceback.print_exc()
                click.echo(f"cgrender: internal error: {type(err).__name__}: {_one_line(err)} "
                           "(run with --debug for the traceback)", err=True)
                sys.exit(EXIT_FAILURE)
            _flush_warnings(caught, quiet)
        sys.exit(code or 0)

    wrapper = click.option("--debug", is_flag=True, help="Show tracebacks of errors.")(wrapper)
    wrapper = click.option("-q", "--quiet", is_flag=True, help="No progress or warnings.")(wrapper)
    return wrapper


_MAX_MESSAGE = 600     # characters of one error or warning line; echoed values are cut


def _one_line(message) -> str:
    """A message as one line of bounded length (a bad value may be megabytes long)."""
    from .core.atomic import shorten

    text = str(message)
    if "\n" in text:
        text = " | ".join(part for part in text.splitlines() if part.strip())
    return shorten(text, _MAX_MESSAGE)


def _flush_warnings(caught, quiet):
    if quiet:
        return
    for w in caught:
        click.echo(f"cgrender: warning: {_one_line(w.message)}", err=True)


def _parse_aovs(value: str | None):
    if not value:
        return ()
    return tuple(v.strip() for v in value.split(",") if v.strip())


#: first-run compile seconds per backend, measured on a 2-core machine (a hint only)
#: first-run compile seconds of each kernel set (rendering.kernel_set) on 2 cores, with the
#: helper process (precompile.py) and without it
COMPILE_SECONDS = {"raster": 11, "raster-batched": 25, "trace": 10}
COMPILE_SECONDS_ALONE = {"raster": 24, "raster-batched": 40, "trace": 40}


def _precompile_if_cold(backend: str, scene) -> None:
    """On a cold kernel cache, start the helper process that compiles the backend's last
    stage on another core while this one compiles and runs the first (core/precompile.py)."""
    from . import api
    if not api.kernels_cached(backend, scene):
        from .core import precompile
        from .warmup import HELPER_MODULES
        precompile.arm((HELPER_MODULES[backend],))


class _Progress:
    """click's progress bar on stderr, fed by the backend's (done, total) callbacks.

    ``backend``: when that backend's kernels (for ``scene``: rendering.kernel_set) are not
    in the cache yet (first run on this machine), one line says so before the work starts,
    and on a terminal a counter of the seconds spent compiling runs until the first
    progress callback."""

    def __init__(self, quiet: bool, label: str, backend: str | None = None, scene=None):
        self.quiet = quiet
        self.label = label
        self.bar = None
        self.done = 0
        self._stop = None
        if backend is not None and not quiet:
            from . import api
            if not api.kernels_cached(backend, scene):
                self._cold(api.kernel_set(scene, backend))

    def _cold(self, kernels):
        import threading
        import time

        from .core import precompile
        seconds = (COMPILE_SECONDS if precompile.enabled() else COMPILE_SECONDS_ALONE)[kernels]
        what = ("raster kernels for frames this large" if kernels == "raster-batched"
                else f"{kernels} kernels")
        click.echo(f"cgrender: compiling {what} for this CPU (first run only, "
                   f"about {seconds} s on 2 cores; `cgrender warmup` does "
                   "it ahead of time)...", err=True)
        if not sys.stderr.isatty():
            return
        self._stop = threading.Event()
        t0 = time.monotonic()

        def tick():
            while not self._stop.wait(1.0):
                click.echo(f"\r  compiling... {time.monotonic() - t0:.0f} s", err=True, nl=False)
            click.echo("\r" + " " * 30 + "\r", err=True, nl=False)

        self._ticker = threading.Thread(target=tick, daemon=True)
        self._ticker.start()

    def _end_cold(self):
        if self._stop is not None:
            self._stop.set()
            self._ticker.join()
            self._stop = None

    def __call__(self, done, total):
        self._end_cold()
        if self.quiet:
            return
        if self.bar is None:
            self.bar = click.progressbar(length=total, label=self.label, file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(done - self.done)
        self.done = done

    def close(self):
        self._end_cold()
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


class _Group(click.Group):
    """click's group, with usage errors (bad option, missing argument) reported in one
    line like every other user error (click prints three) and exit status 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        numba_lean.import_numba()       # before anything imports Numba (its docstring)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.UsageError as err:
            hint = ""
            if err.ctx is not None:
                hint = f" (see: {err.ctx.command_path} --help)"
            click.echo(f"cgrender: error: {_shorten(err.format_message())}{hint}", err=True)
            sys.exit(EXIT_USER_ERROR)
        except click.ClickException as err:
            click.echo(f"cgrender: error: {_shorten(err.format_message())}", err=True)
            sys.exit(err.exit_code)
        except click.Abort:
            click.echo("cgrender: interrupted", err=True)
            sys.exit(130)
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)


def _shorten(text: str) -> str:
    from .core.atomic import shorten

    return shorten(" ".join(str(text).split()), 200)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cgrender")
def main():
    """cgrender: batch rendering of YAML scene files with a rasterizer or a ray tracer."""


def _common_options(fn):
    """Options shared by every rendering command (outputs and image size)."""
    opts = [
        click.option("-o", "--output",
                     help="Output image (.png or .exr); default render.output or SCENE.png."),
        click.option("--width", type=int, help="Image width in pixels."),
        click.option("--height", type=int, help="Image height in pixels."),
        click.option("--shading", help="flat | gouraud | phong"),
        click.option("--aov", "aov", help="Extra EXR channels: comma list of depth,normal,albedo "
                     "(trace: also cost; raster: also overdraw)."),
        click.option("--bit-depth", type=click.Choice(["8", "16"]), default="8",
                     help="PNG bits per channel."),
        click.option("--seed", type=int, help="Random seed (sample jitter)."),
        click.option("--texture-filter",
                     help="nearest | bilinear | trilinear | anisotropic (every texture)."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


def _distributed_options(fn):
    """--workers / --scheduler / --ship: run the command's tasks on a Dask cluster
    (cgrender.distributed); without them everything runs in this process."""
    opts = [
        click.option("--workers", type=int,
                     help="Start a local Dask cluster of N worker processes for the tasks."),
        click.option("--scheduler", metavar="tcp://HOST:PORT",
                     help="Run the tasks on the existing Dask cluster at this address."),
        click.option("--ship", type=click.Choice(["path", "data"]), default="path",
                     show_default=True, help="Workers read the scene file (shared "
                     "filesystem) or receive the built scene data."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


def _time_options(fn):
    """--time / --frame: render one instant of an animated scene."""
    fn = click.option("--frame", "frame", type=int,
                      help="Render frame N of the animation (t = N / animation.fps).")(fn)
    return click.option("--time", "time", type=float,
                        help="Scene time in seconds at which keyframes, motions and clips "
                             "are evaluated (default 0).")(fn)


def _scene_time(scene, time, frame, overrides):
    """The time --time / --frame ask for (None: neither given)."""
    from . import api

    if time is not None and frame is not None:
        raise CgrenderError("give --time or --frame, not both")
    if frame is None:
        if time is not None and not math.isfinite(time):
            raise CgrenderError(f"--time must be a finite number of seconds, got {time}")
        return time
    fps = api.load_scene(scene, **{k: v for k, v in overrides.items()
                                   if v is not None}).animation.fps
    return frame / fps


def _render_command(backend, scene, output, aov, bit_depth, quiet, workers=None,
                    scheduler=None, ship="path", tile_rows=None, time=None, frame=None,
                    heatmap=None, **overrides):
    from . import api

    t = _scene_time(scene, time, frame, overrides)
    if t is not None:
        overrides["time"] = t
    if output is not None:
        output = os.path.abspath(output)
    sc = api.load_scene(scene, output=output, **overrides)
    aovs = _parse_aovs(aov)
    path = api.output_path(sc)
    if aovs and path.suffix.lower() != ".exr":
        raise CgrenderError(f"--aov needs an .exr output, got {path.name!r}")
    if heatmap is not None:
        from .core.atomic import check_output
        heatmap = check_output(os.path.abspath(heatmap), (".png",), "--heatmap")
        # the tracer's map is traversal cost, the rasterizer's is overdraw
        heat_aov = "cost" if backend == "trace" else "overdraw"
        if heat_aov not in aovs:
            aovs = aovs + (heat_aov,)
    # a film that cannot fit is refused before anything starts: no compile notice, no
    # precompile helper (render() checks again with the scene's triangles)
    api.check_render_memory(sc, backend)
    progress = _Progress(quiet, backend, backend if workers is None and scheduler is None
                         else None, sc)
    if workers is None and scheduler is None:
        _precompile_if_cold(backend, sc)
    try:
        if workers is None and scheduler is None and heatmap is None:
            written = api.render_to_file(sc, backend=backend, aovs=aovs,
                                         bit_depth=int(bit_depth), progress=progress)
        elif workers is None and scheduler is None:
            film = api.render(sc, backend=backend, aovs=aovs, progress=progress)
            film.save(path, bit_depth=int(bit_depth))
            written = path
        else:
            from . import distributed

            with distributed.executor(workers, scheduler) as runner:
                progress.label = f"{backend} tiles" if backend == "trace" else backend
                film = distributed.render_frame(runner, sc, backend, aovs, overrides, ship,
                                                tile_rows, progress)
            film.save(path, bit_depth=int(bit_depth))
            written = path
        if heatmap is not None:
            from .film.heatmap import heat_map
            from .film.image_io import save_image
            save_image(heatmap, heat_map(film.aovs[heat_aov]), bit_depth=8)
    finally:
        progress.close()
        from .core import precompile
        precompile.disarm()
    if not quiet:
        click.echo(f"wrote {written}", err=True)
    return 0


@main.command()
@click.option("--backend", type=click.Choice(["raster", "trace", "all"]), default="all",
              show_default=True, help="Which backend's kernels to compile.")
@_guarded
def warmup(backend, quiet):
    """Compile every kernel a render can need into the kernel cache.

    The cache is NUMBA_CACHE_DIR (default ~/.cache/cgrender), one folder per cgrender
    build, Numba version and CPU; CI can keep it between runs (README)."""
    from .core import jit
    from .warmup import warmup as run

    if not quiet:
        click.echo(f"cgrender: compiling {backend} kernels into {jit.CACHE_DIR} ...", err=True)
    run(backend, report=lambda line: click.echo(line))
    return 0


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@_common_options
@click.option("--ssaa", type=int, help="Supersampling: N x N samples per pixel.")
@click.option("--visibility", help="zbuffer | painter")
@click.option("--cull", help="none | back (back-face culling)")
@_time_options
@_distributed_options
@click.option("--heatmap", type=click.Path(dir_okay=False),
              help="Also write the fragments per pixel (--aov overdraw) as a heat-map PNG.")
@_guarded
def raster(scene, output, aov, bit_depth, quiet, **overrides):
    """Rasterize SCENE to an image."""
    return _render_command("raster", scene, output, aov, bit_depth, quiet, **overrides)


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@_common_options
@click.option("--spp", type=int, help="Samples per pixel (stratified, jittered).")
@click.option("--mode", help="cast (ray casting) | whitted (recursive, default)")
@click.option("--max-depth", type=int, help="Longest ray path (default 8).")
@click.option("--min-weight", type=float, help="Stop paths contributing less (default 1e-3).")
@click.option("--accel", help="bvh (SAH, default) | bvh-median | kdtree | none")
@click.option("--shadows/--no-shadows", default=None, help="Shadow rays (default on).")
@_distributed_options
@click.option("--tile-rows", type=int,
              help="With --workers/--scheduler: rows per tile (default: about 4 tiles per worker).")
@click.option("--heatmap", type=click.Path(dir_okay=False),
              help="Also write the traversal cost per pixel (--aov cost) as a heat-map PNG.")
@_time_options
@_guarded
def trace(scene, output, aov, bit_depth, quiet, **overrides):
    """Ray trace SCENE to an image."""
    return _render_command("trace", scene, output, aov, bit_depth, quiet, **overrides)


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--accel", help="also build this acceleration structure and report it: "
                              "bvh | bvh-median | kdtree | none")
@_guarded
def info(scene, quiet, accel):
    """Describe SCENE: objects, triangles, lights, bounding box, memory estimate.

    With --accel KIND, also build the ray tracer's acceleration structure over the
    triangles it traces and report it: build time, node and leaf counts, depth, leaf
    size histogram, SAH cost and memory (formulas in cgrender/accel/stats.py).
    """
    from . import api

    sc = api.load_scene(scene, accel=accel)      # validates --accel like `trace` does
    arrays = api.build_arrays(sc)
    d = api.scene_info(sc, arrays=arrays)
    r = sc.render
    click.echo(f"scene      {sc.path}")
    click.echo(f"render     {r.width}x{r.height}  ssaa {r.ssaa}  shading {r.shading}  "
               f"visibility {r.visibility}  cull {r.cull}")
    click.echo(f"camera     {sc.camera.type}  position {list(sc.camera.position)}  "
               f"look_at {list(sc.camera.look_at)}")
    click.echo(f"objects    {len(d['objects'])}")
    for o in d["objects"]:
        click.echo(f"  {o['name']:<20} {o['triangles']:>10} triangles  material {o['material']}"
                   f"  ({o['source']})")
        for name, dur in o.get("clips", ()):     # glTF animations
            play = o.get("playing")
            note = f"  (playing, {play[1]})" if play and play[0] == name else ""
            click.echo(f"    clip {name}  {dur:.4g} s{note}")
        if o.get("blend_shapes"):
            click.echo("    blend shapes  "
                       + ", ".join(f"{k} {v:.4g}" for k, v in o["blend_shapes"].items()))
        for fm in o.get("file_materials", ()):      # mesh files' own materials
            name = "(none)" if fm["file_material"] is None else repr(fm["file_material"])
            click.echo(f"    file material {name:<16} {fm['triangles']:>8} triangles -> "
                       f"{fm['became']!r}: {fm['how']}")
        for j in o.get("joints", ()):     # piecewise Bezier curves: continuity per joint
            a, b = j["between"]
            click.echo(f"    joint {j['joint']} (segments {a}-{b})  {j['continuity']:<4}  at ["
                       + ", ".join(f"{c:.4g}" for c in j["position"]) + f"]  tangent angle "
                       f"{j['angle_degrees']:.3g} deg"
                       + (f"  gap {j['gap']:.4g}" if j['continuity'] == 'none' else ""))
    click.echo(f"triangles  {d['triangles']}   vertices {d['vertices']}")
    click.echo(f"lights     {len(d['lights'])}  ({', '.join(d['lights']) or 'none'})")
    lo, hi = d["bbox"]
    click.echo("bbox       [" + ", ".join(f"{v:.4g}" for v in lo) + "] .. ["
               + ", ".join(f"{v:.4g}" for v in hi) + "]")
    click.echo(f"memory     scene {d['scene_bytes'] / 2**20:.1f} MiB, "
               f"render about {d['render_bytes'] / 2**20:.1f} MiB (raster), "
               f"{d['render_bytes_trace'] / 2**20:.1f} MiB (trace); "
               f"this process peaked at {d['peak_bytes'] / 2**20:.1f} MiB loading and building")
    if accel is not None:
        _echo_accel(api.accel_info(sc, accel, arrays=arrays))
    return 0


_ACCEL_ARRAY_LABELS = {"bvh_wide": "wide nodes", "bvh_tris": "leaf triangles",
                       "bvh_prims": "prims", "kd_node": "nodes", "kd_split": "splits",
                       "kd_prims": "prims", "kd_bounds": "bounds"}


def _bytes(n: int) -> str:
    if n < 2**10:
        return f"{n} B"
    return f"{n / 2**20:.2f} MiB" if n >= 2**20 else f"{n / 2**10:.1f} KiB"


def _echo_accel(a: dict) -> None:
    """The ``accel`` block of ``cgrender info`` (see cgrender.accel.stats for the keys)."""
    click.echo(f"accel      {a['kind']}  built in {a['build_seconds']:.3f} s  "
               f"over {a['triangles']} triangles")
    if a["kind"] == "none":
        click.echo("  brute force: every ray tests every triangle; no structure, 0 bytes")
        return
    leaves = (f"leaves at depth {a['leaf_depth_min']}..{a['leaf_depth_max']}, "
              f"mean {a['leaf_depth_mean']:.2f}")
    if "width" in a:
        click.echo(f"  nodes    {a['nodes']} ({a['width']}-wide, {a['lanes_per_node']:.2f} lanes "
                   f"used per node), {a['leaves']} leaves, depth {a['depth']} ({leaves})")
    else:
        click.echo(f"  nodes    {a['nodes']} ({a['interior']} interior, {a['leaves']} leaves, "
                   f"{a['empty_leaves']} empty), depth {a['depth']} ({leaves})")
        click.echo(f"  refs     {a['references']} "
                   f"({a['references_per_triangle']:.2f} per triangle)")
    h = a["leaf_histogram"]
    bins = [f"{n}: {c}" for n, c in enumerate(h[:17]) if c]
    if len(h) > 17:             # KD-tree leaves at the depth limit can be big
        bins.append(f"17..{len(h) - 1}: {sum(h[17:])}")
    click.echo("  leaves   " + "  ".join(bins))
    click.echo(f"  SAH cost {a['sah_cost']:.4g} (C_trav {a['c_trav']:g}, C_isect {a['c_isect']:g})")
    parts = ", ".join(f"{_ACCEL_ARRAY_LABELS.get(k, k)} {_bytes(v)}"
                      for k, v in a["memory_arrays"].items())
    click.echo(f"  memory   {_bytes(a['memory_bytes'])} ({parts})")


@main.command()
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("--min-psnr", type=float, help="Pass only if PSNR (dB) >= this.")
@click.option("--max-abs", type=float, help="Pass only if max |difference| <= this.")
@click.option("--max-frac", type=float,
              help="Pass only if the share of pixels over --threshold is <= this.")
@click.option("--threshold", type=float, default=None,
              help="Per-pixel difference counted as 'over' (default 2/255).")
@click.option("--diff", "diff_path",
              help="Write a difference heat map here (PNG).")
@_guarded
def compare(a, b, min_psnr, max_abs, max_frac, threshold, diff_path, quiet):
    """Compare images A and B (PNG or EXR): exit 0 within tolerance, 1 outside.

    Without any tolerance option the default is --min-psnr 40.
    """
    from .core.atomic import check_output
    from .film import compare as cmp
    from .film import image_io

    if diff_path:
        check_output(diff_path, (".png",), "--diff")      # before reading the images
    thr = cmp.DEFAULT_THRESHOLD if threshold is None else threshold
    ia, ib = cmp.load_comparable(a, b)
    m = cmp.compare_arrays(ia, ib, threshold=thr)
    if min_psnr is None and max_abs is None and max_frac is None:
        min_psnr = 40.0
    ok = cmp.within_tolerance(m, min_psnr=min_psnr, max_abs=max_abs, max_frac=max_frac)
    psnr = "inf" if math.isinf(m.psnr) else f"{m.psnr:.3f}"
    click.echo(f"PSNR       {psnr} dB")
    click.echo(f"RMSE       {m.rmse:.6g}")
    click.echo(f"max abs    {m.max_abs:.6g}")
    click.echo(f"over {thr:.4g}  {100.0 * m.frac_over:.4f}% of pixels")
    click.echo("result     " + ("PASS" if ok else "FAIL"))
    if diff_path:
        image_io.write_png(diff_path, cmp.diff_image(ia, ib))
        if not quiet:
            click.echo(f"diff       {diff_path}")
    return 0 if ok else EXIT_FAILURE


def _frame_list(frames) -> str:
    """[3, 4, 5, 9] -> '3-5, 9'."""
    runs, start, prev = [], None, None
    for k in frames:
        if start is not None and k == prev + 1:
            prev = k
            continue
        if start is not None:
            runs.append(f"{start}-{prev}" if prev > start else f"{start}")
        start = prev = k
    if start is not None:
        runs.append(f"{start}-{prev}" if prev > start else f"{start}")
    return ", ".join(runs)


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--frames", help="A:B[:step], inclusive frame numbers (frame k is at t = k / fps); "
                               "default: the scene's animation range.")
@click.option("--backend", type=click.Choice(["raster", "trace"]), default="raster",
              show_default=True, help="Renderer for every frame.")
@click.option("-o", "--output",
              help="Frame file pattern with a frame-number field, .png or .exr "
                   "(default SCENE_%04d.png).")
@click.option("--video",
              help="Also assemble the frames into this .gif or .mp4 (at the scene's fps).")
@click.option("--resume", is_flag=True, help="Skip frames whose file already exists "
                                             "(files are written atomically, so they are whole).")
@click.option("--spp", type=int, help="Samples per pixel (trace), and shutter times per frame.")
@click.option("--shutter", type=float, default=0.0,
              help="Motion blur: shutter open for this fraction of a frame (0..1; 0 = off).")
@click.option("--width", type=int, help="Image width in pixels.")
@click.option("--height", type=int, help="Image height in pixels.")
@click.option("--seed", type=int, help="Random seed (sample jitter, shutter times).")
@click.option("--shading", help="flat | gouraud | phong")
@click.option("--ssaa", type=int, help="Raster supersampling: N x N samples per pixel.")
@click.option("--aov", "aov", help="Extra EXR channels: comma list of depth,normal,albedo "
                     "(raster: also overdraw).")
@click.option("--bit-depth", type=click.Choice(["8", "16"]), default="8",
              help="PNG bits per channel.")
@click.option("--workers", type=int,
              help="Render the frames on a local Dask cluster of N worker processes.")
@click.option("--scheduler", metavar="tcp://HOST:PORT",
              help="Render the frames on the existing Dask cluster at this address.")
@_guarded
def animate(scene, frames, backend, output, video, resume, aov, bit_depth, quiet, **overrides):
    """Render the frames of an animated SCENE (and optionally a GIF/MP4)."""
    from . import api
    from .errors import CgrenderError as _Err

    if output is None:
        output = os.path.splitext(os.path.basename(scene))[0] + "_%04d.png"
    aovs = _parse_aovs(aov)
    if aovs and not output.lower().endswith(".exr"):
        raise _Err(f"--aov needs .exr frames, got {os.path.basename(output)!r}")
    shutter = overrides.pop("shutter")
    workers, scheduler = overrides.pop("workers"), overrides.pop("scheduler")
    progress = _Progress(quiet, "frames", backend)
    try:
        if workers is None and scheduler is None:
            result = api.animate(scene, output, frames, backend=backend, shutter=shutter,
                                 aovs=aovs, bit_depth=int(bit_depth), resume=resume,
                                 video=video, progress=progress, **overrides)
        else:
            from . import distributed

            with distributed.executor(workers, scheduler) as runner:
                result = distributed.animate(runner, scene, output, frames, backend=backend,
                                             shutter=shutter, aovs=aovs,
                                             bit_depth=int(bit_depth), resume=resume,
                                             video=video, progress=progress, **overrides)
    finally:
        progress.close()
    for name, missed in result.unreachable.items():
        click.echo(f"cgrender: warning: IK target of {name} out of reach at frames "
                   f"{_frame_list(missed)} (the chain stretches towards it)", err=True)
    if not quiet:
        if result.skipped:
            click.echo(f"skipped {len(result.skipped)} frames already written", err=True)
        n = len(result.written)
        per = f" ({result.seconds / n:.2f} s/frame)" if n else ""
        click.echo(f"wrote {n} frames{per}" + (f", video {result.video}" if result.video else ""),
                   err=True)
    return 0


@main.command()
@click.argument("suite", type=click.Path(exists=False))
@click.option("--junit", "junit", type=click.Path(dir_okay=False),
              help="Write a JUnit XML report here.")
@click.option("--html", "html_dir", type=click.Path(file_okay=False),
              help="Write an HTML report (index.html and images/) into this folder.")
@click.option("--update", is_flag=True,
              help="Rewrite the references of failing scenes with their new renders.")
@click.option("--only", multiple=True, metavar="PATTERN",
              help="Only scenes whose name matches this glob (repeatable).")
@click.option("--backend", type=click.Choice(["raster", "trace"]), default="raster",
              show_default=True, help="Renderer for a folder of scenes (suite files name "
                                      "their own).")
@_distributed_options
@_guarded
def regress(suite, junit, html_dir, update, only, backend, workers, scheduler, ship, quiet):
    """Render the scenes of SUITE (a suite file, or a folder of scenes with refs/) and
    compare them with their references: exit 0 all pass, 1 any fails, 2 bad input."""
    import tempfile
    import time
    from pathlib import Path

    from . import distributed, report
    from . import regress as rg
    from .scene.suite import load_suite

    s = load_suite(suite, backend=backend)
    rg.select(s, only)                        # a bad --only is bad input before any work
    t0 = time.perf_counter()
    progress = _Progress(quiet, "scenes")
    with tempfile.TemporaryDirectory(prefix="cgrender-regress-") as tmp:
        outdir = Path(html_dir) / "images" if html_dir else Path(tmp)
        try:
            with distributed.executor(workers, scheduler) as runner:
                results = rg.run_suite(s, outdir, runner, only=only, update=update,
                                       ship=ship, progress=progress)
        finally:
            progress.close()
        seconds = time.perf_counter() - t0
        for r in results:
            word = "PASS" if r.passed else ("MISSING" if r.status == rg.MISSING else "FAIL")
            if r.updated:
                word = "UPDATED"
            line = f"{word:<8} {r.case.name}  {rg.format_metrics(r.metrics, r.case.tolerance)}"
            shown = r.reason and not (r.updated and r.status == rg.MISSING)
            click.echo(line + (f"\n         {r.reason}" if shown else ""))
        if junit:
            report.write_junit(junit, s.name, results, seconds)
        if html_dir:
            page = report.write_html(html_dir, s.name, results, seconds)
            if not quiet:
                click.echo(f"report     {page}", err=True)
    failed = [r for r in results if not r.passed and not r.updated]
    updated = sum(r.updated for r in results)
    click.echo(f"{sum(r.passed for r in results)} passed, {len(failed)} failed"
               + (f", {updated} references updated" if updated else "")
               + f" ({seconds:.1f} s)")
    return EXIT_FAILURE if failed else 0


@main.command()
@click.argument("source", type=click.Path(dir_okay=False))
@click.argument("target")
@click.option("--scheme", type=click.Choice(["loop", "catmull-clark"]), default="loop",
              show_default=True, help="Loop (triangles) or Catmull-Clark (any polygons -> quads).")
@click.option("--levels", type=int, default=1, show_default=True,
              help="Subdivision steps, 0..6 (each multiplies the faces by 4).")
@_guarded
def subdivide(source, target, scheme, levels, quiet):
    """Subdivide the mesh file SOURCE and write TARGET (.obj or .ply)."""
    from . import api

    d = api.subdivide_file(source, target, scheme=scheme, levels=levels)
    for w in d["warnings"]:
        warnings.warn(f"{source}: {w}", stacklevel=1)
    if not quiet:
        sizes = ", ".join(f"{c} {'triangles' if k == 3 else 'quads' if k == 4 else f'{k}-gons'}"
                          for k, c in d["face_sizes"].items())
        click.echo(f"wrote {target}: {d['vertices']} vertices, {d['faces']} faces ({sizes}) "
                   f"from {d['vertices_in']} vertices, {d['faces_in']} faces", err=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    main()
