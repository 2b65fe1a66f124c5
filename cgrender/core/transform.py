"""4x4 homogeneous transforms: modelling, viewing, projection and viewport.

Conventions
-----------
- Column vectors: a point p maps to ``M @ [x, y, z, 1]``; composing ``A @ B`` applies B first.
- World space is right-handed, +y up.  Camera space: the eye at the origin looking down -z,
  +x right, +y up.
- Projections are OpenGL-style: clip = P @ camera; after division by w, x and y in [-1, 1]
  are inside the view and z in [-1, 1] between near and far.  For the perspective matrix
  w_clip = -z_camera, i.e. w is the camera-space depth; for the orthographic one w = 1.
- Viewport: NDC x = -1 is the left edge of pixel column 0, NDC y = +1 the top edge of
  row 0 (row 0 is the top of the image); pixel (x, y) has its centre at (x + 0.5, y + 0.5).
"""
from __future__ import annotations

import math

import numpy as np


def translation(t) -> np.ndarray:
    """T(t): p -> p + t."""
    m = np.eye(4)
    m[:3, 3] = t
    return m


def scaling(s) -> np.ndarray:
    """S(s): p -> s * p, with s a scalar (uniform) or a 3-vector (per axis)."""
    s = np.broadcast_to(np.asarray(s, dtype=np.float64), (3,))
    return np.diag([s[0], s[1], s[2], 1.0])


def rotation_axis_angle(axis, degrees: float) -> np.ndarray:
    """Rodrigues' rotation by ``degrees`` about unit ``axis`` (right-hand rule)::

        R = I cos(a) + (1 - cos(a)) k k^T + sin(a) [k]x
    """
    k = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(k)
    if n == 0.0:
        raise ValueError("rotation axis has zero length")
    k = k / n
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    m = np.eye(4)
    m[:3, :3] = c * np.eye(3) + (1.0 - c) * np.outer(k, k) + s * kx
    return m


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def rotation_euler(degrees, order: str = "xyz") -> np.ndarray:
    """Extrinsic Euler rotation: rotate about the fixed world axes in ``order``.

    ``degrees`` gives the angle about x, y and z (in that slot order, whatever ``order``
    is).  With order "xyz" the x rotation is applied first: ``R = Rz @ Ry @ Rx``.
    """
    angles = dict(zip("xyz", (float(d) for d in degrees)))
    m = np.eye(4)
    for ax in order:
        m = rotation_axis_angle(_AXES[ax], angles[ax]) @ m
    return m


def compose_trs(translate=None, rotate=None, scale=None) -> np.ndarray:
    """M = T @ R @ S: scale first, then rotate, then translate (each optional)."""
    m = np.eye(4)
    if scale is not None:
        m = scaling(scale) @ m
    if rotate is not None:
        m = rotate @ m
    if translate is not None:
        m = translation(translate) @ m
    return m


def look_at(eye, target, up):
    """World -> camera matrix and the camera basis (right, up, forward), all float64.

    forward = normalize(target - eye); right = normalize(forward x up);
    up' = right x forward.  The camera looks down its -z axis, so the rows of the
    rotation are (right, up', -forward).
    Raises ValueError when eye == target or up is parallel to the viewing direction.
    """
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    nf = np.linalg.norm(f)
    if nf == 0.0:
        raise ValueError("camera position and look_at coincide")
    f /= nf
    r = np.cross(f, np.asarray(up, dtype=np.float64))
    nr = np.linalg.norm(r)
    if nr < 1e-9:
        raise ValueError("camera up vector is parallel to the viewing direction")
    r /= nr
    u = np.cross(r, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = r, u, -f
    m[:3, 3] = -(m[:3, :3] @ eye)
    return m, r, u, f


def perspective(fov_y_degrees: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection; ``aspect`` = width / height; w_clip = -z_camera::

        f = 1 / tan(fov_y / 2)
        [ f/aspect  0   0                        0                    ]
        [ 0         f   0                        0                    ]
        [ 0         0   (far+near)/(near-far)    2 far near/(near-far)]
        [ 0         0   -1                       0                    ]
    """
    f = 1.0 / math.tan(math.radians(fov_y_degrees) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(height: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL orthographic projection of a view ``height`` world units tall, centred."""
    half_h = height / 2.0
    half_w = half_h * aspect
    m = np.eye(4)
    m[0, 0] = 1.0 / half_w
    m[1, 1] = 1.0 / half_h
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def viewport(width: int, height: int) -> np.ndarray:
    """NDC -> pixel coordinates: x_px = (x_ndc + 1) W / 2, y_px = (1 - y_ndc) H / 2.

    Row 0 is the top of the image, so y flips.  NDC z passes through unchanged.
    """
    m = np.eye(4)
    m[0, 0] = width / 2.0
    m[0, 3] = width / 2.0
    m[1, 1] = -height / 2.0
    m[1, 3] = height / 2.0
    return m


def transform_points(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Apply the affine part of a 4x4 matrix to (n, 3) points."""
    return p @ m[:3, :3].T + m[:3, 3]


def transform_normals(m: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Normals transform by the inverse transpose of the linear part; renormalised."""
    nm = np.linalg.inv(m[:3, :3]).T
    out = n @ nm.T
    ln = np.linalg.norm(out, axis=1, keepdims=True)
    ln[ln == 0.0] = 1.0
    return out / ln
