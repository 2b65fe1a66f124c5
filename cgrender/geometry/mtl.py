"""Wavefront MTL material libraries -> :class:`~cgrender.geometry.file_material.FileMaterial`.

Statements (after ``newmtl name``; anything else in the file is ignored):

==========================  ==================================================================
``Ka`` / ``Kd`` / ``Ks``    ambient / diffuse / specular colour (3 numbers, or 1 for grey)
``Ke``                      emitted radiance -> ``ke``
``Ns``                      specular exponent -> ``shininess``
``d`` / ``Tr``              opacity d (``Tr`` = 1 - d; ``d`` wins when both are given): a
                            cut-out, ``alpha = d x map_d`` with cutoff 0.5 (illum 0-3, 5)
``Ni``                      index of refraction -> ``ior``
``Tf``                      transmission filter colour (used with illum 4, 6, 7)
``illum``                   3: ``reflectance = Ks`` (mirror in the tracer); 4, 6, 7:
                            ``reflectance = Ks`` and ``transmission = Tf`` (default 1 1 1)
                            with ``ior = Ni``: glass, and ``d`` is then not a cut-out
``map_Kd`` / ``map_Ks``     colour textures (sRGB); ``map_Ke`` emission texture (sRGB)
``map_Bump`` / ``bump``     height map (red channel), ``-bm b`` -> bump strength b
``norm``                    tangent-space normal map (linear)
``map_d``                   cut-out mask (red channel, or ``-imfchan r|g|b``)
==========================  ==================================================================

Texture options: ``-s u [v]`` and ``-o u [v]`` (uv' = uv * s + o), ``-clamp on`` (wrap
clamp), ``-bm``, ``-imfchan``; the others of the specification (``-blendu``, ``-boost``,
``-mm``, ``-t``, ``-texres``, ``-cc``, ``-type``) are read and ignored.  The rest of the
statement is the file name, which may contain spaces.

Texture paths are relative to the MTL file.  A path written with Windows separators
(``.\\tex\\a.png``) or in a different letter case than the file on disk is found, with a
warning; a missing texture is a warning naming it and the material keeps its constant
colour.  A statement with a missing or unparsable number is a MeshError naming
``file:line``.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..errors import MeshError
from .file_material import FileMaterial, FileTexture

# option -> number of arguments (None: 1 to 3 numbers)
_OPTIONS = {"-s": None, "-o": None, "-t": None, "-bm": 1, "-boost": 1, "-mm": 2,
            "-texres": 1, "-clamp": 1, "-blendu": 1, "-blendv": 1, "-cc": 1, "-imfchan": 1,
            "-type": 1}
_MAPS = {"map_kd": ("kd_map", "srgb"), "map_ks": ("ks_map", "srgb"),
         "map_ke": ("ke_map", "srgb"), "map_bump": ("bump_map", "linear"),
         "bump": ("bump_map", "linear"), "norm": ("normal_map", "linear"),
         "map_d": ("alpha_map", "linear")}
_COLORS = {"ka": "ka", "kd": "kd", "ks": "ks", "ke": "ke", "tf": "tf"}
_CHANNELS = {"r": "red", "g": "green", "b": "blue", "m": "red", "l": "red", "z": "red"}


def _number(tok: str) -> float | None:
    try:
        return float(tok)
    except ValueError:
        return None


def find_file(base: Path, name: str, warnings: list[str], what: str) -> Path | None:
    """``name`` relative to ``base`` (a folder), tolerating Windows separators and a
    different letter case (each with a warning); None when not found."""
    fixed = name.replace("\\", "/")
    direct = Path(fixed) if os.path.isabs(fixed) else base / fixed
    if direct.is_file():
        if fixed != name:
            warnings.append(f"{what} {name!r} uses Windows separators; found {direct}")
        return direct
    # walk component by component, matching names case-insensitively
    parts = Path(fixed).parts if os.path.isabs(fixed) else (*base.parts, *Path(fixed).parts)
    here = Path(parts[0])
    for part in parts[1:]:
        if part in (".", ""):
            continue
        nxt = here / part
        if not nxt.exists():
            try:
                match = [e for e in os.listdir(here) if e.lower() == part.lower()]
            except OSError:
                return None
            if not match:
                return None
            nxt = here / match[0]
        here = nxt
    if here.is_file():
        warnings.append(f"{what} {name!r} was found as {here} (different letter case"
                        f"{' or Windows separators' if fixed != name else ''})")
        return here
    return None


def read_mtl(path: Path, warnings: list[str]) -> dict[str, FileMaterial]:
    """Materials of an MTL file by name (see the module docstring)."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8", errors="replace")
    except OSError as e:
        raise MeshError(f"material file {p}: cannot read ({e.strerror or e})") from None

    out: dict[str, FileMaterial] = {}
    cur: dict | None = None

    def fail(line_no: int, reason: str) -> MeshError:
        return MeshError(f"material file {p}:{line_no}: {reason}")

    def close():
        if cur is not None:
            out[cur["name"]] = _finish(cur)

    for line_no, raw in enumerate(text.split("\n"), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        head = parts[0].lower()
        if head == "newmtl":
            close()
            name = line.split(None, 1)[1].strip() if len(parts) > 1 else ""
            cur = {"name": name, "source": f"{p}:{line_no}", "line": line_no}
            continue
        if cur is None:
            if head in _COLORS or head in _MAPS or head in ("ns", "d", "tr", "ni", "illum"):
                raise fail(line_no, f"{parts[0]!r} before any 'newmtl'")
            continue
        if head in _COLORS:
            args = parts[1:]
            if args and args[0].lower() in ("spectral", "xyz"):
                warnings.append(f"{p}:{line_no}: {parts[0]} {args[0]} colours are not "
                                "supported; ignored")
                continue
            vals = [_number(a) for a in args]
            if len(vals) not in (1, 3) or any(v is None for v in vals):
                raise fail(line_no, f"{parts[0]} needs 3 numbers (or 1 for grey), got "
                                    f"{' '.join(args) or 'nothing'!r}")
            if any(v < 0 for v in vals):
                raise fail(line_no, f"{parts[0]} values must be >= 0, got {' '.join(args)!r}")
            cur[_COLORS[head]] = tuple(vals * 3 if len(vals) == 1 else vals)
        elif head in ("ns", "d", "tr", "ni", "illum"):
            v = _number(parts[1]) if len(parts) == 2 else None
            if v is None:
                raise fail(line_no, f"{parts[0]} needs one number, got "
                                    f"{' '.join(parts[1:]) or 'nothing'!r}")
            if head in ("d", "tr") and not 0.0 <= v <= 1.0:
                raise fail(line_no, f"{parts[0]} must be in [0, 1], got {parts[1]}")
            if head == "ni" and v <= 0:
                raise fail(line_no, f"Ni must be > 0, got {parts[1]}")
            if head == "ns" and v < 0:
                raise fail(line_no, f"Ns must be >= 0, got {parts[1]}")
            cur[head] = v
        elif head in _MAPS:
            slot, colorspace = _MAPS[head]
            tex = _texture(p, line_no, parts, colorspace, warnings, fail, cur["name"])
            if tex is not None:
                cur[slot] = tex
    close()
    return out


def _texture(p: Path, line_no: int, parts: list[str], colorspace: str, warnings, fail,
             material: str) -> FileTexture | None:
    opts: dict[str, list[str]] = {}
    i = 1
    while i < len(parts) and parts[i].lower() in _OPTIONS:
        o = parts[i].lower()
        n = _OPTIONS[o]
        args = []
        i += 1
        if n is None:
            while i < len(parts) and len(args) < 3 and _number(parts[i]) is not None:
                args.append(parts[i])
                i += 1
            if not args:
                raise fail(line_no, f"option {o} needs 1 to 3 numbers")
        else:
            args = parts[i:i + n]
            i += n
            if len(args) < n:
                raise fail(line_no, f"option {o} needs {n} argument(s)")
        opts[o] = args
    name = " ".join(parts[i:])
    if not name:
        raise fail(line_no, f"{parts[0]} needs a file name")

    def nums(o, default):
        if o not in opts:
            return default
        vals = [float(a) for a in opts[o]]
        return (vals[0], vals[1] if len(vals) > 1 else (vals[0] if o == "-s" else 0.0))

    try:
        strength = float(opts["-bm"][0]) if "-bm" in opts else 1.0
    except ValueError:
        raise fail(line_no, f"option -bm needs a number, got {opts['-bm'][0]!r}") from None
    clamp = opts.get("-clamp", ["off"])[0].lower()
    if clamp not in ("on", "off"):
        raise fail(line_no, f"option -clamp takes on or off, got {clamp!r}")
    channel = "rgb"
    if parts[0].lower() in ("map_d", "map_bump", "bump"):
        chan = opts.get("-imfchan", ["m"])[0].lower()
        if chan not in _CHANNELS:
            raise fail(line_no, f"option -imfchan takes r, g, b, m, l or z, got {chan!r}")
        channel = _CHANNELS[chan]
    found = find_file(p.parent, name, warnings, f"{p}:{line_no}: texture")
    if found is None:
        warnings.append(f"{p}:{line_no}: texture file not found: {name!r} (material "
                        f"{material!r} uses its constant colour instead)")
        return None
    return FileTexture(path=found, colorspace=colorspace, channel=channel,
                       wrap="clamp" if clamp == "on" else "repeat",
                       uv_scale=nums("-s", (1.0, 1.0)), uv_offset=nums("-o", (0.0, 0.0)),
                       strength=strength)


def _finish(c: dict) -> FileMaterial:
    illum = int(c.get("illum", 2))
    ks = c.get("ks", (0.0, 0.0, 0.0))
    clamp01 = lambda x: tuple(min(max(float(v), 0.0), 1.0) for v in x)     # noqa: E731
    notes = []
    glass = illum in (4, 6, 7)
    if "d" in c:
        alpha = c["d"]
    elif "tr" in c:
        alpha = 1.0 - c["tr"]
    else:
        alpha = 1.0
    reflectance = (0.0, 0.0, 0.0)
    transmission = (0.0, 0.0, 0.0)
    if illum == 3 or glass:
        reflectance = clamp01(ks)
        notes.append(f"illum {illum}: reflectance = Ks")
    if glass:
        transmission = clamp01(c.get("tf", (1.0, 1.0, 1.0)))
        notes.append(f"illum {illum}: transmission = Tf, ior = Ni")
        alpha = 1.0
    cutout = not glass and (alpha < 1.0 or "alpha_map" in c)
    if cutout:
        notes.append(f"d = {alpha:g}{' x map_d' if 'alpha_map' in c else ''}: cut-out at 0.5")
    return FileMaterial(
        name=c["name"], ka=c.get("ka", (0.0, 0.0, 0.0)), kd=c.get("kd", (0.8, 0.8, 0.8)),
        ks=ks, shininess=float(c.get("ns", 32.0)), ke=c.get("ke", (0.0, 0.0, 0.0)),
        reflectance=reflectance, transmission=transmission, ior=float(c.get("ni", 1.5)),
        alpha=float(alpha) if cutout else 1.0, alpha_cutoff=0.5 if cutout else 0.0,
        kd_map=c.get("kd_map"), ks_map=c.get("ks_map"), bump_map=c.get("bump_map"),
        normal_map=c.get("normal_map"), alpha_map=c.get("alpha_map") if not glass else None,
        ke_map=c.get("ke_map"), source=c["source"], notes=tuple(notes))
