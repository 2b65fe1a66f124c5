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
                click.echo(f"cgrender: error: {err}", err=True)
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
                click.echo(f"cgrender: internal error: {type(err).__name__}: {err} "
                           "(run with --debug for the traceback)", err=True)
                sys.exit(EXIT_FAILURE)
            _flush_warnings(caught, quiet)
        sys.exit(code or 0)

    wrapper = click.option("--debug", is_flag=True, help="Show tracebacks of errors.")(wrapper)
    wrapper = click.option("-q", "--quiet", is_flag=True, help="No progress or warnings.")(wrapper)
    return wrapper


def _flush_warnings(caught, quiet):
    if quiet:
        return
    for w in caught:
        click.echo(f"cgrender: warning: {w.message}", err=True)


def _parse_aovs(value: str | None):
    if not value:
        return ()
    return tuple(v.strip() for v in value.split(",") if v.strip())


class _Progress:
    """click's progress bar on stderr, fed by the backend's (done, total) callbacks."""

    def __init__(self, quiet: bool, label: str):
        self.quiet = quiet
        self.label = label
        self.bar = None
        self.done = 0

    def __call__(self, done, total):
        if self.quiet:
            return
        if self.bar is None:
            self.bar = click.progressbar(length=total, label=self.label, file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(done - self.done)
        self.done = done

    def close(self):
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cgrender")
def main():
    """cgrender: batch rendering of YAML scene files with a rasterizer or a ray tracer."""


def _common_options(fn):
    """Options shared by every rendering command (outputs and image size)."""
    opts = [
        click.option("-o", "--output", type=click.Path(dir_okay=False),
                     help="Output image (.png or .exr); default render.output or SCENE.png."),
        click.option("--width", type=int, help="Image width in pixels."),
        click.option("--height", type=int, help="Image height in pixels."),
        click.option("--shading", help="flat | gouraud | phong"),
        click.option("--aov", "aov", help="Extra EXR channels: comma list of depth,normal,albedo."),
        click.option("--bit-depth", type=click.Choice(["8", "16"]), default="8",
                     help="PNG bits per channel."),
        click.option("--seed", type=int, help="Random seed (sample jitter)."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


def _render_command(backend, scene, output, aov, bit_depth, quiet, **overrides):
    from . import api

    if output is not None:
        output = os.path.abspath(output)
    sc = api.load_scene(scene, output=output, **overrides)
    aovs = _parse_aovs(aov)
    path = api.output_path(sc)
    if aovs and path.suffix.lower() != ".exr":
        raise CgrenderError(f"--aov needs an .exr output, got {path.name!r}")
    progress = _Progress(quiet, backend)
    try:
        written = api.render_to_file(sc, backend=backend, aovs=aovs,
                                     bit_depth=int(bit_depth), progress=progress)
    finally:
        progress.close()
    if not quiet:
        click.echo(f"wrote {written}", err=True)
    return 0


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@_common_options
@click.option("--ssaa", type=int, help="Supersampling: N x N samples per pixel.")
@click.option("--visibility", help="zbuffer | painter")
@click.option("--cull", help="none | back (back-face culling)")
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
@_guarded
def trace(scene, output, aov, bit_depth, quiet, **overrides):
    """Ray trace SCENE to an image."""
    return _render_command("trace", scene, output, aov, bit_depth, quiet, **overrides)


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@_guarded
def info(scene, quiet):
    """Describe SCENE: objects, triangles, lights, bounding box, memory estimate."""
    from . import api

    sc = api.load_scene(scene)
    d = api.scene_info(sc)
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
    click.echo(f"triangles  {d['triangles']}   vertices {d['vertices']}")
    click.echo(f"lights     {len(d['lights'])}  ({', '.join(d['lights']) or 'none'})")
    lo, hi = d["bbox"]
    click.echo("bbox       [" + ", ".join(f"{v:.4g}" for v in lo) + "] .. ["
               + ", ".join(f"{v:.4g}" for v in hi) + "]")
    click.echo(f"memory     scene {d['scene_bytes'] / 2**20:.1f} MiB, "
               f"render about {d['render_bytes'] / 2**20:.1f} MiB")
    return 0


@main.command()
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("--min-psnr", type=float, help="Pass only if PSNR (dB) >= this.")
@click.option("--max-abs", type=float, help="Pass only if max |difference| <= this.")
@click.option("--max-frac", type=float,
              help="Pass only if the share of pixels over --threshold is <= this.")
@click.option("--threshold", type=float, default=None,
              help="Per-pixel difference counted as 'over' (default 2/255).")
@click.option("--diff", "diff_path", type=click.Path(dir_okay=False),
              help="Write a difference heat map here (PNG).")
@_guarded
def compare(a, b, min_psnr, max_abs, max_frac, threshold, diff_path, quiet):
    """Compare images A and B (PNG or EXR): exit 0 within tolerance, 1 outside.

    Without any tolerance option the default is --min-psnr 40.
    """
    from .film import compare as cmp
    from .film import image_io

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


if __name__ == "__main__":  # pragma: no cover
    main()
