"""One page's 3D scene: Kuri on a floor, the chest screen, and the player output driving both.

Everything here uses the per-client handles (``client.scene``), so each page has its own robot.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypedDict

import numpy as np

from kuri_customizer.app import media, viser_compat
from kuri_customizer.errors import KuriError
from kuri_customizer.library.records import JOINT_NAMES, JOINT_NEUTRAL, AuditoryData

if TYPE_CHECKING:
    from viser import ClientHandle

CAMERA_POSITION = (0.95, -0.42, 0.55)
"""Initial camera (metres, world frame): in front of Kuri, a little to its right, above."""
CAMERA_LOOK_AT = (0.0, 0.0, 0.27)
"""Point the initial camera looks at: Kuri's chest."""
SCREEN_MAX_HZ = 8.0
"""Chest-screen image updates per second sent to a page, at most."""
SCREEN_VIEW_M = 0.22
"""Distance of the "look at the screen" camera from the screen's centre."""
SHADOWS = False
"""Whether the scene's lights cast shadows when a page opens. Off: a browser that draws in
software (no GPU, as headless Chromium here) paints a shadowed frame of this scene in about
twice the time (≈ 200 vs 100 ms), and while a try loops the page's clicks and updates wait
behind those frames. The "Advanced" fold has a switch."""
SIMPLE_SHADING = False
"""Whether the robot is drawn with flat cartoon shading (viser's ``toon5`` material) when a
page opens, instead of its lit, physically based look. A browser that draws in software
paints such a frame in about half the time (≈ 50 vs 100 ms here,
``benchmarks/bench_page_frames.py``); the robot then looks banded and greyer, so it is a
switch of the "Advanced" fold, off by default."""
SIMPLE_MATERIAL: Literal["toon3", "toon5"] = "toon5"
"""viser's material of the simple shading (five tones: the smoothest of its toon ramps)."""
DISPLAY_DEFAULTS: dict[str, bool] = {"shadows": SHADOWS, "simple_shading": SIMPLE_SHADING}
"""The page's display switches (Robot → Advanced) and their values for a profile that has not
set them (``launch --shading`` may change the second)."""
SHADINGS = ("auto", "full", "simple")
"""``launch --shading``: how a profile's page draws the robot until it sets the switch."""


def simple_shading_by_default(
    shading: str, *, local: bool, platform: str = sys.platform, dev: Path = Path("/dev")
) -> bool:
    """Whether pages start in simple shading, for ``launch --shading`` (:data:`SHADINGS`).

    ``simple`` and ``full`` say it; ``auto`` starts in simple shading when the browser is on
    this computer (``local``: the app listens on a loopback address only) and this is a Linux
    computer that shows no GPU device: no render node (``/dev/dri/renderD*``: Intel, AMD,
    NVIDIA's open and DRM drivers), no ``/dev/nvidia0`` (NVIDIA's own driver) and no
    ``/dev/dxg`` (WSL 2's GPU). Its browsers then draw WebGL in software, about twice as
    slowly in the full look. Anywhere else ``auto`` is the full look.

    Raises:
        KuriError: ``shading`` is not one of :data:`SHADINGS`.
    """
    if shading not in SHADINGS:
        raise KuriError(f"--shading: unknown {shading!r}; expected one of {', '.join(SHADINGS)}")
    if shading != "auto":
        return shading == "simple"
    if not local or not platform.startswith("linux"):
        return False
    if (dev / "nvidia0").exists() or (dev / "dxg").exists():
        return False
    try:
        return not any(n.name.startswith("renderD") for n in (dev / "dri").iterdir())
    except OSError:  # no /dev/dri at all: no GPU driver of that kind
        return True


class ScreenFrame(TypedDict):
    """The chest screen in the scene's (floor) frame (``Services.robot_model`` makes it)."""

    position: list[float]
    """Centre of the image plane (m)."""
    wxyz: np.ndarray
    """(4,) rotation floor ← screen (viser's image axes)."""
    size: float
    """Edge of the (square) image (m)."""


def screen_camera(
    position: np.ndarray, wxyz: np.ndarray, *, distance: float = SCREEN_VIEW_M
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(camera position, look-at point) square in front of a screen plane at ``position`` /
    ``wxyz``: on the plane's normal, on the side the default camera sees it from."""
    import viser.transforms as tf

    normal = tf.SO3(np.asarray(wxyz, float)).as_matrix()[:, 2]
    pos = np.asarray(position, float)
    if float(np.dot(np.asarray(CAMERA_POSITION) - pos, normal)) < 0:
        normal = -normal
    cam = pos + distance * normal
    return (
        (float(cam[0]), float(cam[1]), float(cam[2])),
        (float(pos[0]), float(pos[1]), float(pos[2])),
    )


def _drop_shadowed_frames(urdf: Any) -> None:
    """Forget joint frames that a mesh of the same scene name replaced.

    ViserUrdf names a link's frame and its visual geometry alike; when a visual is named like
    its link (the model's fixed ``screen`` link), viser replaces the frame by the mesh, whose
    pose is already baked in, and ``update_cfg`` would fail on the removed frame.
    """
    frames, joints = viser_compat.urdf_joint_frames(urdf)
    if len(frames) != len(joints):
        return
    keep = [i for i, f in enumerate(frames) if not viser_compat.is_removed(f)]
    if len(keep) != len(frames):
        viser_compat.set_urdf_joint_frames(
            urdf, [frames[i] for i in keep], [joints[i] for i in keep]
        )


class RobotScene:
    """Kuri, a floor and the chest screen in one client's scene.

    Args:
        client: The viser ``ClientHandle`` whose scene this is.
        urdf: Path of the Kuri URDF.
        screen_pose: Where the chest screen is (``Services.robot_model``).
        shadows: Whether the lights cast shadows (see ``SHADOWS``).
        simple_shading: Whether the robot is drawn with flat shading (``SIMPLE_SHADING``).
    """

    def __init__(
        self,
        client: ClientHandle,
        *,
        urdf: Path,
        screen_pose: ScreenFrame,
        shadows: bool = SHADOWS,
        simple_shading: bool = SIMPLE_SHADING,
    ) -> None:
        from viser.extras import ViserUrdf

        self.client = client
        scene = client.scene
        scene.set_up_direction("+z")
        self.shadows = bool(shadows)
        scene.configure_default_lights(enabled=True, cast_shadow=self.shadows)
        scene.add_grid(
            "/floor",
            width=3.0,
            height=3.0,
            cell_size=0.25,
            section_size=1.0,
            plane_color=(236, 238, 240),
            plane_opacity=1.0,
            shadow_opacity=0.2,
        )
        self.urdf = ViserUrdf(client, Path(urdf), root_node_name="/kuri")
        _drop_shadowed_frames(self.urdf)
        self.simple_shading = False
        # (scene name, trimesh posed in its link frame) of each robot mesh, as first added
        self._visuals = [(h.name, mesh) for h, mesh in viser_compat.urdf_visuals(self.urdf)]
        if simple_shading:
            self.set_simple_shading(True)
        names = list(self.urdf.get_actuated_joint_names())
        self._index = [names.index(n) if n in names else -1 for n in JOINT_NAMES]
        self._cfg = np.zeros(len(names))
        pos = np.asarray(screen_pose["position"], float)
        wxyz = np.asarray(screen_pose["wxyz"], float)
        size = float(screen_pose["size"])
        self.screen_view = screen_camera(pos, wxyz)
        self.screen = scene.add_image(
            "/kuri_screen",
            media.screen_placeholder(),
            render_width=size,
            render_height=size,
            format="jpeg",
            jpeg_quality=85,
            position=pos,
            wxyz=wxyz,
            cast_shadow=False,
            receive_shadow=False,
        )
        self.joints = JOINT_NEUTRAL.copy()
        self.set_joints(JOINT_NEUTRAL)
        self.frames_shown = 0
        self.reset_camera()

    def set_shadows(self, on: bool) -> None:
        """Let the lights cast shadows (``on``) or not, in this client's scene (nothing is
        sent when that is already so)."""
        if bool(on) == self.shadows:
            return
        self.shadows = bool(on)
        self.client.scene.configure_default_lights(enabled=True, cast_shadow=self.shadows)

    def set_simple_shading(self, on: bool) -> None:
        """Draw the robot's meshes with flat shading (``on``) or their full look, in this
        client's scene: each mesh is replaced under its own name (its pose follows its
        joint frame, so a playing head goes on moving)."""
        on = bool(on)
        if on == self.simple_shading:
            return
        scene = self.client.scene
        handles: list[Any] = []
        for name, mesh in self._visuals:
            if on:
                rgb = np.asarray(mesh.visual.main_color[:3], dtype=int)
                handles.append(
                    scene.add_mesh_simple(
                        name,
                        np.asarray(mesh.vertices, dtype=np.float32),
                        np.asarray(mesh.faces, dtype=np.uint32),
                        color=(int(rgb[0]), int(rgb[1]), int(rgb[2])),
                        material=SIMPLE_MATERIAL,
                    )
                )
            else:
                handles.append(scene.add_mesh_trimesh(name, mesh))
        viser_compat.set_urdf_meshes(self.urdf, handles)
        self.simple_shading = on

    def reset_camera(self) -> None:
        """Frame Kuri with this client's camera."""
        cam = self.client.camera
        cam.up_direction = (0.0, 0.0, 1.0)
        cam.position = CAMERA_POSITION
        cam.look_at = CAMERA_LOOK_AT

    def look_at_screen(self) -> None:
        """Put this client's camera straight in front of the chest screen, close."""
        position, look_at = self.screen_view
        cam = self.client.camera
        cam.up_direction = (0.0, 0.0, 1.0)
        cam.position = position
        cam.look_at = look_at

    def set_joints(self, q: np.ndarray) -> None:
        """Pose the head: ``q`` is [pan, tilt, eyelids], radians, shape (3,)."""
        q = np.asarray(q, dtype=float)
        for k, i in enumerate(self._index):
            if i >= 0:
                self._cfg[i] = q[k]
        self.urdf.update_cfg(self._cfg.copy())
        self.joints = q.copy()

    def show_frame(self, frame: np.ndarray) -> None:
        """Show ``frame`` (H, W, 3) uint8 on the chest screen."""
        self.screen.image = np.ascontiguousarray(frame[..., :3])
        self.frames_shown += 1

    def blank_screen(self) -> None:
        """Turn the chest screen dark."""
        self.screen.image = media.screen_placeholder()


class SceneOutput:
    """A ``PlayerOutput`` that renders a playback into one page.

    Joints update the URDF, frames the screen plane, and the sound becomes an ``<audio
    autoplay>`` element set by ``set_audio_html``.

    Args:
        scene: The page's robot scene.
        set_audio_html: Puts an HTML snippet into the page's sound slot.
        on_status: Receives a one-line playback status (at most 5 times a second).
        on_joints_text: Receives the joint readout (for the "Advanced" fold), as often.
    """

    def __init__(
        self,
        scene: RobotScene,
        *,
        set_audio_html: Callable[[str], None],
        on_status: Callable[[str], None],
        on_joints_text: Callable[[str], None] | None = None,
    ) -> None:
        self.scene = scene
        self._set_audio_html = set_audio_html
        self._on_status = on_status
        self._on_joints_text = on_joints_text
        self._label = ""
        self._last_status = 0.0
        self._last_frame = 0.0
        self._play_id = 0
        self._lock = threading.Lock()
        self._holds = 0
        self._released = False
        self.held_updates = 0
        """Scene updates (joint ticks, screen frames) not sent because a hold was on."""
        self.max_joint_change = 0.0
        """Largest |executed − neutral| seen in the current playback, radians."""

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        """Hold the robot's scene updates while a page callback runs.

        viser's browser applies a batch of messages that holds any scene update only before
        drawing a frame, and a browser drawing in software takes ~100 ms a frame: with the
        robot streaming, the callback's GUI updates wait behind frames. Held, they go in
        batches of their own, applied at once (the robot skips the ticks of the callback's
        ~0.1 s and goes on from where the player is). A callback that starts a playback
        releases the hold at once: its first frame is the answer to the click.
        """
        with self._lock:
            self._holds += 1
            if self._holds == 1:
                self._released = False
        try:
            yield
        finally:
            with self._lock:
                self._holds -= 1

    def _holding(self) -> bool:
        with self._lock:
            return self._holds > 0 and not self._released

    def on_start(self, info: dict) -> None:
        """A playback begins (and any hold ends)."""
        with self._lock:
            self._released = True
            self._label = str(info.get("label") or info.get("title") or "")
            self.max_joint_change = 0.0
        self._set_audio_html("")
        if not info.get("has_visual", True):
            self.scene.blank_screen()
        self._on_status(f"▶ Playing {self._label}".strip())

    def on_joints(self, t: float, commanded: np.ndarray, executed: np.ndarray) -> None:
        """Move the head to the executed joints (unless held: the next tick's pose goes)."""
        if self._holding():
            self.held_updates += 1
        else:
            self.scene.set_joints(executed)
            change = float(np.max(np.abs(np.asarray(executed) - JOINT_NEUTRAL)))
            self.max_joint_change = max(self.max_joint_change, change)
        now = time.monotonic()
        if now - self._last_status >= 0.2:
            self._last_status = now
            pan, tilt, lids = (float(v) for v in executed)
            self._on_status(f"▶ {self._label} · {t:4.1f} s")
            if self._on_joints_text is not None:
                self._on_joints_text(
                    f"Head joints at {t:4.1f} s: pan {pan:+.2f} · tilt {tilt:+.2f} · "
                    f"eyelids {lids:+.2f} rad"
                )

    def on_frame(self, t: float, index: int, frame: np.ndarray) -> None:
        """Show a screen frame (at most ``SCREEN_MAX_HZ`` a second: a browser that decodes
        each image slower than they come would otherwise show none while a try loops)."""
        now = time.monotonic()
        if now - self._last_frame < 1.0 / SCREEN_MAX_HZ:
            return
        if self._holding():
            self.held_updates += 1
            return
        self._last_frame = now
        self.scene.show_frame(frame)

    def on_sound(self, t: float, sound: AuditoryData) -> float | None:
        """Start the sound in the browser."""
        with self._lock:
            self._play_id += 1
            play_id = self._play_id
        self._set_audio_html(media.audio_html(sound, ref=self._label, play_id=play_id))
        return t

    def on_stop(self, t: float, reason: str) -> None:
        """The playback ended."""
        word = {"finished": "Finished", "stopped": "Stopped"}.get(reason, reason)
        self._on_status(f"■ {word}: {self._label} ({t:.1f} s)")
