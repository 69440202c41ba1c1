"""A real ViserServer with raw websocket clients (no browser): per-client pages and state."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.app import panels
from kuri_customizer.app.server import AppServer, is_loopback
from kuri_customizer.app.session import GALLERY_PAGE
from kuri_customizer.app.viser_compat import button_icon_html, is_removed
from kuri_customizer.errors import KuriError
from kuri_customizer.library.records import JOINT_NEUTRAL
from kuri_customizer.names import Modality, Signal
from tests.harness.headless import HeadlessClient

from .conftest import wait_for

Client = HeadlessClient


def bare_viser_messages() -> set[str]:
    """The message types a ViserServer with nothing added sends a new client."""
    import viser

    server = viser.ViserServer(port=0, verbose=False)
    try:
        c = Client(f"ws://127.0.0.1:{server.get_port()}")
        time.sleep(0.5)
        c.close()
        return set(c.types)
    finally:
        server.stop()


@pytest.fixture
def app(fake_services):
    server = AppServer(fake_services.data_dir, port=0, services=fake_services).start()
    yield server
    server.stop()


def connect_page(app: AppServer, url: str | None = None):
    before = set(app.pages)
    client = Client(url or f"ws://127.0.0.1:{app.port}")
    new = wait_for(lambda: set(app.pages) - before)
    page = app.pages[next(iter(new))]
    wait_for(lambda: page.built and page.session.player is not None)
    return client, page


def test_two_users_get_their_own_robot_and_state(app):
    c1, alice = connect_page(app)
    c2, bob = connect_page(app)
    try:
        alice.open_user("alice")
        bob.open_user("bob")
        assert alice.scene is not bob.scene
        assert alice.session.player is not bob.session.player
        shown = (
            alice.session.results[Modality.KINETIC].refs
            or alice.session.search(Modality.KINETIC, "").refs
        )
        alice.explore.show_modality(Modality.KINETIC, search=True)
        ref = alice.session.results[Modality.KINETIC].refs[0]
        alice.explore._try(ref)
        assert alice.scene is not None and bob.scene is not None
        assert not np.allclose(alice.scene.joints, JOINT_NEUTRAL)  # alice's head moved
        assert np.allclose(bob.scene.joints, JOINT_NEUTRAL)  # bob's did not
        assert alice.output is not None and alice.output.max_joint_change > 0.1
        assert app.services.store.presented_sets(user="bob") != []
        assert all(p.user == "alice" for p in app.services.store.presented_sets(user="alice"))
        assert shown
    finally:
        c1.close()
        c2.close()


def test_a_reloaded_page_offers_the_profile_opened_last(app):
    c1, first = connect_page(app)
    assert first.who_dd.value == "(new profile)"
    first.open_user("carol")
    first.open_user("dave")
    c1.close()  # the reload: the old page goes, a new one comes
    c2, again = connect_page(app)
    try:
        assert again.session.user is None  # nothing is logged for anyone before a click
        assert again.who_dd.value == "dave" and "dave" in again.who_md.content
        again._open_profile()
        assert again.session.user == "dave"
        assert app.services.last_user() == "dave"
    finally:
        c2.close()


def test_an_answered_quick_choice_brings_the_next_question(app):
    c, page = connect_page(app)
    try:
        page.open_user("erin")
        page.quick._ask()
        first = list(page.session.quick.refs)
        page.quick._answer(1)
        store = app.services.store
        (answer,) = store.query_answers(user="erin")
        assert [str(r) for r in answer.options] == [str(r) for r in first]
        queries = [p for p in store.presented_sets(user="erin") if p.context == "query"]
        assert len(queries) == 2 and page.session.quick is not None  # asked at once
        assert list(page.session.quick.refs) == list(queries[-1].shown)
        page.quick._answer(None)  # and again after "none of these"
        assert len(store.query_answers(user="erin")) == 2 and page.session.quick is not None
    finally:
        c.close()


def test_the_page_lists_exactly_the_presented_set(app):
    c, page = connect_page(app)
    try:
        page.open_user("carol")
        # One page view of the list = one presented set (setting widgets logs nothing more).
        assert len(app.services.store.presented_sets(user="carol")) == 1
        page.explore.show_modality(Modality.AUDITORY, search=True)
        assert len(app.services.store.presented_sets(user="carol")) == 2
        page.explore.show_modality(Modality.VISUAL, search=True)
        page.explore.query.value = "beep"
        page.explore._search()
        shown = page.session.results[Modality.VISUAL].shown_refs
        assert list(page.explore.buttons) == [str(r) for r in shown]
        sets = app.services.store.presented_sets(user="carol", modality=Modality.VISUAL)
        assert list(sets[-1].shown) == shown
        assert "data-ref" in (button_icon_html(page.explore.buttons[str(shown[0])]) or "")
    finally:
        c.close()


def test_a_search_that_finds_nothing_does_not_empty_the_next_signal(app):
    c, page = connect_page(app)
    try:
        page.open_user("nina")
        page.explore.show_modality(Modality.VISUAL, search=True)
        page.explore.query.value = "zzzz-no-such-word"
        page.explore._search()
        assert page.explore.buttons == {}  # nothing found: no tile shown
        assert not any(t.visible for t in page.explore.tiles)
        page._signal_clicked(Signal.SEARCHING)
        listed = page.session.results[Modality.VISUAL]
        shown = listed.shown_refs
        assert len(listed.refs) == 100 and len(shown) == GALLERY_PAGE
        assert list(page.explore.buttons) == [str(r) for r in shown]
        assert all(t.visible for t in page.explore.tiles[:GALLERY_PAGE])
        assert page.explore.query.value == ""  # the search box says what the list is
        # and a reload (a new page of the same user) shows a list too
        c2, again = connect_page(app)
        try:
            again.open_user("nina")
            assert len(again.explore.buttons) == GALLERY_PAGE
        finally:
            c2.close()
    finally:
        c.close()


def test_a_new_list_updates_the_gallery_tiles_in_place(app):
    c, page = connect_page(app)
    try:
        page.open_user("olga")
        page.explore.show_modality(Modality.VISUAL, search=True)
        # the whole list shown (Show more), so the next, shorter list hides places
        while page.explore.more_btn.visible:
            page.explore._more()
        tiles = list(page.explore.tiles)
        assert len(tiles) == 100 and not page.explore.more_btn.visible
        # the first list's 100 tiles reach the client before the window is opened
        wait_for(lambda: c.types.count("GuiButtonMessage") >= 100)
        time.sleep(0.3)
        types_before = len(c.types)
        page.explore.query.value = "beep"
        page.explore._search()
        shown = page.session.results[Modality.VISUAL].shown_refs
        assert 0 < len(shown) < 100
        assert page.explore.tiles == tiles  # the same tiles: none removed or added
        assert [t.visible for t in tiles] == [i < len(shown) for i in range(100)]
        for i, ref in enumerate(shown):
            assert f'data-ref="{ref}"' in (button_icon_html(tiles[i]) or "")
            assert tiles[i].label.startswith(app.services.behavior(ref).label)
        wait_for(lambda: len(c.types) > types_before)
        time.sleep(0.3)
        sent = c.types[types_before:]
        assert not any(is_removed(t) for t in tiles)
        # Removing and re-adding the gallery would send one of each per tile (100); other panels
        # may add or remove a few meanwhile (e.g. Suggestions, when a learning warm-up ends).
        assert sent.count("GuiRemoveMessage") < 10, sent.count("GuiRemoveMessage")
        assert sent.count("GuiButtonMessage") < 10, sent.count("GuiButtonMessage")
        # a click on a tile's place tries the option now shown there
        page.explore._try_place(1)
        assert page.session.candidates[page.session.signal][Modality.VISUAL] == shown[1]
        assert tiles[1].color == panels.CURRENT_COLOR and tiles[0].color is None
    finally:
        c.close()


def test_the_gallery_shows_a_page_and_show_more_adds_the_next(app):
    """A list of 100 shows GALLERY_PAGE tiles and a "Show more" button saying how many more;
    each press adds a page of tiles after the shown ones (the first keep their places) and
    logs the new view; with all shown the button goes."""
    c, page = connect_page(app)
    try:
        page.open_user("pia")
        page.explore.show_modality(Modality.KINETIC, search=True)
        listed = page.session.results[Modality.KINETIC]
        more = page.explore.more_btn
        assert len(listed.refs) == 100 and len(page.explore.buttons) == GALLERY_PAGE
        assert (
            more.visible and more.label == f"Show {GALLERY_PAGE} more ({GALLERY_PAGE} of 100 shown)"
        )
        first = list(page.explore.tiles)
        n_sets = len(app.services.store.presented_sets(user="pia"))
        page.explore._more()
        assert page.explore.tiles[:GALLERY_PAGE] == first
        assert list(page.explore.buttons) == [str(r) for r in listed.refs[: 2 * GALLERY_PAGE]]
        assert len(app.services.store.presented_sets(user="pia")) == n_sets + 1
        while more.visible:
            page.explore._more()
        assert list(page.explore.buttons) == [str(r) for r in listed.refs]
        page.explore._try_place(99)  # the last place tries the last option
        assert page.session.candidates[page.session.signal][Modality.KINETIC] == listed.refs[99]
        page.explore._search()  # a new list: a page again
        assert more.visible and len(page.explore.buttons) == GALLERY_PAGE
    finally:
        c.close()


def test_two_tabs_of_one_user_share_state(app):
    c1, tab1 = connect_page(app)
    c2, tab2 = connect_page(app)
    try:
        tab1.open_user("dana")
        tab2.open_user("dana")
        tab1.explore.show_modality(Modality.AUDITORY, search=True)
        ref = tab1.session.results[Modality.AUDITORY].refs[2]
        tab1.explore._try(ref)
        tab1.final._keep(Modality.AUDITORY)
        assert tab2.session.candidates[Signal.IDLE][Modality.AUDITORY] == ref
        assert "auditory ✓" in tab2.signal_md.content
        assert "✓" in tab2.final.summary.content
    finally:
        c1.close()
        c2.close()


def test_visual_try_updates_the_screen_and_sound_makes_an_audio_element(app):
    c, page = connect_page(app)
    try:
        page.open_user("erin")
        page.explore.show_modality(Modality.VISUAL, search=True)
        page.explore._try(page.session.results[Modality.VISUAL].refs[0])
        # 8 frames arrive at once from the test player; the screen takes at most
        # SCREEN_MAX_HZ a second, so a slow browser is never flooded
        assert page.scene is not None and 1 <= page.scene.frames_shown < 8
        page.explore.show_modality(Modality.AUDITORY, search=True)
        page.explore._try(page.session.results[Modality.AUDITORY].refs[0])
        assert "<audio" in page.audio.content and 'data-duration="0.5000"' in page.audio.content
        page.explore.show_modality(Modality.KINETIC, search=True)
        page.explore._try(page.session.results[Modality.KINETIC].refs[0])
        assert page.audio.content == ""  # a new try silences the previous sound
    finally:
        c.close()


def test_default_user_opens_on_first_unfinished_signal(fake_services):
    fake_services.store.user("fay", create=True)
    for m in Modality:
        fake_services.store.finalize("fay", "idle", m, None)
    server = AppServer(fake_services.data_dir, port=0, user="fay", services=fake_services)
    server.start()
    try:
        c, page = connect_page(server)
        assert page.session.user == "fay"
        assert page.session.signal == Signal.SEARCHING
        assert len(page.explore.buttons) == GALLERY_PAGE
        c.close()
    finally:
        server.stop()


def test_non_loopback_host_requires_the_token(fake_services):
    server = AppServer(fake_services.data_dir, host="0.0.0.0", port=0, services=fake_services)
    assert server.token
    server.start()
    try:
        assert "kuri-token-" in server.url and server.token in server.url
        bad = Client(f"ws://127.0.0.1:{server.port}/")
        wait_for(lambda: server.rejected)
        assert server.pages == {}
        time.sleep(0.3)
        # At most viser's own end-of-backlog marker: no scene, no GUI.
        # Only what a bare viser server sends anyone (its default world frame and
        # background): none of the app's scene (robot, screen) and none of its GUI.
        assert set(bad.types) <= bare_viser_messages(), bad.types
        assert not any(t.startswith("Gui") and "Panel" not in t for t in bad.types)
        bad.close()
        good, page = connect_page(server, f"ws://127.0.0.1:{server.port}/kuri-token-{server.token}")
        assert page.built
        wait_for(lambda: good.bytes > 10_000)  # the robot, the panels...
        good.close()
    finally:
        server.stop()


def test_loopback_and_bad_options():
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")
    with pytest.raises(KuriError, match="--backend"):
        AppServer(Path("."), backend="bullet")
    with pytest.raises(KuriError, match="--port"):
        AppServer(Path("."), port=70000)


def test_library_progress_is_shown_until_the_panels_can_be_built(fake_services):
    from kuri_customizer.app.services import LibraryStatus

    fake_services.status = LibraryStatus(ready=False, message="Building: visual 10/100")
    server = AppServer(fake_services.data_dir, port=0, services=fake_services)
    server.start(open_library=False)
    try:
        before = set(server.pages)
        c = Client(f"ws://127.0.0.1:{server.port}")
        page = server.pages[next(iter(wait_for(lambda: set(server.pages) - before)))]
        assert not page.built and "visual 10/100" in page.lib_md.content
        server._progress(
            LibraryStatus(ready=False, message="Building: visual 50/100", fraction=0.5)
        )
        assert page.lib_bar.value == 50.0 and not page.built
        fake_services.status = LibraryStatus(ready=True, message="Library ready", fraction=1.0)
        server._progress(fake_services.status)
        assert page.built and not page.lib_folder.visible
        c.close()
    finally:
        server.stop()


def test_a_page_draws_without_shadows_until_asked(app):
    """Shadows double a software-drawn frame: a new page's lights cast none; the Advanced
    fold's switch turns them on and off again, in that page's scene only."""
    c = Client(f"ws://127.0.0.1:{app.port}", keep={"EnableLightsMessage"})
    before = set(app.pages)
    new = wait_for(lambda: set(app.pages) - before)
    page = app.pages[next(iter(new))]
    wait_for(lambda: page.built)
    other, page2 = connect_page(app)
    try:
        wait_for(lambda: c.kept)
        assert [(m["enabled"], m["cast_shadow"]) for m in c.kept] == [(True, False)]
        assert page.scene is not None and page.shadows_cb.value is False
        c.set_value(page.shadows_cb, True)
        wait_for(lambda: len(c.kept) == 2)
        assert c.kept[-1]["cast_shadow"] is True and page.scene.shadows
        assert page2.scene is not None and not page2.scene.shadows  # the other page's
        c.set_value(page.shadows_cb, False)
        wait_for(lambda: len(c.kept) == 3)
        assert c.kept[-1]["cast_shadow"] is False
    finally:
        c.close()
        other.close()


def test_simple_shading_redraws_the_robot_flat_and_the_profile_remembers_it(app):
    """The Advanced fold's "Simple shading" puts every robot mesh back, under its own name, in
    viser's toon material (half a software-drawn frame), and the head still moves; switched
    off, the meshes are the model's own again. A profile remembers both display switches: a
    new page of the same profile opens with them as left, another profile's does not."""
    c = Client(f"ws://127.0.0.1:{app.port}", keep={"MeshMessage", "GlbMessage"})
    before = set(app.pages)
    page = app.pages[next(iter(wait_for(lambda: set(app.pages) - before)))]
    wait_for(lambda: page.built and page.session.player is not None)
    scene = page.scene
    assert scene is not None
    robot = [name for name, _ in scene._visuals]
    try:
        wait_for(lambda: {m["name"] for m in c.kept} >= set(robot))
        first = {m["name"]: m["type"] for m in c.kept if m["name"] in robot}
        assert set(first.values()) == {"GlbMessage"}  # the model's own look at first
        page.open_user("tess")
        assert page.shading_cb.value is False and not scene.simple_shading
        n = len(c.kept)
        c.set_value(page.shading_cb, True)
        wait_for(lambda: len(c.kept) >= n + len(robot))
        flat = [m for m in c.kept[n:] if m["name"] in robot]
        assert sorted(m["name"] for m in flat) == sorted(robot)
        assert {(m["type"], m["props"]["material"]) for m in flat} == {("MeshMessage", "toon5")}
        assert scene.simple_shading
        body = next(m for m in flat if m["name"].endswith("body"))
        assert tuple(body["props"]["color"]) == (189, 200, 202)  # the model's own colour
        q = JOINT_NEUTRAL + np.array([0.3, -0.1, 0.2])
        scene.set_joints(q)  # the frames the new meshes hang from still follow the joints
        assert np.allclose(scene.joints, q)
        c.set_value(page.shadows_cb, True)
        wait_for(lambda: scene.shadows)
        stored = app.services.ui_state("tess")["display"]
        assert stored == {"shadows": True, "simple_shading": True}

        other, page2 = connect_page(app)
        try:
            assert page2.scene is not None and not page2.scene.simple_shading
            page2.open_user("tess")  # the same profile, as after a reload
            assert page2.scene.simple_shading and page2.scene.shadows
            assert page2.shading_cb.value is True and page2.shadows_cb.value is True
            page2.open_user("ursula")  # someone else's profile: the defaults
            assert not page2.scene.simple_shading and not page2.scene.shadows
            assert page2.shading_cb.value is False and page2.shadows_cb.value is False
        finally:
            other.close()

        n = len(c.kept)
        c.set_value(page.shading_cb, False)
        wait_for(lambda: len(c.kept) >= n + len(robot))
        assert {m["type"] for m in c.kept[n:] if m["name"] in robot} == {"GlbMessage"}
        assert not scene.simple_shading
    finally:
        c.close()


def test_launch_shading_auto_is_simple_only_for_a_local_browser_without_a_gpu(tmp_path):
    from kuri_customizer.app.scene import simple_shading_by_default

    def dev(*names: str) -> Path:
        """A /dev with these entries (``dri/...`` inside a dri folder)."""
        root = tmp_path / f"dev{len(list(tmp_path.iterdir()))}"
        root.mkdir()
        for name in names:
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).touch()
        return root

    def auto(**kw) -> bool:
        return simple_shading_by_default("auto", **kw)

    none, display_only = dev("null"), dev("dri/card0")
    assert auto(local=True, platform="linux", dev=none)  # no GPU device at all
    assert auto(local=True, platform="linux", dev=display_only)  # a card without render node
    for gpu in (dev("dri/card0", "dri/renderD128"), dev("nvidia0", "nvidiactl"), dev("dxg")):
        assert not auto(local=True, platform="linux", dev=gpu)
    assert not auto(local=False, platform="linux", dev=none)  # the browser is elsewhere
    assert not auto(local=True, platform="darwin", dev=none)
    assert simple_shading_by_default("simple", local=False)
    assert not simple_shading_by_default("full", local=True, platform="linux", dev=none)
    with pytest.raises(KuriError, match="--shading: unknown 'flat'"):
        simple_shading_by_default("flat", local=True)


def test_a_server_default_shading_opens_pages_with_it_until_a_profile_sets_it(fake_services):
    server = AppServer(fake_services.data_dir, port=0, services=fake_services, shading="simple")
    server.start()
    try:
        c, page = connect_page(server)
        try:
            assert page.scene is not None and page.scene.simple_shading  # before any profile
            assert page.shading_cb.value is True
            page.open_user("vera")
            assert page.scene.simple_shading and page.session.display["simple_shading"]
            assert server.services.ui_state("vera")["display"] == {}  # nothing set: default
            c.set_value(page.shading_cb, False)
            wait_for(lambda: not page.scene.simple_shading)
            assert server.services.ui_state("vera")["display"] == {"simple_shading": False}
            page.open_user("walt")  # another profile: the server's default again
            assert page.scene.simple_shading and page.shading_cb.value is True
            page.open_user("vera")  # and vera's own choice back
            assert not page.scene.simple_shading and page.shading_cb.value is False
        finally:
            c.close()
    finally:
        server.stop()
    with pytest.raises(KuriError, match="--shading"):
        AppServer(fake_services.data_dir, port=0, services=fake_services, shading="flat")


def test_a_callback_holds_the_robot_stream_and_a_playback_releases_it(app):
    """While a page callback runs, the robot's joint ticks and screen frames are not sent, so
    the callback's GUI updates reach the browser in batches of their own; a callback that
    starts a playback is not held (its first frame answers the click)."""
    c, page = connect_page(app)
    out, scene = page.output, page.scene
    assert out is not None and scene is not None
    q1, q2 = JOINT_NEUTRAL + 0.2, JOINT_NEUTRAL - 0.1
    frame = np.full((8, 8, 3), 200, np.uint8)
    try:
        seen = []

        def callback() -> None:
            out.on_joints(0.0, q1, q1)  # the player ticks while the callback runs
            out.on_frame(0.0, 0, frame)
            seen.append((scene.joints.copy(), scene.frames_shown))

        n0 = scene.frames_shown
        page.guard(callback)()
        assert np.allclose(seen[0][0], JOINT_NEUTRAL) and seen[0][1] == n0
        assert out.held_updates == 2
        out.on_joints(0.1, q1, q1)  # after it: the next tick goes
        assert np.allclose(scene.joints, q1)

        def try_it() -> None:
            out.on_start({"label": "a try"})  # a playback begins: the hold ends
            out.on_joints(0.0, q2, q2)
            out.on_frame(0.0, 0, frame)
            seen.append((scene.joints.copy(), scene.frames_shown))

        page.guard(try_it)()
        assert np.allclose(seen[1][0], q2) and seen[1][1] == n0 + 1
        assert out.held_updates == 2
    finally:
        c.close()
