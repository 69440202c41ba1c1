"""One connected browser page: its scene, its player, its panels, bound to one user.

Layout (right-hand control panel, top to bottom): Library (only while it builds), Who, Which
signal, Robot (now playing, sound, play whole signal), then tabs Explore · Quick choice ·
Rank · Suggestions · History · Finalize, and an About folder with the credits.
"""

from __future__ import annotations

import contextlib
import html
import threading
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from kuri_customizer.app import panels
from kuri_customizer.app.history import HistoryPanel
from kuri_customizer.app.scene import RobotScene, SceneOutput
from kuri_customizer.app.services import LibraryStatus, Services
from kuri_customizer.app.session import ClientSession
from kuri_customizer.app.suggestpanel import SuggestionsPanel
from kuri_customizer.errors import KuriError
from kuri_customizer.names import MODALITIES, SIGNALS, Signal, parse_signal

if TYPE_CHECKING:
    from viser import ClientHandle

NEW_PROFILE = "(new profile)"

ABOUT_MD = """
**Kuri Customizer** lets you design how a Kuri robot signals that it is *idle*,
*searching*, *has the item* or *has information* for you, from its chest screen (visual),
its sounds (auditory) and its head movements (kinetic).

Every option you try, every quick choice and ranking is saved on this computer and used to
suggest behaviors you are likely to prefer (CLEA: Dennler, Nikolaidis & Matarić, HRI 2025).

**Credits.** Icons of the visual library are from
[Font Awesome Free](https://fontawesome.com) by Fonticons, Inc., licensed
[CC BY 4.0](https://creativecommons.org/licenses/by/4.0/). 3D view by
[viser](https://viser.studio). Physics by MuJoCo / PyBullet.
"""


class Page:
    """The panels and scene of one client.

    Args:
        client: The viser ``ClientHandle``.
        services: Access to the other layers.
        default_user: Open this profile directly (``--user``).
        on_change: Called with (page, user) after an event that other pages of the same user
            should show (a finalization, a new current choice).
    """

    def __init__(
        self,
        client: ClientHandle,
        services: Services,
        *,
        default_user: str | None = None,
        on_change: Callable[[Page, str], None] | None = None,
    ) -> None:
        self.client = client
        # The panels pass icon and colour names as plain strings and set values on handles
        # viser types read-only, so the GUI stays untyped here (the client is typed).
        self.gui: Any = client.gui
        self.services = services
        self.default_user = default_user
        self._on_change = on_change
        self.session = ClientSession(services, client=f"viser:{client.client_id}")
        self.scene: RobotScene | None = None
        self.output: SceneOutput | None = None
        self.built = False
        self._closed = False
        self._lock = threading.RLock()
        self.errors: list[str] = []
        self.gui.configure_theme(
            control_width="large", brand_color=(58, 110, 165), show_share_button=False
        )
        self.gui.set_panel_label("Kuri Customizer")
        self.gui.main_panel.dock_right()
        self.gui.main_panel.set_width(380)
        self._build_scene()
        self._build_library_status()

    # --------------------------------------------------------------- plumbing
    def guard(self, fn: Callable[..., Any]) -> Callable[..., None]:
        """Wrap a callback: a KuriError becomes a notification, anything else is logged."""

        def run(event: Any = None) -> None:
            # viser also calls update callbacks when the server itself sets a value (then the
            # event has no client): those are not clicks and must not log anything.
            if event is not None and getattr(event, "client", None) is None:
                return
            try:
                with (
                    self._lock,
                    self._held(),
                    self.services.learning_batch(self.session.user),
                ):
                    fn()
            except KuriError as exc:
                self.notify(str(exc), error=True)
            except Exception as exc:  # keep the page alive; say what broke
                self.errors.append(traceback.format_exc())
                self.notify(f"{type(exc).__name__}: {exc}", error=True)

        return run

    def _held(self) -> contextlib.AbstractContextManager[None]:
        """The robot's scene held while a callback runs (``SceneOutput.hold``)."""
        return self.output.hold() if self.output is not None else contextlib.nullcontext()

    def notify(self, message: str, *, error: bool = False) -> None:
        """Show a short notification on this page."""
        self.client.add_notification(
            "Something went wrong" if error else "Saved",
            message,
            auto_close_seconds=6.0 if error else 2.5,
            color="red" if error else "green",
        )

    def changed(self) -> None:
        """Tell the other pages of this user that the stored state changed."""
        if self._on_change is not None and self.session.user is not None:
            self._on_change(self, self.session.user)

    # ------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        try:
            urdf, pose = self.services.robot_model()
        except KuriError as exc:  # the model files are missing: the panels still work
            self.errors.append(f"robot model: {exc}")
            return
        display = self.services.default_display
        self.scene = RobotScene(
            self.client,
            urdf=urdf,
            screen_pose=pose,
            shadows=display["shadows"],
            simple_shading=display["simple_shading"],
        )
        self.output = SceneOutput(
            self.scene,
            set_audio_html=self._set_audio,
            on_status=self._set_status,
            on_joints_text=self._set_joints_text,
        )

    def start_player(self) -> None:
        """Create this page's player (physics backend + scene output); may take a second."""
        if self.output is None:
            return
        try:
            player = self.services.make_player([self.output])
        except Exception as exc:
            self.errors.append(f"player: {exc}")
            self._set_status(f"The robot cannot move: {exc}")
            return
        with self._lock:
            if not self._closed:
                self.session.player = player
                return
        player.close()  # the page closed while the player started

    def _set_audio(self, content: str) -> None:
        if self.built:
            self.audio.content = content

    def _set_joints_text(self, text: str) -> None:
        if self.built:
            self.joints_md.content = html.escape(text)

    def _set_status(self, text: str) -> None:
        if self.built:
            self.status.content = html.escape(text)

    # ---------------------------------------------------------------- library
    def _build_library_status(self) -> None:
        self.lib_folder = self.gui.add_folder("Library", order=0)
        with self.lib_folder:
            self.lib_md = self.gui.add_markdown(self.services.status.message)
            self.lib_bar = self.gui.add_progress_bar(
                100.0 * self.services.status.fraction, animated=True
            )
        if self.services.status.ready:
            self.lib_folder.visible = False

    def library_progress(self, status: LibraryStatus) -> None:
        """Show the library's opening progress; builds the panels once it is ready."""
        self.lib_md.content = status.error or status.message
        self.lib_bar.value = max(1.0, 100.0 * status.fraction)
        if status.ready and not self.built:
            self.build()

    # ------------------------------------------------------------------ build
    def build(self) -> None:
        """Build the panels (once the library is ready) and open the default user."""
        with self._lock:
            if self.built:
                return
            self.lib_folder.visible = False
            gui = self.gui
            with gui.add_folder("Who", order=1):
                names = self.services.users()
                last = self.services.last_user()
                last = last if last in names else None
                self.who_dd = gui.add_dropdown(
                    "Profile", [NEW_PROFILE, *names], initial_value=last or NEW_PROFILE
                )
                self.who_name = gui.add_text("New profile name", "")
                self.who_open = gui.add_button("Open profile", icon="user")
                self.who_md = gui.add_markdown(
                    f"Welcome back: press **Open profile** to go on as **{html.escape(last)}**."
                    if last
                    else "Choose your profile or type a new name."
                )
            self.who_open.on_click(self.guard(self._open_profile))
            self.who_dd.on_update(self.guard(self._profile_picked))

            self.signal_folder = gui.add_folder("Which signal", order=2)
            with self.signal_folder:
                self.signal_btns = {
                    s: gui.add_button(s.label, color=panels.IDLE_COLOR) for s in SIGNALS
                }
                self.signal_md = gui.add_markdown("")
            for s, btn in self.signal_btns.items():
                btn.on_click(self.guard(lambda s=s: self._signal_clicked(s)))

            self.robot_folder = gui.add_folder("Robot", order=3)
            with self.robot_folder:
                self.card = gui.add_markdown("")
                self.status = gui.add_markdown("The robot is ready.")
                self.audio = gui.add_html("")
                self.play_whole = gui.add_button("Play whole signal", icon="player-play")
                self.stop_btn = gui.add_button("Stop", icon="player-stop", color="gray")
                self.screen_btn = gui.add_button(
                    "Look at the screen", icon="device-desktop", color="gray"
                )
                self.camera_btn = gui.add_button("Reset view", icon="camera", color="gray")
            self.play_whole.on_click(self.guard(self._play_whole))
            self.stop_btn.on_click(self.guard(self.session.stop))
            self.camera_btn.on_click(self.guard(self._reset_camera))
            with self.robot_folder, gui.add_folder("Advanced", expand_by_default=False):
                self.joints_md = gui.add_markdown("Head joints: not moving.")
                self.shadows_cb = gui.add_checkbox(
                    "Shadows",
                    initial_value=self.scene.shadows if self.scene is not None else False,
                    hint="Shadows under the robot: off by default, because a browser "
                    "without a GPU draws each frame about twice as slowly with them.",
                    disabled=self.scene is None,
                )
                self.shading_cb = gui.add_checkbox(
                    "Simple shading",
                    initial_value=self.scene.simple_shading if self.scene is not None else False,
                    hint="Draw the robot with flat, cartoon-like shading: a browser without "
                    "a GPU draws it about twice as fast, so the page answers sooner while "
                    "the robot moves. Remembered with your profile, as Shadows is.",
                    disabled=self.scene is None,
                )
            self.shadows_cb.on_update(self.guard(self._shadows_changed))
            self.shading_cb.on_update(self.guard(self._shading_changed))
            self.screen_btn.on_click(self.guard(self._look_at_screen))

            # The activities get their own panel on the left, so the options and the robot
            # are visible together.
            self.tabs = gui.add_panel(order=4)
            self.tabs.dock_left()
            self.tabs.set_width(430)
            self.explore = panels.ExplorePanel(self)
            self.quick = panels.QuickChoicePanel(self)
            self.rank = panels.RankPanel(self)
            self.suggest = SuggestionsPanel(self)
            self.history = HistoryPanel(self)
            self.final = panels.FinalizePanel(self)
            with gui.add_folder("About", order=9, expand_by_default=False):
                gui.add_markdown(ABOUT_MD)
            self.built = True
            self._set_enabled(False)
        if self.default_user:
            self.guard(lambda: self.open_user(self.default_user or "", unfinished=True))()

    def _shadows_changed(self) -> None:
        self.set_display("shadows", self.shadows_cb.value)

    def _shading_changed(self) -> None:
        self.set_display("simple_shading", self.shading_cb.value)

    def set_display(self, name: str, on: bool) -> None:
        """Set one of the Advanced fold's display switches for this profile, as its checkbox
        does, and show it."""
        self.session.set_display(name, on)
        self._show_display()

    def _show_display(self) -> None:
        """Put the profile's display switches on this page's scene and checkboxes."""
        display = self.session.display
        if self.scene is not None:
            self.scene.set_shadows(display["shadows"])
            self.scene.set_simple_shading(display["simple_shading"])
        if self.shadows_cb.value != display["shadows"]:
            self.shadows_cb.value = display["shadows"]
        if self.shading_cb.value != display["simple_shading"]:
            self.shading_cb.value = display["simple_shading"]

    def _set_enabled(self, on: bool) -> None:
        """Show the signal, robot and activity panels only once a profile is open."""
        for h in (self.signal_folder, self.robot_folder, self.tabs):
            h.visible = on

    # ----------------------------------------------------------------- who
    def _profile_picked(self) -> None:
        if self.who_dd.value != NEW_PROFILE:
            self.open_user(self.who_dd.value)

    def _open_profile(self) -> None:
        name = self.who_name.value.strip() or (
            self.who_dd.value if self.who_dd.value != NEW_PROFILE else ""
        )
        self.open_user(name)

    def open_user(self, name: str, *, unfinished: bool = False) -> None:
        """Bind this page to ``name`` and show where that user was (with ``unfinished``, the
        first unfinished signal when the remembered one is done)."""
        self.session.select_user(name, unfinished=unfinished)
        user = self.session.user or name
        options = [NEW_PROFILE, *self.services.users()]
        self.who_dd.options = options
        if self.who_dd.value != user:
            self.who_dd.value = user
        self.who_name.value = ""
        self.who_md.content = f"Designing as **{html.escape(user)}**."
        self._show_display()
        self._set_enabled(True)
        self.refresh_signal()
        self.explore.show_modality(self.session.modality, search=True)
        self.final.refresh()
        self.quick.clear()
        self.rank.clear()
        self.suggest.clear()
        self.history.clear()

    # --------------------------------------------------------------- signal
    def _signal_clicked(self, signal: Signal | str) -> None:
        signal = parse_signal(signal) if isinstance(signal, str) else signal
        if signal == self.session.signal:
            return
        self.session.select_signal(signal)
        self.refresh_signal()
        self.explore.show_modality(self.session.modality, search=True)
        self.quick.clear()
        self.rank.clear()
        self.suggest.clear()
        self.history.clear()
        self.final.refresh()

    def refresh_signal(self) -> None:
        """Show the current signal, its description and which modalities are chosen."""
        s = self.session.signal
        panels.mark(self.signal_btns, s)
        finals = self.session.progress()
        rows = []
        for sig in SIGNALS:
            marks = []
            for m in MODALITIES:
                per = finals.get(sig, {})
                if m not in per:
                    marks.append(f"{m.value} ·")
                elif per[m] is None:
                    marks.append(f"{m.value} ✗")
                else:
                    marks.append(f"{m.value} ✓")
            name = f"**{sig.label}**" if sig == s else sig.label
            done = sum(1 for m in MODALITIES if m in finals.get(sig, {}))
            rows.append(f"| {name} | {done}/3 | {' '.join(marks)} |")
        self.signal_md.content = (
            f"*{s.description}*\n\n| signal | decided | modalities |\n|---|---|---|\n"
            + "\n".join(rows)
            + "\n\n✓ chosen · ✗ left out · · not decided yet"
        )
        self.refresh_card()

    def refresh_card(self) -> None:
        """The "current signal" card: the choice per modality, kept (✓), left out (✗) or
        being tried."""
        if not self.built or self.session.user is None:
            return
        sig = self.session.signal
        finals = self.session.progress().get(sig, {})
        current = self.session.candidates[sig]
        rows = []
        for m in MODALITIES:
            if m in finals and finals[m] is None:
                rows.append(f"| {panels.CARD_PART[m]} | ✗ left out |")
                continue
            ref = finals.get(m) or current.get(m)
            if ref is None:
                rows.append(f"| {panels.CARD_PART[m]} | · nothing tried yet |")
                continue
            name = html.escape(self.services.behavior(ref).label)
            state = "✓ kept" if m in finals else "trying"
            rows.append(f"| {panels.CARD_PART[m]} | **{name}** ({state}) |")
        self.card.content = (
            f"**Current signal: {sig.label}**\n\n| part | choice |\n|---|---|\n" + "\n".join(rows)
        )
        self.history.refresh()

    # ---------------------------------------------------------------- robot
    def _play_whole(self) -> None:
        refs = self.session.play_whole_signal()
        names = ", ".join(self.services.behavior(r).label for r in refs)
        self._set_status(f"▶ Playing the whole {self.session.signal.label} signal: {names}")

    def _reset_camera(self) -> None:
        if self.scene is not None:
            self.scene.reset_camera()

    def _look_at_screen(self) -> None:
        if self.scene is not None:
            self.scene.look_at_screen()

    def refresh_from_store(self) -> None:
        """Another page of the same user changed something: show it."""
        with self._lock:
            if not self.built or self.session.user is None:
                return
            self.session.reload_candidates()
            self.refresh_signal()
            self.final.refresh()

    def close(self) -> None:
        """The page closed: stop its player and end its store session."""
        with self._lock:
            self._closed = True
            if self.built:
                self.history.close()
        player = self.session.player
        if player is not None:
            with contextlib.suppress(Exception):
                player.stop()
            with contextlib.suppress(Exception):
                player.close()
        self.session.close()
