"""The ``animation`` section: frames per second and the frame range to render."""
from __future__ import annotations

from typing import Any

from .. import schema
from ..params import (
    INHERIT,
    Context,
    Param,
    Range,
    Table,
    Value,
    fail,
    fields_of,
    got,
    integer,
    present,
    real_in,
)

__all__ = ["ANIMATION", "animation"]


def _frames(v: Value, key: str, at: Context) -> tuple[int, int]:
    if v.kind != "seq" or len(v.value) != 2:
        fail(v, key, f"expected [first, last] frame numbers, got {got(v)}")
    a, b = (integer(e, f"{key}[{i}]", 0, 10**9) for i, e in enumerate(v.value))
    if b < a:
        fail(v, key, f"the last frame ({b}) is before the first ({a})")
    return a, b


ANIMATION = Table("animation", [
    Param("fps", "number in (0, 1000]", real_in(Range(lo=0.0, hi=1000.0, lo_open=True)),
          INHERIT, "frames per second: frame k is at t = k / fps"),
    Param("frames", "[int ≥ 0, int ≥ first]", _frames, None,
          "the frames `cgrender animate` renders without `--frames` (inclusive)",
          shown="from the keys"),
], defaults=schema.AnimationSettings)


def animation(v: Value | None, time: float,
              span: tuple[float, float] | None) -> schema.AnimationSettings:
    """The ``animation`` section plus the time the scene is evaluated at and the span of
    its keys (None: a static scene).  Its own values cannot be keyframed."""
    values: dict[str, Any] = {"time": time}
    if span is not None:
        values["time_range"] = span
    if not present(v):
        return schema.AnimationSettings(**values)
    f = fields_of(v, "animation", ANIMATION, "animation settings")
    return schema.AnimationSettings(**values, **ANIMATION.read(f, "animation", None),
                                    location=v.loc)
