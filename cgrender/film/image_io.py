"""Image files: PNG (sRGB-encoded, 8 or 16 bit) and OpenEXR (linear float32, any channels).

This is the one module that imports Pillow and OpenEXR.

Encodings
---------
* Inside cgrender colour is linear RGB.  PNG files hold sRGB-encoded values
  (IEC 61966-2-1); EXR files hold linear float32 values.
* :func:`read_image` returns values *in the file's own encoding* (PNG: code / 255 or
  code / 65535, not linearised; EXR: the stored floats) and says which in
  ``Image.encoding``.  :func:`read_linear` always returns linear RGB.

Atomic writes
-------------
Every writer writes a temporary file in the target's folder and renames it into place
with :func:`os.replace` (:func:`cgrender.core.atomic.atomic_target`), so a reader never
sees a half-written file and a failed write leaves the previous file (if any) untouched
and no temporary file behind; temporaries stranded by a killed process are swept on the
next write into that folder.  Missing parent folders are created.  (Atomic against
failures and concurrent readers, not against power
loss: there is no fsync.)

16-bit PNG
----------
Pillow cannot write 16-bit RGB PNGs and reads them as 8-bit (it drops the low byte), so
16-bit PNGs are written and read here directly with :mod:`zlib` and :mod:`struct`
following the PNG specification (ISO/IEC 15948, W3C PNG 2nd edition): signature, IHDR,
one IDAT, IEND; rows use filter type 0 on write and any of the five filter types on read.
8-bit PNGs go through Pillow.
"""
from __future__ import annotations

import contextlib
import os
import struct
import zlib
from pathlib import Path
from typing import Mapping, NamedTuple

import numpy as np

from cgrender.errors import ImageError

from ..core.atomic import atomic_target
from ..core.jit import jit

SUPPORTED_SUFFIXES = (".png", ".exr")
PNG_BIT_DEPTHS = (8, 16)

# IEC 61966-2-1 piecewise sRGB transfer function.
_SRGB_LINEAR_THRESHOLD = 0.0031308    # linear value where the curve switches
_SRGB_ENCODED_THRESHOLD = 0.04045     # encoded value where the inverse switches

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# PNG colour type -> samples per pixel (3, palette, is never 16-bit).
_PNG_SAMPLES = {0: 1, 2: 3, 4: 2, 6: 4}

# Read once: NamedTemporaryFile creates files 0600; outputs get the usual 0666 & ~umask.


class Image(NamedTuple):
    """An image read from disk.

    rgb : (H, W, 3) float32
        Colour in the file's own encoding (see ``encoding``).  Grey images are broadcast
        to three channels; alpha is dropped.
    channels : dict[str, (H, W) float32]
        Every float channel of an EXR file by its name (``R``, ``Z``, ``N.X`` ...);
        ``{}`` for PNG.
    encoding : str
        ``"srgb"`` (PNG: code value / (2**bits - 1)) or ``"linear"`` (EXR).
    path : str
        The file read.
    """

    rgb: np.ndarray
    channels: dict
    encoding: str
    path: str


# ---------------------------------------------------------------------------- sRGB curve

def srgb_encode(linear) -> np.ndarray:
    """Linear -> sRGB-encoded values, the exact IEC 61966-2-1 curve.

    ::

        encoded = 12.92 * x                      if x <= 0.0031308
                  1.055 * x ** (1 / 2.4) - 0.055  otherwise

    linear : array_like, any shape.  Not clipped: negative values follow the linear
    segment, values above 1 the power segment.  Returns float32 of the same shape
    (computed in float64).
    """
    x = np.asarray(linear, dtype=np.float64)
    return _srgb_encode64(x).astype(np.float32)


def srgb_decode(encoded) -> np.ndarray:
    """sRGB-encoded -> linear values, the exact inverse of :func:`srgb_encode`.

    ::

        linear = v / 12.92                        if v <= 0.04045
                 ((v + 0.055) / 1.055) ** 2.4     otherwise

    encoded : array_like, any shape.  Returns float32 of the same shape.
    """
    src = np.asarray(encoded)
    out = np.empty(src.shape, np.float32)
    flat_in, flat_out = src.reshape(-1), out.reshape(-1)
    # in blocks: the float64 temporaries of a 16k texture would take 20 GB at once
    for i in range(0, flat_in.size, _SRGB_BLOCK):
        v = flat_in[i:i + _SRGB_BLOCK].astype(np.float64)
        low = v / 12.92
        high = ((np.maximum(v, _SRGB_ENCODED_THRESHOLD) + 0.055) / 1.055) ** 2.4
        flat_out[i:i + _SRGB_BLOCK] = np.where(v <= _SRGB_ENCODED_THRESHOLD, low, high)
    return out


_SRGB_BLOCK = 1 << 20


def _srgb_encode64(x: np.ndarray) -> np.ndarray:
    low = 12.92 * x
    # max() keeps the power away from negatives; those take the linear branch anyway.
    high = 1.055 * np.maximum(x, _SRGB_LINEAR_THRESHOLD) ** (1.0 / 2.4) - 0.055
    return np.where(x <= _SRGB_LINEAR_THRESHOLD, low, high)


def quantize(linear_rgb, bit_depth: int = 8) -> np.ndarray:
    """Linear RGB -> the integer code values a PNG of ``bit_depth`` stores.

    ::

        code = floor(srgb_encode(clip(x, 0, 1)) * (2**bit_depth - 1) + 0.5)

    NaN becomes 0, +inf becomes full scale.  Returns uint8 (8 bit) or uint16 (16 bit).
    """
    _check_bit_depth(bit_depth)
    src = np.asarray(linear_rgb)
    if bit_depth == 8 and src.dtype == np.float32 and src.size >= _LUT_MIN_SIZE:
        # the film's float32: 255 code thresholds, the same codes bit for bit
        code = np.empty(src.shape, np.uint8)
        x = np.ascontiguousarray(src).reshape(-1)
        _quantize8_lut(x, x.view(np.int32), *_code8_tables(), code.reshape(-1))
        return code
    return _quantize_reference(src, bit_depth)


def _quantize_reference(linear_rgb, bit_depth: int) -> np.ndarray:
    """:func:`quantize` written out in float64 numpy (any input dtype, 8 or 16 bit)."""
    x = np.nan_to_num(np.asarray(linear_rgb, dtype=np.float64), nan=0.0, posinf=1.0, neginf=0.0)
    scale = float((1 << bit_depth) - 1)
    code = np.floor(_srgb_encode64(np.clip(x, 0.0, 1.0)) * scale + 0.5)
    return code.astype(np.uint8 if bit_depth == 8 else np.uint16)


#: float32 arrays of at least this many values are quantised through the thresholds
_LUT_MIN_SIZE = 4096
#: bucket of a float32 in [0, 1] = its bit pattern >> _LUT_SHIFT: the exponent and the
#: top 10 mantissa bits, 2**-10 of the value wide, narrower than the gap between codes
_LUT_SHIFT = 13
_ONE_BITS = int(np.float32(1.0).view(np.int32))
_THRESHOLDS8: list = []


def _code8_thresholds() -> np.ndarray:
    """(255,) float32: t[k - 1] = the smallest float32 x whose 8-bit code
    (:func:`_quantize_reference`) is >= k, found by bisection over the float32 bit
    patterns of [0, 1] (their order is the order of the values).

    The reference code is a non-decreasing function of x (the sRGB curve is
    increasing; a float64 rounding that broke that at a code boundary would show in the
    exhaustive check of every float32 in [0, 1], which found none), so for float32 x::

        code(x) = #{k : t[k] <= x}           NaN, x < t[0] (also negatives) -> 0

    and +inf, x > 1 -> 255 as in the reference."""
    return _code8_tables()[0][:255]


def _code8_tables():
    """(thresholds (256,) float32 with t[255] = NaN, which no value reaches; base (B,)
    uint8): base[j] = the code of the smallest float32 of bucket j (bit pattern >>
    _LUT_SHIFT == j), for the buckets of [0, 1]; each bucket holds at most one
    threshold (checked), so::

        code(x) = base[j] + (x >= t[base[j]])        j = bucket of clamp(x, 0, 1)"""
    if not _THRESHOLDS8:
        k = np.arange(1, 256)
        lo = np.zeros(255, np.int64)                        # code(lo) < k
        hi = np.full(255, _ONE_BITS, np.int64)              # code(hi) >= k
        for _ in range(32):
            mid = (lo + hi) // 2
            ok = _quantize_reference(mid.astype(np.int32).view(np.float32), 8) >= k
            hi = np.where(ok, mid, hi)
            lo = np.where(ok, lo, mid)
        t = np.append(hi.astype(np.int32).view(np.float32), np.float32(np.nan))
        starts = (np.arange((_ONE_BITS >> _LUT_SHIFT) + 1, dtype=np.int64) << _LUT_SHIFT)
        base = np.searchsorted(hi, starts, side="right")    # thresholds <= bucket start
        ends = np.searchsorted(hi, starts + (1 << _LUT_SHIFT) - 1, side="right")
        if np.any(ends - base > 1):
            raise AssertionError("a quantiser bucket holds two code thresholds")
        _THRESHOLDS8.append((t, base.astype(np.uint8)))
    return _THRESHOLDS8[0]


@jit
def _quantize8_lut(x, bits, t, base, out):
    """out[i] = 8-bit code of x[i] for x (n,) float32 and bits = x.view(np.int32) (see
    :func:`_code8_tables`): one bucket lookup and one comparison per value; NaN -> 0.

    The caller takes the view: Numba's array and scalar views keep their code's Python
    environment in modules a warm render would otherwise import to load this kernel."""
    for i in range(x.shape[0]):
        v = x[i]
        b = min(max(bits[i], 0), _ONE_BITS)     # negatives -> 0, above 1 and +inf -> 1
        c = base[b >> _LUT_SHIFT]
        code = c + (1 if v >= t[c] else 0)
        out[i] = code if v == v else 0


# ---------------------------------------------------------------------------- atomic write

# one implementation for every writer: cgrender.core.atomic
_atomic_target = atomic_target


def _suffix(path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise ImageError(f"{os.fspath(path)}: unsupported image format "
                         f"{suffix or '(no suffix)'!r}; "
                         f"supported: {', '.join(SUPPORTED_SUFFIXES)}")
    return suffix


def _check_bit_depth(bit_depth) -> None:
    if bit_depth not in PNG_BIT_DEPTHS:
        raise ImageError(f"unsupported PNG bit depth {bit_depth!r}; "
                         f"supported: {', '.join(map(str, PNG_BIT_DEPTHS))}")


def _check_rgb(rgb) -> np.ndarray:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError(f"expected an (H, W, 3) colour array, got shape {rgb.shape}")
    return rgb


# ---------------------------------------------------------------------------- PNG

def write_png(path, rgb_linear, bit_depth: int = 8) -> None:
    """Write linear RGB as an sRGB-encoded 8- or 16-bit RGB PNG, atomically.

    rgb_linear : (H, W, 3) float
        Linear RGB; clipped to [0, 1], encoded with :func:`srgb_encode` and rounded to
        the nearest code value (see :func:`quantize`).  Row 0 is the top of the image.
    bit_depth : 8 or 16
    """
    if Path(path).suffix.lower() != ".png":
        raise ImageError(f"{os.fspath(path)}: write_png needs a .png file name")
    _check_bit_depth(bit_depth)
    code = quantize(_check_rgb(rgb_linear), bit_depth)
    with _atomic_target(path) as tmp:
        if bit_depth == 8:
            _write_png8_file(tmp, code)
        else:
            _write_png16_file(tmp, code)


def _write_png8_file(tmp: str, code: np.ndarray) -> None:
    from PIL import Image as PILImage

    PILImage.fromarray(np.ascontiguousarray(code), mode="RGB").save(tmp, format="PNG")


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _png16_bytes(code: np.ndarray) -> bytes:
    """(H, W, 3) uint16 -> the bytes of a 16-bit RGB PNG (colour type 2, no interlace)."""
    h, w, _ = code.shape
    rows = np.zeros((h, 1 + w * 6), np.uint8)          # column 0: filter type 0 (None)
    rows[:, 1:] = code.astype(">u2").reshape(h, w * 3).view(np.uint8)
    ihdr = struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)
    return (_PNG_SIGNATURE + _png_chunk(b"IHDR", ihdr)
            + _png_chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + _png_chunk(b"IEND", b""))


def _write_png16_file(tmp: str, code: np.ndarray) -> None:
    data = _png16_bytes(code)
    with open(tmp, "wb") as f:
        f.write(data)


def _png_header(data: bytes) -> tuple[int, int, int, int, int]:
    """(width, height, bit depth, colour type, interlace) from the IHDR chunk."""
    if data[:8] != _PNG_SIGNATURE or data[12:16] != b"IHDR":
        raise ValueError("not a PNG file")
    w, h, depth, ctype, _comp, _filt, interlace = struct.unpack(">IIBBBBB", data[16:29])
    return w, h, depth, ctype, interlace


@jit
def _png_unfilter(raw, height, stride, bpp):
    """Undo PNG row filters (spec section 9).

    raw : (height * (1 + stride),) uint8, each row prefixed by its filter type byte.
    Returns (height, stride) uint8.  Raises ValueError on an unknown filter type.
    """
    out = np.zeros((height, stride), np.uint8)
    for y in range(height):
        base = y * (stride + 1)
        ftype = raw[base]
        for i in range(stride):
            x = np.int32(raw[base + 1 + i])
            a = np.int32(out[y, i - bpp]) if i >= bpp else np.int32(0)
            b = np.int32(out[y - 1, i]) if y > 0 else np.int32(0)
            c = np.int32(out[y - 1, i - bpp]) if (y > 0 and i >= bpp) else np.int32(0)
            if ftype == 0:
                v = x
            elif ftype == 1:
                v = x + a
            elif ftype == 2:
                v = x + b
            elif ftype == 3:
                v = x + (a + b) // 2
            elif ftype == 4:
                p = a + b - c
                pa = abs(p - a)
                pb = abs(p - b)
                pc = abs(p - c)
                if pa <= pb and pa <= pc:
                    v = x + a
                elif pb <= pc:
                    v = x + b
                else:
                    v = x + c
            else:
                raise ValueError("bad PNG filter type")
            out[y, i] = np.uint8(v & 255)
    return out


def _decode_png16(data: bytes) -> np.ndarray:
    """A 16-bit, non-interlaced PNG -> (H, W, samples) uint16."""
    w, h, depth, ctype, interlace = _png_header(data)
    if depth != 16 or ctype not in _PNG_SAMPLES:
        raise ValueError(f"not a 16-bit grey/RGB PNG (bit depth {depth}, colour type {ctype})")
    if interlace != 0:
        raise ValueError("interlaced 16-bit PNGs are not supported")
    idat = []
    pos = 8
    while True:
        if pos + 12 > len(data):
            raise ValueError("truncated PNG file (no IEND chunk)")
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        crc = data[pos + 8 + length:pos + 12 + length]
        if len(body) != length or len(crc) != 4:
            raise ValueError("truncated PNG chunk")
        if struct.unpack(">I", crc)[0] != zlib.crc32(kind + body):
            raise ValueError(f"CRC error in PNG chunk {kind.decode('latin-1')!r}")
        if kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + length
    samples = _PNG_SAMPLES[ctype]
    stride = w * samples * 2
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8)
    if raw.size < h * (stride + 1):
        raise ValueError("PNG image data is too short")
    rows = _png_unfilter(raw[:h * (stride + 1)], h, stride, samples * 2)
    return rows.view(">u2").reshape(h, w, samples).astype(np.uint16)


def _read_png(path: str) -> Image:
    with open(path, "rb") as f:
        data = f.read()
    _w, _h, depth, _ctype, _interlace = _png_header(data)
    check_image_size(path, _w, _h)
    if depth == 16:
        code = _decode_png16(data)
        values = code.astype(np.float32) / np.float32(65535.0)
    else:
        from PIL import Image as PILImage

        PILImage.MAX_IMAGE_PIXELS = None          # check_image_size (above) replaces it
        with PILImage.open(path) as im:
            im.load()
            if im.mode == "1":
                im = im.convert("L")
            elif im.mode in ("P", "PA"):
                im = im.convert("RGBA" if im.mode == "PA" or "transparency" in im.info else "RGB")
            elif im.mode not in ("L", "LA", "RGB", "RGBA"):
                im = im.convert("RGB")
            code = np.asarray(im)
        if code.dtype != np.uint8:
            raise ValueError(f"unexpected Pillow mode {im.mode!r}")
        if code.ndim == 2:
            code = code[:, :, None]
        values = code.astype(np.float32)
        values /= np.float32(255.0)
    # grey (1), grey+alpha (2), RGB (3), RGBA (4) -> RGB
    if values.shape[2] in (1, 2):
        rgb = np.repeat(values[:, :, :1], 3, axis=2)
    else:
        rgb = np.ascontiguousarray(values[:, :, :3])
    return Image(rgb=rgb, channels={}, encoding="srgb", path=path)


# ---------------------------------------------------------------------------- EXR

def write_exr(path, channels: Mapping[str, np.ndarray]) -> None:
    """Write float channels to a single-part scanline OpenEXR file, atomically.

    channels : dict[str, (H, W) float]
        Channel name -> pixels, row 0 at the top.  Stored as 32-bit float (``FLOAT``, not
        half: depth needs the precision), ZIP compression.  Names follow the EXR layer
        convention: ``R G B``, ``Z``, ``N.X N.Y N.Z``, ``albedo.R`` ...  (the file lists
        channels sorted by name, as the format requires).  inf and NaN are stored as is.
    """
    import OpenEXR

    if Path(path).suffix.lower() != ".exr":
        raise ImageError(f"{os.fspath(path)}: write_exr needs a .exr file name")
    if not channels:
        raise ValueError("write_exr needs at least one channel")
    pixels = {}
    shape = None
    for name, array in channels.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"bad EXR channel name {name!r}")
        array = np.asarray(array)
        if array.ndim != 2 or 0 in array.shape:
            raise ValueError(f"EXR channel {name!r} must be (H, W), got shape {array.shape}")
        if shape is not None and array.shape != shape:
            raise ValueError(f"EXR channel {name!r} has shape {array.shape}, expected {shape}")
        shape = array.shape
        # The binding reads the raw buffer and ignores strides: a view such as
        # rgb[..., 0] would be written scrambled.  Always hand it a C-contiguous copy.
        pixels[name] = np.ascontiguousarray(array, dtype=np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with _atomic_target(path) as tmp:
        _write_exr_file(tmp, header, pixels)


def _write_exr_file(tmp: str, header: dict, pixels: dict) -> None:
    import OpenEXR

    with OpenEXR.File(header, pixels) as f:
        f.write(tmp)


def _read_exr(path: str) -> Image:
    import OpenEXR

    with OpenEXR.File(path, separate_channels=True) as f:
        header = f.header()
        kinds = (OpenEXR.scanlineimage, OpenEXR.tiledimage)
        if header.get("type", OpenEXR.scanlineimage) not in kinds:
            raise ValueError("deep EXR images are not supported")
        channels = {}
        shape = None
        for name, channel in f.channels().items():
            if channel.xSampling != 1 or channel.ySampling != 1:
                raise ValueError(f"subsampled channel {name!r} is not supported")
            data = np.asarray(channel.pixels)
            if data.dtype.kind != "f":
                continue                       # uint channels (object ids) are not colour
            channels[name] = np.ascontiguousarray(data, dtype=np.float32)
            shape = data.shape
    if shape is None:
        raise ValueError("the EXR file has no float channels")
    if any(c in channels for c in "RGB"):
        # Like OpenEXR's RGBA interface: a missing colour channel reads as 0.
        zero = np.zeros(shape, np.float32)
        rgb = np.stack([channels.get(c, zero) for c in "RGB"], axis=2)
    elif "Y" in channels:
        rgb = np.repeat(channels["Y"][:, :, None], 3, axis=2)
    else:
        raise ValueError(f"no R, G, B or Y channel (channels: {', '.join(sorted(channels))})")
    return Image(rgb=rgb, channels=channels, encoding="linear", path=path)


# ---------------------------------------------------------------------------- public entry points

# What a corrupt or unreadable file raises from the parsers above, Pillow and OpenEXR.
_READ_ERRORS = (OSError, ValueError, RuntimeError, SyntaxError, EOFError, KeyError,
                IndexError, zlib.error, struct.error)


MAX_IMAGE_PIXELS = 16384 * 16384   # the largest image read (a 16k texture is legitimate)
# bytes per pixel of a texture from file to scene arrays: decoding to float32 RGB (27
# measured for grey), then the mip chain and its packing into the texture atlas; the
# whole of `cgrender info` on a scene with one 4096^2 texture peaked 93 B/pixel above the
# same scene without it.  So a 16384^2 texture needs about 27 GB and loads where that is
# available; elsewhere it is refused up front, naming the file.
_READ_BYTES_PER_PIXEL = 100


def check_image_size(path, width: int, height: int) -> None:
    """Refuse an image over MAX_IMAGE_PIXELS, or one whose decoding would not fit in the
    memory available (:func:`cgrender.core.memory.available_bytes`), before decoding it.
    Replaces Pillow's DecompressionBombError, which does not name the file."""
    from ..core.memory import available_bytes, fmt_bytes

    n = int(width) * int(height)
    if n > MAX_IMAGE_PIXELS:
        raise ImageError(f"{os.fspath(path)}: image is {width}x{height} = {n} pixels; "
                         f"at most {MAX_IMAGE_PIXELS} (16384x16384)")
    need = n * _READ_BYTES_PER_PIXEL
    avail = available_bytes()
    if avail is not None and need > avail:
        raise ImageError(f"{os.fspath(path)}: this {width}x{height} image needs about "
                         f"{fmt_bytes(need)} to read and filter; only {fmt_bytes(avail)} of "
                         "memory is available (use a smaller image)")


def read_image(path) -> Image:
    """Read a PNG or EXR file; values stay in the file's encoding (see :class:`Image`).

    PNG: 8- or 16-bit grey, grey+alpha, RGB, RGBA or palette; ``rgb`` = code / 255 or
    code / 65535, ``encoding="srgb"``.  EXR: the first part; ``rgb`` from ``R G B`` (a
    missing one reads as 0) or a grey ``Y`` broadcast, ``channels`` holds every float
    channel, ``encoding="linear"``.  Raises :class:`ImageError` naming the path when the
    file is missing, unreadable, corrupt or of an unsupported format.
    """
    name = os.fspath(path)
    suffix = _suffix(name)
    if not os.path.isfile(name):
        raise ImageError(f"{name}: no such image file")
    try:
        return _read_png(name) if suffix == ".png" else _read_exr(name)
    except ImageError:
        raise
    except _READ_ERRORS as err:
        raise ImageError(f"{name}: cannot read image: {err}") from err


def read_linear(path) -> np.ndarray:
    """Read a PNG or EXR file as linear RGB, (H, W, 3) float32 (PNG decoded from sRGB)."""
    image = read_image(path)
    return srgb_decode(image.rgb) if image.encoding == "srgb" else image.rgb


TEXTURE_SUFFIXES = (".png", ".jpg", ".jpeg", ".exr")


def read_texture(path, colorspace: str = "srgb") -> np.ndarray:
    """Read a texture image as linear values, (H, W, 3) float32, row 0 at the top.

    PNG (8 or 16 bit) and JPEG hold encoded code values v = code / (2**bits - 1):
    ``colorspace="srgb"`` decodes them with :func:`srgb_decode` (colour maps),
    ``"linear"`` keeps v as is (data maps: heights, normals).  EXR files hold linear
    floats and are returned unchanged whatever ``colorspace`` says.  Grey images are
    broadcast to three channels, alpha is dropped.  Raises :class:`ImageError` naming
    the path for a missing, unreadable or unsupported file.
    """
    name = os.fspath(path)
    suffix = Path(name).suffix.lower()
    if suffix not in TEXTURE_SUFFIXES:
        raise ImageError(f"{name}: unsupported texture format {suffix or '(no suffix)'!r}; "
                         f"supported: {', '.join(TEXTURE_SUFFIXES)}")
    if colorspace not in ("srgb", "linear"):
        raise ValueError(f"colorspace must be 'srgb' or 'linear', got {colorspace!r}")
    if not os.path.isfile(name):
        raise ImageError(f"{name}: no such image file")
    try:
        if suffix == ".exr":
            return _read_exr(name).rgb
        if suffix == ".png":
            values = _read_png(name).rgb
        else:
            from PIL import Image as PILImage

            PILImage.MAX_IMAGE_PIXELS = None      # check_image_size replaces Pillow's
            with PILImage.open(name) as im:
                check_image_size(name, *im.size)
                im.load()
                code = np.asarray(im.convert("RGB"))
            values = code.astype(np.float32) / np.float32(255.0)
    except ImageError:
        raise
    except _READ_ERRORS as err:
        raise ImageError(f"{name}: cannot read image: {err}") from err
    return srgb_decode(values) if colorspace == "srgb" else np.ascontiguousarray(values, np.float32)


_CHANNEL_INDEX = {"red": 0, "green": 1, "blue": 2, "alpha": 3}


def read_texture_channels(path, colorspace: str = "srgb", channel: str = "rgb",
                          data: bytes | None = None) -> np.ndarray | None:
    """A texture of a mesh file's own material: like :func:`read_texture`, but the image
    may be embedded (``data``: encoded PNG / JPEG bytes, ``path`` only names it) and
    ``channel`` may pick one channel ("red", "green", "blue", "alpha"), returned as
    linear values replicated to (H, W, 3) float32.  Returns None for ``channel="alpha"``
    when the image has no alpha channel.  8-bit decoding through Pillow.
    """
    name = os.fspath(path)
    if data is None and channel == "rgb":
        return read_texture(path, colorspace)
    if data is None and Path(name).suffix.lower() == ".exr":
        img = _read_exr(name).rgb
        if channel == "alpha":
            return None
        return np.repeat(img[:, :, _CHANNEL_INDEX[channel]:_CHANNEL_INDEX[channel] + 1], 3, 2)
    try:
        import io

        from PIL import Image as PILImage

        with PILImage.open(io.BytesIO(data) if data is not None else name) as im:
            im.load()
            has_alpha = im.mode in ("RGBA", "LA", "PA") or "transparency" in im.info
            code = np.asarray(im.convert("RGBA"))
    except _READ_ERRORS as err:
        raise ImageError(f"{name}: cannot read image: {err}") from err
    except Exception as err:        # Pillow's UnidentifiedImageError and friends
        raise ImageError(f"{name}: cannot read image: {err}") from err
    values = code.astype(np.float32) / np.float32(255.0)
    if channel == "rgb":
        rgb = np.ascontiguousarray(values[:, :, :3])
        return srgb_decode(rgb) if colorspace == "srgb" else rgb
    if channel == "alpha" and not has_alpha:
        return None
    k = _CHANNEL_INDEX[channel]
    return np.ascontiguousarray(np.repeat(values[:, :, k:k + 1], 3, axis=2))


def save_image(path, rgb, channels: Mapping[str, np.ndarray] | None = None,
               bit_depth: int = 8) -> None:
    """Write linear RGB (and, for EXR, extra channels) choosing the format by suffix.

    rgb : (H, W, 3) float, linear.
    ``.png`` -> :func:`write_png` of ``rgb`` at ``bit_depth``; ``channels`` are ignored
    (PNG holds colour only).  ``.exr`` -> :func:`write_exr` of ``R G B`` from ``rgb`` plus
    ``channels`` (which must not be named R, G or B); ``bit_depth`` is ignored.
    Any other suffix raises :class:`ImageError` listing the supported ones.
    """
    suffix = _suffix(path)
    rgb = _check_rgb(rgb)
    if suffix == ".png":
        write_png(path, rgb, bit_depth)
        return
    layers = {"R": rgb[:, :, 0], "G": rgb[:, :, 1], "B": rgb[:, :, 2]}
    for name, array in (channels or {}).items():
        if name in layers:
            raise ValueError(f"extra channel {name!r} clashes with the colour channels")
        layers[name] = array
    write_exr(path, layers)


# ---------------------------------------------------------------------------- video

VIDEO_SUFFIXES = (".gif", ".mp4")


def write_video(path, frames, fps: float) -> None:
    """Assemble 8-bit sRGB frames into an animated GIF or an MP4 file, atomically.

    frames : sequence of (H, W, 3) uint8 arrays, all the same size (e.g. :func:`quantize`
        of linear frames), shown in order at ``fps`` frames per second.
    ``.gif``: Pillow, looping forever, each frame's duration rounded to whole milliseconds
    (GIF stores hundredths of a second, so viewers may round further), adaptive palette
    per frame.  ``.mp4``: H.264 (yuv420p) through imageio with imageio-ffmpeg (the optional
    ``video`` extra); a missing package raises :class:`ImageError`.  H.264 needs even
    sizes, so odd widths or heights are padded by one edge-replicated column or row.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ImageError(f"{os.fspath(path)}: unsupported video format "
                         f"{suffix or '(no suffix)'!r}; "
                         f"supported: {', '.join(VIDEO_SUFFIXES)}")
    frames = [np.ascontiguousarray(f, np.uint8) for f in frames]
    if not frames:
        raise ValueError("a video needs at least one frame")
    if any(f.shape != frames[0].shape or f.ndim != 3 or f.shape[2] != 3 for f in frames):
        raise ValueError("video frames must all be (H, W, 3) arrays of one size")
    if suffix == ".gif":
        from PIL import Image as PILImage

        images = [PILImage.fromarray(f, mode="RGB") for f in frames]
        with _atomic_target(path) as tmp:
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=max(1, round(1000.0 / fps)), loop=0, optimize=False,
                           disposal=1)
        return
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (imageio needs it for .mp4)
    except ImportError:
        raise ImageError("writing .mp4 needs imageio and imageio-ffmpeg: "
                         "pip install 'cgrender[video]'") from None
    h, w = frames[0].shape[:2]
    pad = ((0, h % 2), (0, w % 2), (0, 0))
    with _atomic_target(path) as tmp:
        tmp_mp4 = tmp + ".mp4"          # ffmpeg picks the container from the suffix
        try:
            writer = imageio.get_writer(tmp_mp4, format="FFMPEG", mode="I", fps=fps,
                                        codec="libx264", pixelformat="yuv420p",
                                        macro_block_size=1)
            try:
                for f in frames:
                    writer.append_data(np.pad(f, pad, mode="edge") if any(p[1] for p in pad) else f)
            finally:
                writer.close()
            os.replace(tmp_mp4, tmp)
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp_mp4)


def read_video_frame_count(path) -> int:
    """Number of frames in a GIF (Pillow) -- used by tests and `animate` reports."""
    from PIL import Image as PILImage

    with PILImage.open(os.fspath(path)) as im:
        return int(getattr(im, "n_frames", 1))
