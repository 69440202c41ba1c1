"""Offscreen MuJoCo images of the Kuri in a pose (``MUJOCO_GL=egl`` works without a display).

kuri-customizer render -o kuri.png
kuri-customizer render kinetic:83 --time 2.5 -o mid.png
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from kuri_customizer.errors import KuriError
from kuri_customizer.library.records import JOINT_MAX, JOINT_MIN, JOINT_NEUTRAL
from kuri_customizer.paths import atomic_write_bytes
from kuri_customizer.robot.model import mjcf_path


@dataclass(frozen=True)
class CameraView:
    """Where the free camera looks from (MuJoCo's orbit parameters)."""

    lookat: tuple[float, float, float] = (0.0, 0.0, 0.27)
    """Point looked at, world frame (m)."""
    distance: float = 1.15
    """Distance from ``lookat`` (m)."""
    azimuth: float = 200.0
    """Degrees about +z; 180 looks at the robot's front from +x."""
    elevation: float = -12.0
    """Degrees; negative looks down."""


def render_pose(
    q: np.ndarray | None = None,
    *,
    width: int = 800,
    height: int = 800,
    view: CameraView | None = None,
    screen_image: np.ndarray | None = None,
) -> np.ndarray:
    """Render the Kuri with head joints at ``q`` [pan, tilt, eyelids] (radians, shape (3,)).

    Args:
        q: Joint positions; ``None`` is the neutral pose. Clipped to the working ranges.
        width: Image width in pixels (≤ 1280).
        height: Image height in pixels (≤ 1280).
        view: Camera placement.
        screen_image: Optional (H, W, 3) uint8 frame drawn on the chest screen.

    Returns:
        The image, shape (height, width, 3), uint8 RGB.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    if not (16 <= width <= 1280 and 16 <= height <= 1280):
        raise KuriError(f"render size {width}x{height}: expected 16..1280 pixels per side")
    spec = mujoco.MjSpec.from_file(str(mjcf_path()))
    if screen_image is not None:
        _texture_screen(spec, np.asarray(screen_image))
    model = spec.compile()
    data = mujoco.MjData(model)
    q = JOINT_NEUTRAL if q is None else np.clip(np.asarray(q, float), JOINT_MIN, JOINT_MAX)
    data.qpos[:3] = q
    mujoco.mj_forward(model, data)
    view = view or CameraView()
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = view.lookat
    cam.distance = view.distance
    cam.azimuth = view.azimuth
    cam.elevation = view.elevation
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # no GL at all
        raise KuriError(
            f"render: MuJoCo could not open an offscreen GL context ({exc}); set MUJOCO_GL=egl "
            "or MUJOCO_GL=osmesa"
        ) from exc
    try:
        renderer.update_scene(data, camera=cam)
        return renderer.render().copy()
    finally:
        renderer.close()


def _texture_screen(spec: object, image: np.ndarray) -> None:
    """Put ``image`` on the front face of the screen box (a texture on its material)."""
    import mujoco

    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise KuriError(f"screen image: expected (H, W, 3) uint8, got {image.shape} {image.dtype}")
    # A cube texture whose every face is the image; the box's front (-z of the screen frame).
    h, w = image.shape[:2]
    tex = spec.add_texture(  # type: ignore[attr-defined]
        name="screen_image", type=mujoco.mjtTexture.mjTEXTURE_2D, width=w, height=h, nchannel=3
    )
    tex.data = np.ascontiguousarray(image[::-1]).tobytes()
    mat = spec.material("screen")  # type: ignore[attr-defined]
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "screen_image"
    mat.rgba = [1, 1, 1, 1]
    mat.emission = 0.6


def save_png(image: np.ndarray, path: Path) -> None:
    """Write an (H, W, 3) uint8 image as PNG atomically."""

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    atomic_write_bytes(Path(path), buf.getvalue())
