"""Image-regression suites: render every scene of a suite, compare with its reference.

``run_suite`` is what ``cgrender regress`` runs (docs/regress.md has the suite format and
the rules).  In order:

1. select the cases (``only``: glob patterns on scene names, :func:`fnmatch.fnmatchcase`);
2. load and validate every selected scene (any error stops the run before rendering:
   bad input, exit status 2);
3. render each scene with its backend and options — in this process, or one task per
   scene on a Dask cluster (:mod:`cgrender.distributed`);
4. write the new render in the reference's format (PNG at the case's bit depth, or EXR)
   and compare the two files with :func:`cgrender.film.compare.compare_files`, i.e. in
   the space ``cgrender compare`` uses; a case passes when
   :func:`~cgrender.film.compare.within_tolerance` holds for its tolerance;
5. with ``update``, failing cases get the new render as their reference.

A missing, unreadable or differently sized reference is a *failure* of that case (with
the reason), not bad input: it is what ``--update`` repairs.
"""
from __future__ import annotations

import fnmatch
import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import CgrenderError
from .film import compare as cmp
from .film import image_io
from .scene.suite import Case, Suite

PASS, FAIL, MISSING = "pass", "fail", "missing"


@dataclass
class CaseResult:
    """The outcome of one case.

    status: pass | fail | missing (no reference); reason: why it failed ("" on a pass);
    metrics: None when the images could not be compared; new: the new render as written
    (same format as the reference); diff: heat-map PNG (None when not compared);
    updated: the reference was rewritten from ``new``; seconds: time of the render task
    where it ran (scene load and build included, queueing excluded); old_reference: a copy of the
    reference taken before the comparison, so a report shows what was compared.
    """

    case: Case
    status: str
    reason: str
    metrics: cmp.Metrics | None
    new: Path
    diff: Path | None
    seconds: float
    updated: bool = False
    old_reference: Path | None = None    # copy of the reference as compared (before --update)

    @property
    def passed(self) -> bool:
        return self.status == PASS


def select(suite: Suite, only=()) -> list[Case]:
    """The cases whose names match any of the glob patterns ``only`` (all when empty).
    A pattern that matches nothing is an error (a typo must not pass silently)."""
    if not only:
        return list(suite.cases)
    names = [c.name for c in suite.cases]
    for pattern in only:
        if not fnmatch.filter(names, pattern):
            raise CgrenderError(f"--only {pattern!r} matches no scene of suite {suite.name!r} "
                                f"(scenes: {', '.join(names)})")
    return [c for c in suite.cases if any(fnmatch.fnmatchcase(c.name, p) for p in only)]


def tolerance_failures(m: cmp.Metrics, tol: dict) -> list[str]:
    """The bounds of ``tol`` that ``m`` breaks, as text (empty: within tolerance)."""
    bounds = {k: tol[k] for k in ("min_psnr", "max_abs", "max_frac") if k in tol}
    if not bounds:
        return [] if m.max_abs == 0.0 else [f"max |diff| {m.max_abs:.6g} > 0 (no tolerance: "
                                            "identical images required)"]
    out = []
    if "min_psnr" in bounds and not m.psnr >= bounds["min_psnr"]:
        out.append(f"PSNR {m.psnr:.2f} dB < min_psnr {bounds['min_psnr']:g}")
    if "max_abs" in bounds and not m.max_abs <= bounds["max_abs"]:
        out.append(f"max |diff| {m.max_abs:.6g} > max_abs {bounds['max_abs']:g}")
    if "max_frac" in bounds and not m.frac_over <= bounds["max_frac"]:
        thr = tol.get("threshold", cmp.DEFAULT_THRESHOLD)
        out.append(f"{100 * m.frac_over:.3f}% of pixels over {thr:.4g} > max_frac "
                   f"{100 * bounds['max_frac']:g}%")
    return out


def format_metrics(m: cmp.Metrics | None, tol: dict) -> str:
    if m is None:
        return "not compared"
    psnr = "inf" if math.isinf(m.psnr) else f"{m.psnr:.2f}"
    thr = tol.get("threshold", cmp.DEFAULT_THRESHOLD)
    return (f"PSNR {psnr} dB, RMSE {m.rmse:.4g}, max |diff| {m.max_abs:.4g}, "
            f"{100 * m.frac_over:.3f}% of pixels over {thr:.4g}")


def _render_case(source, backend):
    """Worker task: (the film of one case, colour only; seconds it took)."""
    from .distributed import render_task

    t0 = time.perf_counter()
    film = render_task(source, backend, ())
    return film, time.perf_counter() - t0


def run_suite(suite: Suite, outdir: Path, runner=None, only=(), update: bool = False,
              ship: str = "path", progress=None) -> list[CaseResult]:
    """Run the selected cases of ``suite``; new renders and diff maps go to ``outdir``
    (``NAME.new.png|exr``, ``NAME.diff.png``).  Returns one result per case, in suite
    order.  Raises :class:`CgrenderError` for bad input (before anything renders)."""
    from . import api
    from .distributed import InProcess, scene_source

    runner = runner or InProcess()
    cases = select(suite, only)
    scenes = [api.load_scene(c.scene, **c.options) for c in cases]   # validate all first
    sources = [scene_source(s, c.options, ship) for s, c in zip(scenes, cases)]
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    done = runner.map(_render_case, [(src, c.backend) for src, c in zip(sources, cases)],
                      progress)
    results = [_check(c, film, outdir, sec) for c, (film, sec) in zip(cases, done)]
    if update:
        for r in results:
            if not r.passed:
                _update_reference(r)
    return results


def _check(case: Case, film, outdir: Path, seconds: float) -> CaseResult:
    ref = case.reference
    new = outdir / f"{case.name}.new{ref.suffix.lower()}"
    film.save(new, bit_depth=case.bit_depth)
    if not ref.is_file():
        return CaseResult(case, MISSING, f"no reference image {ref} (run with --update to "
                          "create it from this render)", None, new, None, seconds)
    thr = case.tolerance.get("threshold", cmp.DEFAULT_THRESHOLD)
    old = outdir / f"{case.name}.ref{ref.suffix.lower()}"
    shutil.copyfile(ref, old)
    try:
        a, b = cmp.load_comparable(new, ref)
        m = cmp.compare_arrays(a, b, threshold=thr)
    except CgrenderError as err:       # unreadable reference, size or channel mismatch
        return CaseResult(case, FAIL, f"cannot compare with the reference: {err}", None, new,
                          None, seconds, old_reference=old)
    diff = outdir / f"{case.name}.diff.png"
    image_io.write_png(diff, cmp.diff_image(a, b))
    broken = tolerance_failures(m, case.tolerance)
    return CaseResult(case, FAIL if broken else PASS, "; ".join(broken), m, new, diff, seconds,
                      old_reference=old)


def _update_reference(r: CaseResult) -> None:
    """Rewrite the reference from the new render, byte for byte (atomically)."""
    from .core.atomic import write_atomic

    ref = r.case.reference
    ref.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(ref, r.new.read_bytes())
    r.updated = True
