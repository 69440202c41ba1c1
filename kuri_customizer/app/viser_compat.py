"""The viser internals the app relies on, each behind one named function.

viser 1.1 has no public way to put raw HTML in a button, to read the request path of a
client's websocket, or to forget the URDF joint frames a mesh replaced. The app reaches its
private attributes for those, here and nowhere else. Each function checks the attribute is
there and raises :class:`ViserInternalsError` (naming the installed viser) when it is not;
:func:`check_version` warns when the installed viser is not the release this was written
against. tests/app/test_viser_compat.py checks every attribute on real viser objects.
"""

from __future__ import annotations

import asyncio
import importlib.metadata
import warnings
from typing import Any

WRITTEN_AGAINST = (1, 1)
"""The viser release (major, minor) whose internals this module reaches."""


class ViserInternalsError(RuntimeError):
    """The installed viser lacks a private attribute the app needs (viser changed it)."""


def viser_version() -> str:
    """The installed viser's version string (from its distribution metadata)."""
    return importlib.metadata.version("viser")


def written_against(version: str) -> bool:
    """Whether ``version`` ("1.1.1") is a release of :data:`WRITTEN_AGAINST` (1.1.x)."""
    parts = version.split(".")
    try:
        return (int(parts[0]), int(parts[1])) == WRITTEN_AGAINST
    except (IndexError, ValueError):
        return False


def check_version() -> bool:
    """Warn (``RuntimeWarning``) when the installed viser is not 1.1.x; True when it is."""
    version = viser_version()
    if written_against(version):
        return True
    major, minor = WRITTEN_AGAINST
    warnings.warn(
        f"viser {version} is installed; kuri-customizer reaches viser internals written "
        f"against {major}.{minor}.x (tests/app/test_viser_compat.py checks them); "
        f'expected: pip install "viser>={major}.{minor},<{major}.{minor + 1}"',
        RuntimeWarning,
        stacklevel=2,
    )
    return False


def _require(obj: Any, name: str, what: str) -> Any:
    """``obj.<name>``, or a :class:`ViserInternalsError` saying viser no longer has it."""
    try:
        return getattr(obj, name)
    except AttributeError:
        major, minor = WRITTEN_AGAINST
        raise ViserInternalsError(
            f"viser {viser_version()}: {what} has no {name!r} (written against viser "
            f"{major}.{minor}.x); app/viser_compat.py needs updating for this viser"
        ) from None


# ------------------------------------------------------------------ buttons
def button_icon_html(button: Any) -> str | None:
    """The raw HTML a GUI button shows at its left (viser's private ``_icon_html`` prop)."""
    return _require(button, "_icon_html", "GuiButtonHandle")


def set_button_icon_html(button: Any, html: str | None) -> None:
    """Show ``html`` at the left of a GUI button, in place of an icon.

    viser sends a handle's assignment to the page only for names its props declare; any other
    name would be stored silently on the handle, so the prop is checked first.
    """
    _require(button, "_icon_html", "GuiButtonHandle")
    button._icon_html = html


# ---------------------------------------------------------------- websockets
def _live_connections(server: Any) -> dict[int, Any]:
    websock = _require(server, "_websock_server", "ViserServer")
    return _require(websock, "_live_connections", "WebsockServer")


def client_request_path(server: Any, client_id: int) -> str | None:
    """The path (query string included) a client's websocket was opened with; None once the
    client is gone."""
    conn = _live_connections(server).get(client_id)
    if conn is None:
        return None
    request = _require(conn, "request", "the websocket connection")
    return None if request is None else str(request.path)


def close_client(server: Any, client_id: int, code: int, reason: str) -> bool:
    """Close a client's websocket with ``code`` / ``reason`` (from any thread); False when
    the client is already gone."""
    conn = _live_connections(server).get(client_id)
    if conn is None:
        return False
    asyncio.run_coroutine_threadsafe(conn.close(code, reason), server.get_event_loop())
    return True


# ---------------------------------------------------------------------- URDF
def is_removed(handle: Any) -> bool:
    """Whether a scene node handle was removed (by ``remove()`` or by a node of its name)."""
    return bool(_require(_require(handle, "_impl", type(handle).__name__), "removed", "_impl"))


def urdf_joint_frames(urdf: Any) -> tuple[list[Any], list[Any]]:
    """A ViserUrdf's joint frames and the URDF joints they follow, in ``update_cfg`` order."""
    frames = _require(urdf, "_joint_frames", "ViserUrdf")
    joints = _require(urdf, "_joint_map_values", "ViserUrdf")
    return list(frames), list(joints)


def set_urdf_joint_frames(urdf: Any, frames: list[Any], joints: list[Any]) -> None:
    """Make a ViserUrdf's ``update_cfg`` pose exactly ``frames`` (following ``joints``)."""
    urdf_joint_frames(urdf)
    urdf._joint_frames = list(frames)
    urdf._joint_map_values = list(joints)


def urdf_visuals(urdf: Any) -> list[tuple[Any, Any]]:
    """A ViserUrdf's visual mesh handles, each with its trimesh in its link's frame.

    ViserUrdf adds one mesh per geometry of its yourdfpy scene, in the scene's order, posed
    by the geometry's transform to its parent frame (at ``scale``); the same is done here,
    so a mesh added under a handle's name in place of it shows the same shape there.
    """
    handles = list(_require(urdf, "_meshes", "ViserUrdf"))
    model = _require(urdf, "_urdf", "ViserUrdf")
    scale = float(_require(urdf, "_scale", "ViserUrdf"))
    scene = model.scene
    geometry = list(scene.geometry.items())
    if len(geometry) != len(handles):
        raise ViserInternalsError(
            f"viser {viser_version()}: ViserUrdf holds {len(handles)} meshes for "
            f"{len(geometry)} visual geometries; app/viser_compat.py needs updating"
        )
    out = []
    for handle, (link, mesh) in zip(handles, geometry, strict=True):
        posed = mesh.copy()
        posed.apply_scale(scale)
        posed.apply_transform(model.get_transform(link, scene.graph.transforms.parents[link]))
        out.append((handle, posed))
    return out


def set_urdf_meshes(urdf: Any, handles: list[Any]) -> None:
    """Make ``handles`` the meshes a ViserUrdf shows and removes (``remove()``)."""
    _require(urdf, "_meshes", "ViserUrdf")
    urdf._meshes = list(handles)
