"""Rendering sequences: the frames of an animated scene, motion blur and video files.

Frames and time
---------------
Frame ``k`` shows the scene at ``t_k = k / fps`` seconds, with ``fps`` from the scene's
``animation.fps`` (default 24).  ``--frames A:B[:step]`` renders A, A+step, ... up to and
including B; without ``--frames`` the scene's ``animation.frames`` is used, else the span
of its keys, ``round(t_first * fps) .. round(t_last * fps)`` (a static scene: frame 0).
The output pattern takes the frame number printf-style (``out/frame_%04d.png``; the
suffix, .png or .exr, picks the format), so file names carry frame numbers, not indices.

The scene is parsed once per run
--------------------------------
:func:`animate` reads and validates the scene file once
(:func:`cgrender.scene.loader.load_template`); each frame and each shutter sample then
evaluates only the entries that depend on the time (keyframe tracks, glTF clips,
skeleton motions).  Objects that do not move are the same Python objects in every
frame's scene (the build stage's caches, keyed on content, reuse their meshes and
textures from frame to frame in any case).

Each frame is independent given its IK warm start
-------------------------------------------------
:func:`render_frame` renders one frame from (scene path or template, frame number,
options, warm start) and nothing else, so frames can be farmed out to workers in any
order.  The one
dependency between frames is the IK warm start (frame k's IK starts from frame k-1's
solution, which keeps the motion continuous and deterministic).  :func:`ik_warm_starts`
resolves it first with a cheap sequential pre-pass that only solves IK (no geometry, no
rendering) over every frame from the first to the last in order, recording the pose each
frame starts from; the frames are then rendered independently.  The pre-pass also
collects the frames at which an IK target was out of reach.  Scenes without IK handles
skip it.  ``--step`` > 1 still solves every intermediate frame, so the poses do not
depend on the step.

Motion blur (``shutter`` > 0)
-----------------------------
The shutter opens at ``t_k`` and stays open ``shutter / fps`` seconds (``shutter`` is the
fraction of the frame interval: 0.5 is a 180-degree film shutter).  With spp samples per
pixel, sample i of every pixel sees the scene at the stratified time::

    t_i = t_k + (shutter / fps) * (i + xi_i) / spp,   xi_i ~ U[0, 1) from (seed, frame)

so each time is one static scene: the frame is rendered as spp passes, pass i evaluating
the scene at t_i and tracing only sample i of every pixel (``render_trace(samples=(i,
i + 1))``), and the passes are summed into one film (colour and albedo add up; Z and N
come from the nearest front-most sample).  The samples keep their spatial strata and
jitter, so a static scene gives the unblurred image; the backends never see time.  The
rasterizer has no per-sample control, so there each time renders a whole image and the
spp images are averaged (the accumulation-buffer method).  Deterministic for a seed.

Resume
------
Frames are written atomically (film/image_io), so an output file that exists is whole;
``resume=True`` skips those frames (their IK warm starts are still computed).
"""
from __future__ import annotations

import math
import os
import re
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import CgrenderError
from .film.film import Film

__all__ = ["FrameRange", "AnimateOptions", "AnimateResult", "parse_frames", "default_frames",
           "frame_path", "check_pattern", "shutter_times", "scene_template", "ik_warm_starts",
           "render_frame", "animate"]


class AnimateError(CgrenderError):
    """A bad --frames, output pattern or animate option."""


@dataclass(frozen=True)
class FrameRange:
    """Frames first, first + step, ... <= last (inclusive), all >= 0."""

    first: int
    last: int
    step: int = 1

    @property
    def frames(self) -> list[int]:
        return list(range(self.first, self.last + 1, self.step))


_FRAMES_RE = re.compile(r"\s*(\d+)\s*:\s*(\d+)\s*(?::\s*(\d+)\s*)?")


def parse_frames(text: str) -> FrameRange:
    """``"A:B"`` or ``"A:B:step"`` (or a single ``"A"``): inclusive frame numbers >= 0."""
    s = str(text)
    if s.strip().isdigit():
        k = int(s)
        return FrameRange(k, k, 1)
    m = _FRAMES_RE.fullmatch(s)
    if m is None:
        raise AnimateError(f"--frames: expected A:B or A:B:step with whole numbers >= 0, got {s!r}")
    a, b = int(m.group(1)), int(m.group(2))
    step = int(m.group(3)) if m.group(3) is not None else 1
    if step < 1:
        raise AnimateError(f"--frames: the step must be >= 1, got {step}")
    if b < a:
        raise AnimateError(f"--frames: the last frame ({b}) is before the first ({a})")
    return FrameRange(a, b, step)


def default_frames(scene) -> FrameRange:
    """The scene's ``animation.frames``, else the frames spanning its keys, else 0:0."""
    anim = scene.animation
    if anim.frames is not None:
        return FrameRange(*anim.frames)
    if anim.time_range is not None:
        t0, t1 = anim.time_range
        a = max(0, int(round(t0 * anim.fps)))
        return FrameRange(a, max(a, int(round(t1 * anim.fps))))
    return FrameRange(0, 0)


def check_pattern(pattern: str | os.PathLike) -> str:
    """The output pattern with one printf integer field (``%d``, ``%04d``); .png or .exr."""
    p = os.fspath(pattern)
    fields = re.findall(r"%(?:%|[0-9]*d)", p)
    if [f for f in fields if f != "%%"] == [] or len([f for f in fields if f != "%%"]) != 1:
        raise AnimateError(f"-o: the output needs one frame-number field like %04d, got {p!r}")
    try:
        name = p % 0
    except (TypeError, ValueError):
        raise AnimateError(f"-o: invalid frame-number pattern {p!r}") from None
    if Path(name).suffix.lower() not in (".png", ".exr"):
        raise AnimateError("-o: frames must be .png or .exr, got "
                           f"{Path(name).suffix or 'no suffix'!r}")
    return p


def frame_path(pattern: str, frame: int) -> Path:
    return Path(pattern % int(frame))


def shutter_times(frame: int, fps: float, shutter: float, n: int, seed: int) -> np.ndarray:
    """The n stratified sample times (seconds) of a frame's open shutter (see above)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(frame), 0x5EC0]))
    xi = rng.random(n)
    return frame / fps + (shutter / fps) * (np.arange(n) + xi) / n


@dataclass(frozen=True)
class AnimateOptions:
    """How to render each frame.  ``overrides`` are load_scene keyword arguments
    (width, height, seed, spp, shading, ...); None values mean "from the scene"."""

    backend: str = "raster"
    shutter: float = 0.0
    aovs: tuple = ()
    bit_depth: int = 8
    overrides: dict = field(default_factory=dict)


@dataclass
class AnimateResult:
    written: list[Path] = field(default_factory=list)
    skipped: list[Path] = field(default_factory=list)
    video: Path | None = None
    unreachable: dict[str, list[int]] = field(default_factory=dict)
    seconds: float = 0.0
    frame_seconds: list[float] = field(default_factory=list)


def _given(overrides: dict) -> dict:
    return {k: v for k, v in overrides.items() if v is not None}


def scene_template(scene, overrides: dict | None = None):
    """The :class:`~cgrender.scene.loader.SceneTemplate` of ``scene``: a scene path is
    parsed and validated once here (with the load_scene ``overrides``); a template is
    used as it is (it already holds its overrides)."""
    from .scene.loader import SceneTemplate, load_template

    if isinstance(scene, SceneTemplate):
        return scene
    return load_template(scene, **_given(overrides or {}))


def ik_warm_starts(scene, frames: list[int], overrides: dict | None = None):
    """Sequential IK pre-pass over frames min(frames)..max(frames), in order.

    ``scene``: a scene path or a :func:`scene_template`.  Returns ``(warm,
    unreachable)``: ``warm[k]`` is the rig state frame k starts its IK from (None for the
    first frame: the rest pose) and ``unreachable`` maps ``"object/handle"`` to the
    frames whose target was out of reach.  ``({}, {})`` when the scene has no IK handle.
    """
    from .animation import rig

    tpl = scene_template(scene, overrides)
    fps = tpl.scene.animation.fps
    if not frames or not rig.has_ik(tpl.scene):
        return {}, {}
    warm: dict[int, object] = {}
    unreachable: dict[str, list[int]] = {}
    state = None
    for k in range(min(frames), max(frames) + 1):
        warm[k] = state
        state, missed = rig.solve_ik(tpl.at(k / fps), state)
        for name in missed:
            unreachable.setdefault(name, []).append(k)
    return warm, unreachable


def _accumulate(total: Film | None, part: Film, weight: float) -> Film:
    if total is None:
        total = Film(part.width, part.height, ())
        total.aovs = {k: (np.full_like(v, np.inf) if k == "Z" else np.zeros_like(v))
                      for k, v in part.aovs.items()}
    total.rgb += part.rgb * np.float32(weight) if weight != 1.0 else part.rgb
    for key in ("albedo", "cost"):      # sums over samples, like colour
        if key in part.aovs:
            total.aovs[key] += part.aovs[key] * np.float32(weight) if weight != 1.0 \
                else part.aovs[key]
    if "Z" in part.aovs:
        nearer = part.aovs["Z"] < total.aovs["Z"]
        total.aovs["Z"][nearer] = part.aovs["Z"][nearer]
        if "N" in part.aovs:
            total.aovs["N"][nearer] = part.aovs["N"][nearer]
    elif "N" in part.aovs:
        # N without Z: keep the first pass's normal where it has one (no depth to compare)
        empty = ~total.aovs["N"].any(axis=2)
        total.aovs["N"][empty] = part.aovs["N"][empty]
    return total


def render_frame(scene, frame: int, options: AnimateOptions, warm_start=None,
                 fps: float | None = None) -> Film:
    """Render frame ``frame`` of the scene (one film), independent of every other frame.

    ``scene``: a scene path (parsed here with ``options.overrides``) or a
    :func:`scene_template` (parsed once for a whole run: only its timed entries are
    evaluated again per frame and per shutter sample).  ``warm_start``: the rig state
    the frame's IK starts from (from :func:`ik_warm_starts`; None: the rest pose).
    ``options.shutter`` > 0 renders with motion blur as described in the module
    docstring.
    """
    from .animation import rig
    from .rendering import render

    tpl = scene_template(scene, options.overrides)
    if fps is None:
        fps = tpl.scene.animation.fps
    aovs = tuple(options.aovs)
    if options.shutter <= 0.0:
        sc = rig.with_warm_start(tpl.at(frame / fps), warm_start)
        return render(sc, backend=options.backend, aovs=aovs)
    base = tpl.at(frame / fps)
    n = base.render.spp
    times = shutter_times(frame, fps, options.shutter, n, base.render.seed)
    total = None
    for i, t in enumerate(times):
        sc = rig.with_warm_start(tpl.at(float(t)), warm_start)
        if options.backend == "trace":
            part = render(sc, backend="trace", aovs=aovs, samples=(i, i + 1))
            total = _accumulate(total, part, 1.0)
        else:
            part = render(sc, backend=options.backend, aovs=aovs)
            total = _accumulate(total, part, 1.0 / n)
    return total


def _check_video(video) -> Path | None:
    if video is None:
        return None
    v = Path(os.path.abspath(os.fspath(video)))
    if v.suffix.lower() not in (".gif", ".mp4"):
        raise AnimateError(f"--video: expected a .gif or .mp4 file, got {v.name!r}")
    if v.suffix.lower() == ".mp4":
        try:
            import imageio  # noqa: F401
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise AnimateError("--video .mp4 needs imageio and imageio-ffmpeg: "
                               "pip install 'cgrender[video]'") from None
    return v


def animate(scene_path, output: str, frames: FrameRange | None = None,
            options: AnimateOptions = AnimateOptions(), resume: bool = False,
            video=None, progress: Callable[[int, int], None] | None = None,
            render_one: Callable | None = None) -> AnimateResult:
    """Render a frame range to ``output`` (a %d pattern), optionally assemble a video.

    progress(done, total) is called after each rendered frame (total = frames to render,
    skipped frames excluded).  ``render_one(scene_path, frame, options, warm_start, fps)
    -> Film`` replaces :func:`render_frame` (a distributed scheduler can plug in here).
    Raises CgrenderError subclasses for user errors, before any frame is rendered.
    """
    from .film import image_io

    t_start = _time.perf_counter()
    if options.backend not in ("raster", "trace"):
        raise AnimateError(f"--backend: expected raster or trace, got {options.backend!r}")
    if not (math.isfinite(options.shutter) and 0.0 <= options.shutter <= 1.0):
        raise AnimateError(f"--shutter: expected a number in [0, 1], got {options.shutter!r}")
    pattern = check_pattern(os.path.abspath(os.fspath(output)))
    video_path = _check_video(video)
    # parsed once for the run; each frame evaluates only what moves
    tpl = scene_template(scene_path, options.overrides)
    fps = tpl.scene.animation.fps
    fr = frames if frames is not None else default_frames(tpl.scene)
    numbers = fr.frames
    paths = [frame_path(pattern, k) for k in numbers]
    if len(set(paths)) != len(paths):
        raise AnimateError(f"-o: the pattern {pattern!r} gives several frames the same file")
    from .core.atomic import check_output
    for p in {paths[0], paths[-1]} | ({video_path} if video_path is not None else set()):
        check_output(p, None, "-o" if p != video_path else "--video")   # before any frame
    warm, unreachable = ik_warm_starts(tpl, numbers)
    result = AnimateResult(unreachable=unreachable)
    todo = [(k, p) for k, p in zip(numbers, paths) if not (resume and p.is_file())]
    result.skipped = [p for k, p in zip(numbers, paths) if resume and p.is_file()]
    # a render_one of the caller's (a cluster) gets the path; ours gets the template
    source = scene_path if render_one is not None else tpl
    render_one = render_one or render_frame
    for done, (k, p) in enumerate(todo, 1):
        t0 = _time.perf_counter()
        film = render_one(source, k, options, warm.get(k), fps)
        film.save(p, bit_depth=options.bit_depth)
        result.frame_seconds.append(_time.perf_counter() - t0)
        result.written.append(p)
        if progress is not None:
            progress(done, len(todo))
    if video_path is not None:
        images = [image_io.quantize(image_io.read_linear(p), 8) for p in paths]
        image_io.write_video(video_path, images, fps)
        result.video = video_path
    result.seconds = _time.perf_counter() - t_start
    return result
