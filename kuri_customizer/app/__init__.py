"""The customization app in the browser (``kuri-customizer launch``).

    from kuri_customizer.app import AppServer
    app = AppServer(data_dir, user="alice").start()
    print(app.url)

Modules: ``server`` (one viser server, one page per connected browser, the access token),
``page`` and ``panels`` (the widgets of one page), ``session`` (the per-page controller that
commits every event), ``scene`` (Kuri, the floor, the chest screen, the player output),
``media`` (thumbnails and sounds for the browser) and ``services`` (the only module that
touches the library, store, robot, learning and export layers).
"""

from kuri_customizer.app.server import AppServer

__all__ = ["AppServer"]
