"""Regression suites: a YAML suite file (or a folder of scenes) -> validated :class:`Suite`.

The format is documented in docs/regress.md.  Like scene files, suite files are read by
:mod:`cgrender.scene.located` (the one importer of :mod:`yaml`) and validated with the
public toolkit of :mod:`cgrender.scene.params`, so every error names
``file:line:col: key.path``.  The render options a suite may set are the keys of the
``render`` table (:data:`cgrender.scene.sections.render.RENDER`) that ``load_scene``
takes as overrides (minus ``output``), checked by the same table.  Scene files
themselves are only checked to exist here; :func:`cgrender.regress.run_suite` loads them
all before rendering anything.
"""
from __future__ import annotations

import inspect
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import Location, SceneError
from . import loader
from . import params as P
from .located import parse, read_text
from .sections.render import RENDER

BACKENDS = ("raster", "trace")
REF_SUFFIXES = (".png", ".exr")

# Without any tolerance the comparison is `cgrender compare`'s default.
DEFAULT_TOLERANCE = {"min_psnr": 40.0}

# render keys a suite may override: those load_scene takes as overrides, except output
# (the suite's business)
_OVERRIDES = set(inspect.signature(loader.load_scene).parameters)
OPTION_KEYS = tuple(k for k in RENDER if k in _OVERRIDES and k != "output")

_TOLERANCE_FIELDS = {
    "min_psnr": lambda v, k: P.real(v, k),
    "max_abs": lambda v, k: P.real(v, k, P.NONNEG),
    "max_frac": lambda v, k: P.real(v, k, P.UNIT),
    "threshold": lambda v, k: P.real(v, k, P.UNIT),
}
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
_TOP_KEYS = ("name", "refs", "defaults", "scenes")
_DEFAULT_KEYS = ("backend", "options", "tolerance", "bit_depth")
_CASE_KEYS = ("scene", "name", "backend", "options", "tolerance", "reference", "bit_depth")


@dataclass(frozen=True)
class Case:
    """One scene of a suite.

    name: unique, ``[A-Za-z0-9][A-Za-z0-9._-]*`` (used for file names and ``--only``);
    scene: absolute path of the scene file; backend: raster | trace; options: render
    overrides passed to :func:`cgrender.load_scene`; tolerance: keyword arguments of
    :func:`cgrender.film.compare.within_tolerance` plus ``threshold``; reference: absolute
    path of the reference image (.png or .exr; it may not exist yet); bit_depth: of the
    PNG written for the new render.
    """

    name: str
    scene: Path
    backend: str = "raster"
    options: dict = field(default_factory=dict)
    tolerance: dict = field(default_factory=lambda: dict(DEFAULT_TOLERANCE))
    reference: Path | None = None
    bit_depth: int = 8
    location: Location | None = None


@dataclass(frozen=True)
class Suite:
    name: str
    path: Path                    # the suite file, or the folder of scenes
    cases: tuple[Case, ...]


def _tolerance(v, key: str) -> dict:
    fields = P.fields_of(v, key, _TOLERANCE_FIELDS, "a tolerance")
    return {k: _TOLERANCE_FIELDS[k](val, P.join(key, k)) for k, val in fields.items()}


def _options(v, key: str) -> dict:
    fields = P.fields_of(v, key, OPTION_KEYS, "render options")
    return RENDER.read(fields, key, P.Context())


def _bit_depth(v, key: str) -> int:
    x = v.value if v.kind == "scalar" else None
    if x not in (8, 16) or isinstance(x, bool):
        P.fail(v, key, f"expected 8 or 16, got {P.got(v)}")
    return x


def _name(v, key: str) -> str:
    s = P.string(v, key)
    if not _NAME.fullmatch(s):
        P.fail(v, key, f"a scene name may hold letters, digits, '.', '_' and '-' "
                        f"(starting with a letter or digit), got {s!r}")
    return s


def _reference_for(refs: Path, name: str) -> Path:
    """``refs/NAME.png`` if it exists, else ``refs/NAME.exr`` if that does, else the .png."""
    for suffix in REF_SUFFIXES:
        p = refs / f"{name}{suffix}"
        if p.is_file():
            return p
    return refs / f"{name}.png"


def load_suite(path: str | os.PathLike, backend: str = "raster") -> Suite:
    """Read a suite file, or collect a folder of scenes (see docs/regress.md).

    Folder: every ``*.yaml`` directly inside is a scene named after its stem, rendered
    with ``backend`` and the default tolerance, referenced by ``refs/NAME.png`` (or
    ``.exr``) beside it.  Raises :class:`SceneError` for anything malformed, a missing
    scene file, a duplicate name or a reference with an unsupported suffix.
    """
    shown = str(path)
    p = Path(os.path.abspath(os.fspath(path)))
    if p.is_dir():
        return _folder_suite(p, shown, backend)
    root = parse(read_text(p, shown), shown)
    if root is None:
        raise SceneError("the suite file is empty", location=Location(shown, 1, 1))
    if root.kind != "map":
        P.fail(root, None, f"a suite must be a mapping with the keys {', '.join(_TOP_KEYS)}; "
                            f"got {P.got(root)}")
    top = P.fields_of(root, "", _TOP_KEYS, "a suite")
    base = str(p.parent)
    name = _name(top["name"], "name") if "name" in top else p.stem
    refs = P.path_of(top["refs"], "refs", base) if "refs" in top else p.parent / "refs"
    defaults: dict[str, Any] = {"backend": "raster", "options": {},
                                "tolerance": dict(DEFAULT_TOLERANCE), "bit_depth": 8}
    if P.present(top.get("defaults")):
        d = P.fields_of(top["defaults"], "defaults", _DEFAULT_KEYS, "suite defaults")
        if "backend" in d:
            defaults["backend"] = P.choice(d["backend"], "defaults.backend", BACKENDS)
        if "options" in d:
            defaults["options"] = _options(d["options"], "defaults.options")
        if "tolerance" in d:
            defaults["tolerance"] = _tolerance(d["tolerance"], "defaults.tolerance")
        if "bit_depth" in d:
            defaults["bit_depth"] = _bit_depth(d["bit_depth"], "defaults.bit_depth")
    if "scenes" not in top:
        P.fail(root, "scenes", "missing required key 'scenes' (a list of scenes)")
    sv = top["scenes"]
    if sv.kind != "seq" or not sv.value:
        P.fail(sv, "scenes", f"expected a non-empty list of scenes, got {P.got(sv)}")
    cases: list[Case] = []
    seen: dict[str, Location | None] = {}
    for i, cv in enumerate(sv.value):
        key = f"scenes[{i}]"
        c = P.fields_of(cv, key, _CASE_KEYS, "a suite scene")
        P.require(c, ("scene",), cv, key, "a suite scene")
        scene = P.existing_file(c["scene"], key + ".scene", base, "scene file")
        cname = _name(c["name"], key + ".name") if "name" in c else scene.stem
        if cname in seen:
            P.fail(c.get("name", c["scene"]), key + ".name",
                    f"duplicate scene name {cname!r} (first at {seen[cname]}); give each "
                    "scene a unique 'name'")
        seen[cname] = cv.loc
        tolerance = dict(defaults["tolerance"])
        if "tolerance" in c:
            tolerance.update(_tolerance(c["tolerance"], key + ".tolerance"))
        options = dict(defaults["options"])
        if "options" in c:
            options.update(_options(c["options"], key + ".options"))
        if "reference" in c:
            ref = P.path_of(c["reference"], key + ".reference", base)
            if ref.suffix.lower() not in REF_SUFFIXES:
                P.fail(c["reference"], key + ".reference",
                        f"a reference must be a .png or .exr file, got {ref.name!r}")
        else:
            ref = _reference_for(refs, cname)
        cases.append(Case(
            name=cname, scene=scene,
            backend=P.choice(c["backend"], key + ".backend", BACKENDS) if "backend" in c
            else defaults["backend"],
            options=options, tolerance=tolerance, reference=ref,
            bit_depth=_bit_depth(c["bit_depth"], key + ".bit_depth") if "bit_depth" in c
            else defaults["bit_depth"],
            location=cv.loc))
    return Suite(name=name, path=p, cases=tuple(cases))


def _folder_suite(folder: Path, shown: str, backend: str) -> Suite:
    if backend not in BACKENDS:
        raise SceneError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    scenes = sorted(q for q in folder.glob("*.yaml") if q.is_file())
    if not scenes:
        raise SceneError(f"{shown}: no scene files (*.yaml) in this folder")
    refs = folder / "refs"
    cases = []
    for scene in scenes:
        if not _NAME.fullmatch(scene.stem):
            raise SceneError(f"{scene}: the file name cannot be a scene name (letters, digits, "
                             "'.', '_' and '-')")
        cases.append(Case(name=scene.stem, scene=scene, backend=backend,
                          reference=_reference_for(refs, scene.stem)))
    return Suite(name=folder.name, path=folder, cases=tuple(cases))
