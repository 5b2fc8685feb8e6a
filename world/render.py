"""Off-screen pictures of the world: PyBullet's TinyRenderer (no display, no OpenGL).

``render_body`` looks at one robot closely from its right-hand side, low (camera 0.55 m
away, 2 degrees down, aimed 2.5 cm below the body's centre, 30 degree vertical field of
view), so that the gap under the belly shows which feet are down (a retracted foot is
tucked up under the body); it follows the robot's position and heading. Front is to the
right of the picture.
``save_png`` writes an HxWx3 uint8 array with a small zlib PNG writer;
``frame_strip`` joins images side by side (for gait frame strips).
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pybullet as p

CAMERA_DISTANCE_M = 0.55
CAMERA_PITCH_DEG = -2.0
CAMERA_TARGET_DZ_M = -0.025
CAMERA_FOV_DEG = 30.0


def render_body(client: int, body: int, width: int = 320, height: int = 240,
                distance: float = CAMERA_DISTANCE_M, pitch_deg: float = CAMERA_PITCH_DEG,
                side_deg: float = -90.0, target_dz: float = CAMERA_TARGET_DZ_M,
                fov_deg: float = CAMERA_FOV_DEG) -> np.ndarray:
    """RGB uint8 image (height x width x 3) of ``body``; ``side_deg`` -90 = from its right;
    the camera aims ``target_dz`` m above (< 0: below) the body's centre."""
    if not (isinstance(width, int) and isinstance(height, int)) or width < 1 or height < 1:
        raise ValueError(f"width and height must be positive integers, got {width!r} x {height!r}")
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
    m = p.getMatrixFromQuaternion(orn)
    yaw = math.degrees(math.atan2(m[3], m[0]))
    view = p.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=(pos[0], pos[1], pos[2] + target_dz), distance=distance, yaw=yaw + side_deg + 90.0,
        pitch=pitch_deg, roll=0.0, upAxisIndex=2)
    proj = p.computeProjectionMatrixFOV(fov_deg, width / height, 0.05, 50.0)
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                        flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=client)
    img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
    return np.ascontiguousarray(img[:, :, :3])


def frame_strip(images: Sequence[np.ndarray], gap: int = 4) -> np.ndarray:
    """Images of equal height side by side, separated by ``gap`` white columns."""
    if not images:
        raise ValueError("frame_strip needs at least one image")
    h = images[0].shape[0]
    parts = []
    for i, im in enumerate(images):
        if im.shape[0] != h:
            raise ValueError("frame_strip images must have equal heights")
        if i:
            parts.append(np.full((h, gap, 3), 255, np.uint8))
        parts.append(np.asarray(im, dtype=np.uint8)[:, :, :3])
    return np.concatenate(parts, axis=1)


def save_png(array: np.ndarray, path: str | Path) -> Path:
    """Write an HxWx3 (or HxW grey) uint8 array as a PNG file; returns the path."""
    a = np.asarray(array)
    if a.ndim == 2:
        a = np.stack([a] * 3, axis=-1)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"save_png expects an HxWx3 array, got shape {a.shape}")
    a = np.ascontiguousarray(a[:, :, :3].astype(np.uint8))
    h, w, _ = a.shape
    raw = b"".join(b"\x00" + a[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(tag + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    path = Path(path)
    path.write_bytes(png)
    return path
