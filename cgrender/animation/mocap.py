"""BVH motion-capture files: reading, writing, playback, resampling, scale and root motion.

("BVH" here is the Biovision Hierarchy file format, not the ray-tracing acceleration
structure in :mod:`cgrender.accel.bvh`.)

File format
-----------
::

    HIERARCHY
    ROOT Hips
    {
        OFFSET 0 0 0
        CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
        JOINT Chest
        {
            OFFSET 0 5.2 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {
                OFFSET 0 3 0
            }
        }
    }
    MOTION
    Frames: 2
    Frame Time: 0.0333333
    <one line per frame: every joint's channel values, in file order>

Each ROOT/JOINT block holds one OFFSET (3 numbers) and one CHANNELS line (a count 0..6
and that many distinct names among Xposition Yposition Zposition Xrotation Yrotation
Zrotation, case-insensitive), in either order, then child JOINTs and End Sites.
Several ROOTs are allowed (each gets parent -1).  Angles are in degrees, positions in the
file's units (nothing is converted).

Semantics
---------
For a joint whose channels list rotations about axes c1, c2, c3 (in that order among the
rotation channels, whatever position channels sit between them)::

    R     = R_c1(v_c1) @ R_c2(v_c2) @ R_c3(v_c3)          (column vectors; c1 outermost)
    t_a   = {a}position      if the joint has an {a}position channel     (a = X, Y, Z)
            OFFSET_a         otherwise
    local = T(t) @ R
    world = world_parent @ local

i.e. an intrinsic Euler rotation with ``order = 'c1c2c3'`` in
:func:`.quaternion.from_euler`; missing rotation channels are 0.  **Position channels
replace the OFFSET, they are not added to it**, for the root as for any other joint: in a
file where every joint has six channels, a non-root joint's position channels hold its
bone vector (usually equal to its OFFSET), and a root whose OFFSET is not zero carries its
absolute position in its channels.  This is how Blender's importer (the root's location
is its channels; the OFFSET only places the rest pose) and bvhio read files.  CMU-style
files (the root has position channels and a zero OFFSET, every other joint rotations
only) come out the same under either reading.  The older reading of this module,
``OFFSET + channels``, is still available as ``position_channels='add'`` on
:func:`load` / :func:`loads` / :class:`Motion`; it doubles every bone of a six-channel
file and lifts a root with a nonzero OFFSET by that OFFSET.

The OFFSETs are the rest pose (:meth:`.skeleton.Skeleton.from_motion`, skin binding).
Frame ``k`` (0-based, the k-th line after ``Frame Time:``) is at time ``k * frame_time``
seconds.

Errors
------
Malformed files raise :class:`cgrender.errors.MocapError` whose message starts with
``path:line:`` (1-based line): unknown keywords or channel names, a CHANNELS count that
does not match the names on its line, a missing or repeated OFFSET/CHANNELS, unbalanced
braces, a bad Frames/Frame Time header, a motion line with the wrong number of values,
a value that is not a finite number, or fewer (or more) motion lines than ``Frames:``.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..core.atomic import write_atomic
from ..errors import Location, MocapError
from . import quaternion as Q
from .skeleton import forward_kinematics

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_LOOKUP = {c.lower(): c for c in CHANNEL_NAMES}
ROOT_MOTION_MODES = ("keep", "remove_horizontal", "remove")
POSITION_CHANNEL_MODES = ("replace", "add")


# --------------------------------------------------------------------------- Motion


class Motion:
    """A skeleton and its channel data, as read from a BVH file.

    Attributes
    ----------
    joint_names : list of J names in file order (End Sites excluded).
    parents : (J,) int64, -1 for a root; topologically ordered (``parents[j] < j``).
    offsets : (J, 3) float64 rest offsets in the parent's frame (file units).
    channels : list of J tuples of channel names (canonical spelling, file order).
    channel_start : (J,) int64, column in ``data`` of each joint's first channel.
    rotation_orders : list of J strings, the joint's rotation channels as lowercase
        axis letters in file order (``'zyx'`` for "Zrotation Yrotation Xrotation";
        ``''`` if it has none): the intrinsic order of :func:`.quaternion.from_euler`.
    data : (F, C) float64, the raw channel values (degrees and file units).
    frame_time : seconds per frame (> 0); ``fps = 1 / frame_time``.
    frame_count : F.
    end_site_parents : (E,) int64 joint index of each End Site.
    end_site_offsets : (E, 3) float64 End Site offsets in that joint's frame.
    source : the file path (or ``"<string>"``).
    position_channels : ``'replace'`` (default: a position channel replaces that axis of
        the OFFSET) or ``'add'`` (the older ``OFFSET + channel`` reading); see the module
        docstring.
    """

    def __init__(self, joint_names, parents, offsets, channels, data, frame_time,
                 end_site_parents=(), end_site_offsets=(), source="<motion>",
                 position_channels="replace"):
        if position_channels not in POSITION_CHANNEL_MODES:
            raise ValueError("position_channels must be one of "
                             f"{', '.join(POSITION_CHANNEL_MODES)}, got {position_channels!r}")
        self.position_channels = position_channels
        self.joint_names = list(joint_names)
        self.parents = np.asarray(parents, dtype=np.int64).reshape(-1)
        self.offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
        self.channels = [tuple(c) for c in channels]
        j = len(self.joint_names)
        if self.parents.shape != (j,) or self.offsets.shape != (j, 3) or len(self.channels) != j:
            raise ValueError("joint_names, parents, offsets and channels disagree in length")
        counts = np.array([len(c) for c in self.channels], dtype=np.int64)
        self.channel_start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        c = int(counts.sum())
        self.data = np.asarray(data, dtype=np.float64).reshape(-1, c)
        self.frame_time = float(frame_time)
        if not self.frame_time > 0:
            raise ValueError(f"frame_time must be > 0, got {frame_time}")
        self.end_site_parents = np.asarray(end_site_parents, dtype=np.int64).reshape(-1)
        self.end_site_offsets = np.asarray(end_site_offsets, dtype=np.float64).reshape(-1, 3)
        self.source = str(source)
        self.rotation_orders = ["".join(ch[0].lower() for ch in chans if ch.endswith("rotation"))
                                for chans in self.channels]
        self._rot = None
        self._trans = None

    # ----------------------------------------------------------------- basic facts

    @property
    def frame_count(self) -> int:
        return int(self.data.shape[0])

    @property
    def joint_count(self) -> int:
        return len(self.joint_names)

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Time of the last frame, ``(F - 1) * frame_time`` seconds."""
        return max(self.frame_count - 1, 0) * self.frame_time

    def joint_index(self, name: str) -> int:
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"{self.source}: no joint named {name!r}") from None

    def channel_column(self, joint, channel: str) -> int | None:
        """Column in ``data`` of a joint's channel (e.g. ``'Yposition'``), or None."""
        j = self.joint_index(joint) if isinstance(joint, str) else int(joint)
        ch = _CHANNEL_LOOKUP.get(channel.lower(), channel)
        if ch not in self.channels[j]:
            return None
        return int(self.channel_start[j] + self.channels[j].index(ch))

    def __repr__(self) -> str:
        return (f"Motion({self.source!r}, {self.joint_count} joints, {self.frame_count} frames "
                f"at {self.fps:.6g} fps)")

    # ----------------------------------------------------------------- local pose

    def _derive(self):
        f, j = self.frame_count, self.joint_count
        rot = np.empty((f, j, 4))
        trans = np.broadcast_to(self.offsets, (f, j, 3)).copy()
        for k, chans in enumerate(self.channels):
            s = self.channel_start[k]
            rcols = [s + i for i, ch in enumerate(chans) if ch.endswith("rotation")]
            if rcols:
                rot[:, k] = Q.from_euler(self.data[:, rcols], self.rotation_orders[k], degrees=True)
            else:
                rot[:, k] = Q.identity()
            for i, ch in enumerate(chans):
                if ch.endswith("position"):
                    axis = "XYZ".index(ch[0])
                    if self.position_channels == "add":
                        trans[:, k, axis] += self.data[:, s + i]
                    else:       # the channel is the translation on that axis
                        trans[:, k, axis] = self.data[:, s + i]
        self._rot, self._trans = rot, trans

    def _frames(self, frame):
        if frame is None:
            return slice(None)
        k = int(frame)
        if k != frame or not -self.frame_count <= k < self.frame_count:
            raise IndexError(f"frame {frame} out of range 0..{self.frame_count - 1}")
        return k

    def local_rotations(self, frame=None) -> np.ndarray:
        """Local rotation quaternions: ``(J, 4)`` for one frame, ``(F, J, 4)`` for None."""
        if self._rot is None:
            self._derive()
        return self._rot[self._frames(frame)].copy()

    def local_translations(self, frame=None) -> np.ndarray:
        """Local translation per joint, ``(J, 3)`` or ``(F, J, 3)`` for None: each axis is
        the joint's position channel where it has one, its OFFSET otherwise (with
        ``position_channels='add'``: OFFSET + channel)."""
        if self._trans is None:
            self._derive()
        return self._trans[self._frames(frame)].copy()

    def root_translation(self, frame=None) -> np.ndarray:
        """The root (joint 0)'s displacement from its OFFSET, ``(3,)`` (or ``(F, 3)``):
        ``local_translations[0] - offsets[0]`` (the position channels minus the OFFSET,
        0 on axes without a channel).

        This is the ``root_translation`` of :meth:`.skeleton.Skeleton.fk`: the root's world
        origin is ``offsets[0] + root_translation``.
        """
        return self.local_translations(frame)[..., 0, :] - self.offsets[0]

    # ----------------------------------------------------------------- world pose

    def world_transforms(self, frame=None) -> np.ndarray:
        """World matrices ``(J, 4, 4)`` (or ``(F, J, 4, 4)`` for None), file units."""
        return forward_kinematics(self.parents, self.local_rotations(frame),
                                  self.local_translations(frame))

    def world_positions(self, frame=None) -> np.ndarray:
        """World joint positions ``(J, 3)`` at ``frame`` (0 = first motion line), file units;
        ``(F, J, 3)`` for ``frame=None``."""
        return self.world_transforms(frame)[..., :3, 3].copy()

    def end_site_positions(self, frame=None) -> np.ndarray:
        """World End Site positions ``(E, 3)`` (or ``(F, E, 3)``)."""
        w = self.world_transforms(frame)
        m = w[..., self.end_site_parents, :, :]
        return np.einsum("...ij,...j->...i", m[..., :3, :3], self.end_site_offsets) + m[..., :3, 3]

    # ----------------------------------------------------------------- time

    def _sample_index(self, time, loop: bool):
        s = float(time) / self.frame_time
        last = self.frame_count - 1
        if loop and last > 0:
            s = s % last
        s = min(max(s, 0.0), float(last))
        i0 = min(int(np.floor(s)), max(last - 1, 0))
        return i0, min(i0 + 1, last), s - i0

    def pose_at(self, time: float, loop: bool = False):
        """``(local_rotations (J, 4), local_translations (J, 3))`` at ``time`` seconds.

        Between frames ``k = floor(time / frame_time)`` and ``k + 1``: rotations by slerp,
        translations linearly.  Times outside ``[0, duration]`` clamp to the ends, or wrap
        modulo ``duration`` with ``loop=True`` (frame F-1 is then treated as frame 0 again,
        which suits cyclic clips).
        """
        if self._rot is None:
            self._derive()
        i0, i1, a = self._sample_index(time, loop)
        rot = Q.slerp(self._rot[i0], self._rot[i1], a)
        trans = (1.0 - a) * self._trans[i0] + a * self._trans[i1]
        return rot, trans

    def world_transforms_at(self, time: float, loop: bool = False) -> np.ndarray:
        """World matrices ``(J, 4, 4)`` of :meth:`pose_at`."""
        rot, trans = self.pose_at(time, loop)
        return forward_kinematics(self.parents, rot, trans)

    def world_positions_at(self, time: float, loop: bool = False) -> np.ndarray:
        return self.world_transforms_at(time, loop)[:, :3, 3].copy()

    def resample(self, fps: float | None = None, *, frame_time: float | None = None) -> "Motion":
        """A new Motion at another frame rate covering the same time span.

        New frame k is at ``t = k * new_frame_time``, ``k = 0 .. floor(duration /
        new_frame_time + 1e-9)``, sampled like :meth:`pose_at`: joints with three distinct
        rotation channels are slerped and written back as Euler angles in their own order
        (each angle shifted by a multiple of 360 to the one nearest the source frame's, so
        curves stay smooth); other rotation channels and all position channels are
        interpolated linearly.
        """
        if (fps is None) == (frame_time is None):
            raise ValueError("give exactly one of fps or frame_time")
        dt = float(frame_time) if frame_time is not None else 1.0 / float(fps)
        if not dt > 0:
            raise ValueError("the new frame rate must be > 0")
        if self._rot is None:
            self._derive()
        n = int(np.floor(self.duration / dt + 1e-9)) + 1
        s = np.minimum(np.arange(n) * dt / self.frame_time, self.frame_count - 1)
        i0 = np.minimum(np.floor(s).astype(np.int64), max(self.frame_count - 2, 0))
        i1 = np.minimum(i0 + 1, self.frame_count - 1)
        a = (s - i0)[:, None]
        data = (1.0 - a) * self.data[i0] + a * self.data[i1]
        for k, chans in enumerate(self.channels):
            order = self.rotation_orders[k]
            if len(order) != 3 or len(set(order)) != 3:
                continue
            q = Q.slerp(self._rot[i0, k], self._rot[i1, k], a[:, 0])
            ang = Q.to_euler(q, order, degrees=True)
            cols = [self.channel_start[k] + i for i, ch in enumerate(chans)
                    if ch.endswith("rotation")]
            near = self.data[i0][:, cols]
            data[:, cols] = ang + 360.0 * np.round((near - ang) / 360.0)
        return self._replace(data=data, frame_time=dt)

    def trimmed(self, start: int = 0, stop: int | None = None, step: int = 1) -> "Motion":
        """Frames ``start:stop:step`` as a new Motion (frame_time multiplied by step)."""
        data = self.data[start:stop:step]
        if len(data) == 0:
            raise ValueError("trimmed motion would have no frames")
        return self._replace(data=data, frame_time=self.frame_time * step)

    # ----------------------------------------------------------------- options

    def scaled(self, factor: float) -> "Motion":
        """Offsets, End Site offsets and position channels multiplied by ``factor`` (e.g.
        0.056444 for CMU's units to metres); rotations are unchanged."""
        factor = float(factor)
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"scale must be a positive number, got {factor}")
        data = self.data.copy()
        for k, chans in enumerate(self.channels):
            for i, ch in enumerate(chans):
                if ch.endswith("position"):
                    data[:, self.channel_start[k] + i] *= factor
        return self._replace(offsets=self.offsets * factor, data=data,
                             end_site_offsets=self.end_site_offsets * factor)

    def with_root_motion(self, mode: str = "keep") -> "Motion":
        """Root translation option (the world is y-up, so x and z are horizontal).

        ``'keep'``: unchanged.  ``'remove_horizontal'``: the root's Xposition and Zposition
        channels are held at their frame-0 values for every frame (the figure moves in
        place: walking on a treadmill, keeping its height changes).  ``'remove'``: all
        three root position channels held at frame 0.
        """
        if mode not in ROOT_MOTION_MODES:
            raise ValueError(f"root motion mode must be one of {', '.join(ROOT_MOTION_MODES)}, "
                             f"got {mode!r}")
        if mode == "keep":
            return self._replace()
        axes = "XZ" if mode == "remove_horizontal" else "XYZ"
        data = self.data.copy()
        roots = np.flatnonzero(self.parents < 0)
        for r in roots:
            for ax in axes:
                col = self.channel_column(int(r), ax + "position")
                if col is not None:
                    data[:, col] = data[0, col]
        return self._replace(data=data)

    def _replace(self, **kw) -> "Motion":
        args = dict(joint_names=self.joint_names, parents=self.parents, offsets=self.offsets,
                    channels=self.channels, data=self.data, frame_time=self.frame_time,
                    end_site_parents=self.end_site_parents, end_site_offsets=self.end_site_offsets,
                    source=self.source, position_channels=self.position_channels)
        args.update(kw)
        return Motion(**{k: (v.copy() if isinstance(v, np.ndarray) else v)
                         for k, v in args.items()})


# --------------------------------------------------------------------------- reading


class _Tokens:
    """Whitespace-separated tokens of the HIERARCHY part with their 1-based line numbers."""

    def __init__(self, lines, source):
        self.items = []          # (text, line)
        self.source = source
        self.pos = 0
        self.motion_line = None
        for n, line in enumerate(lines, start=1):
            parts = line.split()
            if parts and parts[0] == "MOTION":
                self.motion_line = n
                break
            # braces may touch names: "ROOT Hips{" / "}}"
            for p in re.findall(r"[{}]|[^\s{}]+", line):
                self.items.append((p, n))
        self.last_line = len(lines)

    def error(self, line, msg) -> MocapError:
        return MocapError(msg, location=Location(self.source, line, 1))

    def peek(self):
        if self.pos < len(self.items):
            return self.items[self.pos]
        return None, self.motion_line or self.last_line

    def next(self, what):
        tok, line = self.peek()
        if tok is None:
            raise self.error(line, f"file ends inside HIERARCHY, expected {what}")
        self.pos += 1
        return tok, line

    def rest_of_line(self, line):
        out = []
        while (self.pos < len(self.items) and self.items[self.pos][1] == line
               and self.items[self.pos][0] not in "{}"):
            out.append(self.items[self.pos][0])
            self.pos += 1
        return out

    def number(self, what):
        tok, line = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            raise self.error(line, f"{what}: {tok!r} is not a number") from None
        if not np.isfinite(v):
            raise self.error(line, f"{what}: {tok!r} is not a finite number")
        return v


def _parse_hierarchy(tk: _Tokens):
    names, parents, offsets, channels, ends = [], [], [], [], []

    def block(kind, name_line, parent):
        name = " ".join(tk.rest_of_line(name_line))
        if not name:
            raise tk.error(name_line, f"{kind} without a name")
        if name in names:
            raise tk.error(name_line, f"joint name {name!r} is used twice")
        tok, line = tk.next("'{'")
        if tok != "{":
            raise tk.error(line, f"expected '{{' after {kind} {name}, got {tok!r}")
        index = len(names)
        names.append(name)
        parents.append(parent)
        offsets.append(None)
        channels.append(None)
        while True:
            tok, line = tk.next(f"'}}' closing {kind} {name}")
            if tok == "OFFSET":
                if offsets[index] is not None:
                    raise tk.error(line, f"second OFFSET in joint {name}")
                offsets[index] = [tk.number(f"OFFSET of {name}") for _ in range(3)]
            elif tok == "CHANNELS":
                if channels[index] is not None:
                    raise tk.error(line, f"second CHANNELS in joint {name}")
                words = tk.rest_of_line(line)
                if not words:
                    raise tk.error(line, f"CHANNELS of {name} needs a count")
                try:
                    count = int(words[0])
                except ValueError:
                    raise tk.error(line, f"CHANNELS count of {name} must be an integer, "
                                         f"got {words[0]!r}") from None
                listed = words[1:]
                if count != len(listed):
                    raise tk.error(line, f"CHANNELS of {name} declares {count} channels but "
                                         f"names {len(listed)}")
                if not 0 <= count <= 6:
                    raise tk.error(line, f"CHANNELS of {name}: count must be 0..6, got {count}")
                chans = []
                for w in listed:
                    c = _CHANNEL_LOOKUP.get(w.lower())
                    if c is None:
                        raise tk.error(line, f"unknown channel name {w!r} in joint {name} "
                                             f"(expected one of {', '.join(CHANNEL_NAMES)})")
                    if c in chans:
                        raise tk.error(line, f"channel {c} listed twice in joint {name}")
                    chans.append(c)
                channels[index] = tuple(chans)
            elif tok == "JOINT":
                _check_ready(index, line)
                block("JOINT", line, index)
            elif tok == "End":
                _check_ready(index, line)
                site, sl = tk.next("'Site'")
                if site != "Site":
                    raise tk.error(sl, f"expected 'End Site', got 'End {site}'")
                tok2, l2 = tk.next("'{'")
                if tok2 != "{":
                    raise tk.error(l2, f"expected '{{' after End Site, got {tok2!r}")
                tok3, l3 = tk.next("OFFSET")
                if tok3 != "OFFSET":
                    raise tk.error(l3, f"End Site of {name} needs an OFFSET, got {tok3!r}")
                off = [tk.number(f"End Site OFFSET of {name}") for _ in range(3)]
                tok4, l4 = tk.next("'}'")
                if tok4 != "}":
                    raise tk.error(l4, f"expected '}}' closing the End Site of {name}, "
                                       f"got {tok4!r}")
                ends.append((index, off))
            elif tok == "}":
                _check_ready(index, line)
                return
            else:
                raise tk.error(line, f"unexpected {tok!r} in joint {name} (expected OFFSET, "
                                     f"CHANNELS, JOINT, End Site or '}}')")

    def _check_ready(index, line):
        if offsets[index] is None:
            raise tk.error(line, f"joint {names[index]} has no OFFSET")
        if channels[index] is None:
            raise tk.error(line, f"joint {names[index]} has no CHANNELS line")

    tok, line = tk.next("HIERARCHY")
    if tok != "HIERARCHY":
        raise tk.error(line, f"a BVH file starts with HIERARCHY, got {tok!r}")
    while True:
        tok, line = tk.peek()
        if tok is None:
            break
        tk.pos += 1
        if tok != "ROOT":
            raise tk.error(line, f"expected ROOT or MOTION, got {tok!r}")
        block("ROOT", line, -1)
    if not names:
        raise tk.error(line, "HIERARCHY has no ROOT joint")
    if tk.motion_line is None:
        raise tk.error(tk.last_line, "no MOTION section")
    return names, parents, offsets, channels, ends


def _header(lines, i, key, source):
    """Find the next non-blank line at or after index i; it must read ``key value``."""
    while i < len(lines) and not lines[i].strip():
        i += 1
    if i >= len(lines):
        raise MocapError(f"file ends before the '{key}' line",
                         location=Location(source, len(lines), 1))
    line = lines[i].strip()
    if not line.startswith(key):
        raise MocapError(f"expected '{key} ...', got {line[:40]!r}",
                         location=Location(source, i + 1, 1))
    return line[len(key):].strip(), i + 1


def loads(text: str, source: str = "<string>", *, position_channels: str = "replace") -> Motion:
    """Parse BVH text; see the module docstring (``position_channels``: ``'replace'`` or
    the older ``'add'``).  Raises MocapError with the line number."""
    lines = text.splitlines()
    tk = _Tokens(lines, source)
    names, parents, offsets, channels, ends = _parse_hierarchy(tk)
    n_channels = sum(len(c) for c in channels)

    i = tk.motion_line            # 0-based index of the line after MOTION
    val, i = _header(lines, i, "Frames:", source)
    try:
        frames = int(val)
        if frames < 0:
            raise ValueError
    except ValueError:
        raise MocapError(f"Frames: must be a non-negative integer, got {val!r}",
                         location=Location(source, i, 1)) from None
    val, i = _header(lines, i, "Frame Time:", source)
    try:
        frame_time = float(val)
        if not (np.isfinite(frame_time) and frame_time > 0):
            raise ValueError
    except ValueError:
        raise MocapError(f"Frame Time: must be a positive number of seconds, got {val!r}",
                         location=Location(source, i, 1)) from None

    rows, row_lines = [], []
    if n_channels > 0:
        for n in range(i, len(lines)):
            parts = lines[n].split()
            if not parts:
                continue
            if len(rows) == frames:
                raise MocapError(f"more motion lines than 'Frames: {frames}'",
                                 location=Location(source, n + 1, 1))
            if len(parts) != n_channels:
                raise MocapError(f"motion frame {len(rows)} has {len(parts)} values, the "
                                 f"HIERARCHY declares {n_channels} channels",
                                 location=Location(source, n + 1, 1))
            rows.append(parts)
            row_lines.append(n + 1)
        if len(rows) < frames:
            raise MocapError(f"truncated motion: 'Frames: {frames}' but only {len(rows)} "
                             "motion lines",
                             location=Location(source, len(lines), 1))
    try:
        data = np.array(rows, dtype=np.float64).reshape(frames, n_channels)
        bad = not np.all(np.isfinite(data))
    except ValueError:
        bad = True
    if bad:
        for parts, n in zip(rows, row_lines):
            for k, p in enumerate(parts):
                try:
                    ok = np.isfinite(float(p))
                except ValueError:
                    ok = False
                if not ok:
                    raise MocapError(f"motion value {k + 1} ({p!r}) is not a finite number",
                                     location=Location(source, n, 1))
    return Motion(names, parents, offsets, channels, data, frame_time,
                  [e[0] for e in ends], [e[1] for e in ends], source, position_channels)


def load(path, *, scale: float = 1.0, root_motion: str = "keep",
         position_channels: str = "replace") -> Motion:
    """Read a BVH file into a :class:`Motion` (frame 0 = the first motion line).

    ``scale`` multiplies offsets and position channels (:meth:`Motion.scaled`);
    ``root_motion`` is a :meth:`Motion.with_root_motion` mode; ``position_channels`` is
    ``'replace'`` (a position channel is the joint's translation on its axis) or ``'add'``
    (the older OFFSET + channel reading), see the module docstring.  Raises MocapError for an
    unreadable or malformed file.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise MocapError(f"cannot read motion file: {e.strerror or e}",
                         location=Location(str(p), 1, 1)) from None
    m = loads(text, str(p), position_channels=position_channels)
    if scale != 1.0:
        m = m.scaled(scale)
    if root_motion != "keep":
        m = m.with_root_motion(root_motion)
    return m


# --------------------------------------------------------------------------- writing


def _fmt(v: float) -> str:
    s = f"{v:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def dumps(motion: Motion) -> str:
    """BVH text of a Motion (tabs, 6 decimals); :func:`loads` reads it back."""
    children = [[] for _ in motion.joint_names]
    for j, p in enumerate(motion.parents):
        if p >= 0:
            children[p].append(j)
    sites = [[] for _ in motion.joint_names]
    for p, o in zip(motion.end_site_parents, motion.end_site_offsets):
        sites[p].append(o)
    out = ["HIERARCHY"]

    def emit(j, depth):
        ind = "\t" * depth
        kw = "ROOT" if motion.parents[j] < 0 else "JOINT"
        out.append(f"{ind}{kw} {motion.joint_names[j]}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET " + " ".join(_fmt(v) for v in motion.offsets[j]))
        out.append(f"{ind}\tCHANNELS {len(motion.channels[j])}" +
                   "".join(" " + c for c in motion.channels[j]))
        for c in children[j]:
            emit(c, depth + 1)
        for o in sites[j]:
            out.extend([f"{ind}\tEnd Site", f"{ind}\t{{",
                        f"{ind}\t\tOFFSET " + " ".join(_fmt(v) for v in o), f"{ind}\t}}"])
        out.append(f"{ind}}}")

    order = []

    def visit(j):
        order.append(j)
        for c in children[j]:
            visit(c)

    for r in np.flatnonzero(motion.parents < 0):
        visit(int(r))
        emit(int(r), 0)
    # the motion lines follow the joints' order in the text (depth first), which differs
    # from index order when a Motion was built with siblings' subtrees interleaved
    cols = np.concatenate([np.arange(motion.channel_start[j],
                                     motion.channel_start[j] + len(motion.channels[j]))
                           for j in order]).astype(np.int64)
    out += ["MOTION", f"Frames: {motion.frame_count}", f"Frame Time: {motion.frame_time:.7f}"]
    out += [" ".join(_fmt(v) for v in row) for row in motion.data[:, cols]]
    return "\n".join(out) + "\n"


def save(motion: Motion, path) -> None:
    """Write :func:`dumps` to ``path`` atomically (temporary file + rename)."""
    write_atomic(path, dumps(motion).encode("utf-8"))
