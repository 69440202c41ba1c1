"""The viser internals app/viser_compat.py reaches exist on real viser objects.

These fail loudly when an upgrade of viser renames or drops one of them: update
app/viser_compat.py (and its ``WRITTEN_AGAINST``) before widening the viser pin.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import viser
from viser.extras import ViserUrdf

from kuri_customizer.app import viser_compat
from kuri_customizer.app.viser_compat import ViserInternalsError
from kuri_customizer.robot.model import urdf_path
from tests.harness.headless import HeadlessClient

from .conftest import wait_for


@pytest.fixture
def server():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


def open_client(server: viser.ViserServer, path: str = "/") -> tuple[HeadlessClient, int]:
    """A page without a browser in ``server`` and the client id viser gave it."""
    client = HeadlessClient(f"ws://127.0.0.1:{server.get_port()}{path}")
    clients = wait_for(lambda: server.get_clients())
    return client, next(iter(clients))


def test_the_installed_viser_is_the_release_the_internals_were_written_against():
    assert viser_compat.written_against(viser.__version__), viser.__version__
    assert viser_compat.viser_version() == viser.__version__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert viser_compat.check_version()


def test_another_viser_release_is_told_apart_and_warned_about(monkeypatch):
    assert viser_compat.written_against("1.1.0")
    assert not viser_compat.written_against("1.2.0")
    assert not viser_compat.written_against("2.0")
    assert not viser_compat.written_against("dev")
    monkeypatch.setattr(viser_compat, "viser_version", lambda: "1.2.0")
    with pytest.warns(RuntimeWarning, match=r"viser 1\.2\.0 .*1\.1\.x"):
        assert not viser_compat.check_version()


def test_a_real_button_takes_raw_icon_html(server):
    button = server.gui.add_button("Try")
    assert "_icon_html" in vars(type(button._impl.props)).get("__dataclass_fields__", {})
    viser_compat.set_button_icon_html(button, '<img data-ref="kinetic:1">')
    assert viser_compat.button_icon_html(button) == '<img data-ref="kinetic:1">'
    assert button._impl.props._icon_html == '<img data-ref="kinetic:1">'


def test_a_real_client_connection_gives_its_request_path_and_can_be_closed(server):
    client, client_id = open_client(server, "/kuri-token-abc?x=1")
    try:
        assert isinstance(server._websock_server._live_connections, dict)
        assert viser_compat.client_request_path(server, client_id) == "/kuri-token-abc?x=1"
        assert viser_compat.client_request_path(server, client_id + 1000) is None
        assert viser_compat.close_client(server, client_id, 1008, "access token required")
        wait_for(lambda: viser_compat.client_request_path(server, client_id) is None)
        assert wait_for(lambda: client.ws.close_code) == 1008
        assert not viser_compat.close_client(server, client_id, 1008, "gone")
    finally:
        client.close()


def test_a_real_urdf_exposes_its_joint_frames_and_their_removal(server):
    urdf = ViserUrdf(server, urdf_path(), root_node_name="/kuri")
    frames, joints = viser_compat.urdf_joint_frames(urdf)
    assert frames and len(frames) == len(joints)
    assert not any(viser_compat.is_removed(f) for f in frames)
    frames[-1].remove()
    assert viser_compat.is_removed(frames[-1])
    viser_compat.set_urdf_joint_frames(urdf, frames[:-1], joints[:-1])
    assert viser_compat.urdf_joint_frames(urdf) == (frames[:-1], joints[:-1])
    urdf.update_cfg(np.zeros(len(urdf.get_actuated_joint_names())))


def test_a_real_urdf_gives_its_meshes_posed_as_shown_and_takes_new_ones(server):
    urdf = ViserUrdf(server, urdf_path(), root_node_name="/kuri")
    visuals = viser_compat.urdf_visuals(urdf)
    handles = [h for h, _ in visuals]
    assert handles and len({h.name for h in handles}) == len(handles)
    for handle, mesh in visuals:
        assert handle.name.startswith("/kuri/visual")
        assert len(mesh.faces) > 0 and np.all(np.isfinite(mesh.vertices))
    # posed in its parent frame as ViserUrdf posed it: the two wheels (one cylinder shape,
    # centred at its origin) sit either side of base_link
    centre = {h.name.rsplit("/", 1)[-1]: m.bounds.mean(axis=0) for h, m in visuals}
    assert centre["wheel_left"][1] > 0.05 and centre["wheel_right"][1] < -0.05
    new = [server.scene.add_mesh_simple(h.name, m.vertices, m.faces) for h, m in visuals]
    assert all(viser_compat.is_removed(h) for h in handles)  # replaced by name
    viser_compat.set_urdf_meshes(urdf, new)
    assert [h for h, _ in viser_compat.urdf_visuals(urdf)] == new


def test_a_missing_internal_names_viser_and_the_attribute():
    class Bare:
        """A viser object as a release without the internals would build it."""

    with pytest.raises(ViserInternalsError, match=r"viser 1\.1\.\d+: ViserServer has no"):
        viser_compat.client_request_path(Bare(), 1)
    with pytest.raises(ViserInternalsError, match="_icon_html"):
        viser_compat.set_button_icon_html(Bare(), "<b>x</b>")
    with pytest.raises(ViserInternalsError, match="_joint_frames"):
        viser_compat.urdf_joint_frames(Bare())
    with pytest.raises(ViserInternalsError, match="_meshes"):
        viser_compat.urdf_visuals(Bare())
    with pytest.raises(ViserInternalsError, match="_impl"):
        viser_compat.is_removed(Bare())
