"""The History tab: every try of the current signal (play any again), undo of the last kept
choice or quick-choice answer, and an A/B compare of two tried options."""

from __future__ import annotations

import html
import threading
import time
from typing import TYPE_CHECKING

from kuri_customizer.app.panels import _Panel, option_button
from kuri_customizer.names import BehaviorRef

if TYPE_CHECKING:
    pass

NOTHING = "(try options first)"
AB_GAP_S = 0.4
"""Pause between A and B in "Play A then B", seconds."""


def ago(t: float, now: float | None = None) -> str:
    """``t`` (unix time) as a person says it: "just now", "5 min ago", "2 h ago"."""
    dt = max(0.0, (time.time() if now is None else now) - t)
    if dt < 60:
        return "just now"
    if dt < 3600:
        return f"{int(dt // 60)} min ago"
    return f"{int(dt // 3600)} h ago"


class HistoryPanel(_Panel):
    """Tries of the current signal, newest first; undo; compare A and B."""

    title = "History"
    icon = "history"

    def build(self) -> None:
        gui = self.gui
        self.intro = gui.add_markdown("")
        self.undo_btn = gui.add_button("Undo last kept choice or answer", icon="arrow-back-up")
        self.undo_btn.on_click(self.page.guard(self._undo))
        self.undo_md = gui.add_markdown("")
        with gui.add_folder("Compare two options"):
            self.a_dd = gui.add_dropdown("A", [NOTHING], initial_value=NOTHING)
            self.b_dd = gui.add_dropdown("B", [NOTHING], initial_value=NOTHING)
            self.play_a = gui.add_button("Play A", icon="player-play", color="gray")
            self.play_b = gui.add_button("Play B", icon="player-play", color="gray")
            self.play_ab = gui.add_button("Play A then B", icon="arrows-exchange")
        self.play_a.on_click(self.page.guard(lambda: self._play("A")))
        self.play_b.on_click(self.page.guard(lambda: self._play("B")))
        self.play_ab.on_click(self.page.guard(self._play_ab))
        self._choices: dict[str, BehaviorRef] = {}
        self._shown: list[BehaviorRef] | None = None
        self._timer: threading.Timer | None = None

    def clear(self) -> None:
        """A new user or signal: show its history."""
        super().clear()
        self._shown = None
        self.refresh()

    def refresh(self) -> None:
        """Show the history of the current signal (rebuilt only when it changed)."""
        session = self.page.session
        if session.user is None:
            return
        items = session.history()
        refs = [r for r, _ in items]
        self.intro.content = (
            f"What you tried for **{session.signal.label}**, newest first. "
            "Click one to play it again (it becomes the current choice)."
            if items
            else f"Nothing tried for **{session.signal.label}** yet."
        )
        if refs == self._shown:
            return
        self._shown = refs
        names = self.page.services.behavior
        self._choices = {
            f"{i + 1}. {names(r).label} ({r.modality.value})": r for i, r in enumerate(refs)
        }
        options = list(self._choices) or [NOTHING]
        a, b = self.a_dd.value, self.b_dd.value
        self.a_dd.options = options
        self.b_dd.options = options
        self.a_dd.value = a if a in options else options[0]
        self.b_dd.value = b if b in options else options[min(1, len(options) - 1)]
        self.new_box()
        with self.page.client.atomic(), self.box:
            for i, (ref, t) in enumerate(items):
                b_ = names(ref)
                label = f"{b_.label} · {ref.modality.value} · {ago(t)}"
                btn = option_button(self.page, b_, label=label, order=i)
                btn.on_click(self.page.guard(lambda ref=ref: self._replay(ref)))

    def _replay(self, ref: BehaviorRef) -> None:
        self.page.session.replay(ref)
        self.page.final.refresh()
        self.page.changed()

    def _undo(self) -> None:
        done = self.page.session.undo()
        if done is None:
            self.undo_md.content = "Nothing to undo for this signal."
            return
        kind, m, ref = done
        what = "left out" if ref is None else html.escape(self.page.services.behavior(ref).label)
        if kind == "finalization":
            self.undo_md.content = f"Undone: the kept {m.value} choice (**{what}**)."
        else:
            self.undo_md.content = f"Undone: your quick-choice answer (**{what}**)."
        self.page.final.refresh()
        self.page.refresh_signal()
        self.page.changed()

    def _ref(self, which: str) -> BehaviorRef | None:
        dd = self.a_dd if which == "A" else self.b_dd
        return self._choices.get(dd.value)

    def _cancel(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _play(self, which: str) -> None:
        self._cancel()
        ref = self._ref(which)
        if ref is None:
            self.page.notify("compare: try some options first", error=True)
            return
        self.page.session.play([ref], label=f"{which}: {self.page.services.behavior(ref).label}")

    def _play_ab(self) -> None:
        a, b = self._ref("A"), self._ref("B")
        if a is None or b is None:
            self.page.notify("compare: try two options first", error=True)
            return
        self._play("A")
        wait = max(1.0, float(self.page.services.behavior(a).duration_s or 0.0)) + AB_GAP_S
        self._timer = threading.Timer(wait, self.page.guard(lambda: self._play("B")))
        self._timer.daemon = True
        self._timer.start()

    def close(self) -> None:
        """The page closed: no B after it."""
        self._cancel()
