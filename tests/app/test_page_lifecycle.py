"""Pages that leave give back what they held; a deleted profile stays deleted (issue 15)."""

from __future__ import annotations

from pathlib import Path

import pytest

from kuri_customizer.app.server import AppServer
from kuri_customizer.app.services import Services
from kuri_customizer.errors import NotFoundError
from kuri_customizer.export.userdata import delete_user
from kuri_customizer.store import Store

from .conftest import FakeLibrary, SyncPlayer
from .test_server import connect_page


@pytest.fixture
def real_open_app(tmp_path: Path):
    """An AppServer whose Services open the store themselves (as ``launch`` does)."""
    thumbs = tmp_path / "thumbs"
    thumbs.mkdir()
    home = tmp_path / "home"
    services = Services(
        home, library=FakeLibrary(thumbs), player_factory=SyncPlayer, learning=False
    )
    app = AppServer(home, port=0, services=services).start()
    yield app
    app.stop()


def test_deleted_user_is_not_recreated_by_a_click_on_their_page(real_open_app) -> None:
    app = real_open_app
    client, page = connect_page(app)
    try:
        page.open_user("bob")
        shown = page.session.search(page.session.modality)
        delete_user(app.services.data_dir, "bob")  # e.g. `user delete bob --yes` meanwhile
        with pytest.raises(NotFoundError, match="no longer exists"):
            page.session.try_option(shown.behaviors[0].ref)
        page.guard(lambda: page.session.try_option(shown.behaviors[1].ref))()  # a click
        assert page.errors == []  # said on the page, not a crash
        with Store.open(app.services.data_dir) as store:
            assert [u.name for u in store.list_users()] == []
    finally:
        client.close()


@pytest.mark.slow
def test_100_pages_in_waves_give_back_memory_and_threads(fresh_home: Path) -> None:
    """100 pages on the real library (learning on, as ``launch``): RSS flat across waves and
    the thread count back after each wave; a normal page still works at the end."""
    from tests.harness.pagewaves import POOL_LIMIT, run_waves

    rows = run_waves(fresh_home, pages=100, wave=10, learning=True)
    assert len(rows) == 11
    assert rows[5]["rss"] - rows[2]["rss"] <= 100, [round(r["rss"]) for r in rows]
    assert all(r["threads"] <= rows[0]["threads"] for r in rows), [r["threads"] for r in rows]
    # Executor workers are reused and bounded (how many depends on the load), never per page,
    # and no page leaves an executor of its own behind.
    assert all(r["pool"] <= POOL_LIMIT for r in rows), [r["pool"] for r in rows]
    assert all(r["pools"] <= rows[0]["pools"] for r in rows), [r["pools"] for r in rows]
    assert rows[-1].get("last_page_ok") == 1.0
    assert rows[-1]["errors"] == 0
