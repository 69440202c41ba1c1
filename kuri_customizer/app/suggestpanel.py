"""The Suggestions tab: whole signals (screen + sound + head) and the current modality's
items, each with its own reason and a score a person reads, and a button to use it.

The words are the share of the modality a suggestion scores above in the user's ordering
(:func:`~kuri_customizer.app.gallery.match_word`); the number itself is in the tooltip.
"""

from __future__ import annotations

import html
from typing import TYPE_CHECKING, Any

from kuri_customizer.app import gallery
from kuri_customizer.app.panels import CARD_PART, _Panel, option_button
from kuri_customizer.names import MODALITIES, BehaviorRef, Modality

if TYPE_CHECKING:
    from kuri_customizer.app.page import Page  # noqa: F401


class SuggestionsPanel(_Panel):
    """The learned top candidates with scores and why.

    Once shown, the list follows the user's answers: after each quick-choice answer and each
    saved ranking the panel is computed and shown again (:meth:`refresh`), for the modality
    it was showing.
    """

    title = "Suggestions"
    icon = "bulb"

    def build(self) -> None:
        self.intro = self.gui.add_markdown(
            "Behaviors you are likely to prefer for this signal, learned from what you and "
            "others tried and chose: first **whole signals** (screen, sound and head together), "
            "then options of the modality you are exploring. **Use** keeps one in your signal."
        )
        self.show = self.gui.add_button("Show suggestions", icon="bulb")
        self.show.on_click(self.page.guard(self._show))
        self.showing: Modality | None = None
        """The modality of the suggestions on display (None: nothing shown)."""
        self.triples: list[dict[Modality, BehaviorRef]] = []
        """The whole signals on display."""
        self.labels: list[str] = []
        """The labels of the per-modality suggestions on display."""

    def clear(self) -> None:
        """Forget the shown suggestions (a new user or signal)."""
        super().clear()
        self.showing = None
        self.triples = []

    def refresh(self, modality: Modality) -> None:
        """Show the suggestions again after an event of ``modality``, if the panel is showing
        that modality's suggestions."""
        if self.showing is not None and self.showing == modality:
            self._show(self.showing)

    def _whole_signals(self) -> list[tuple[dict[Modality, BehaviorRef], float, str]] | str:
        session, services = self.page.session, self.page.services
        user, signal = session.user or "", session.signal
        ready = [services.learning_ready(user, signal, m) for m in MODALITIES]
        if not all(ready):
            for m in MODALITIES:  # schedules the warm-up of the missing modalities
                services.learned(user, signal, m, lambda s: None)
            return (
                "Whole signals appear once all three modalities are prepared: press the "
                "button again in a moment."
            )
        result = services.learned(user, signal, MODALITIES[0], lambda s: s.suggest_signal(signal))
        if result is None:
            return "Whole signals are not available right now: press the button again."

        def name(ref: BehaviorRef) -> str:
            return str(services.behavior(ref).label)

        return [
            (p, sc, w.render(name)) for (p, sc), w in zip(result.triples, result.why, strict=True)
        ]

    def _show(self, modality: Modality | None = None) -> None:
        session, services = self.page.session, self.page.services
        m = modality or session.modality
        result = session.suggestions(m)
        self.showing = m
        whole = self._whole_signals() if not isinstance(result, str) else []
        triples = [] if isinstance(whole, str) else whole
        share = services.learned(
            session.user or "", session.signal, m, lambda s: gallery.shares(s, session.signal, m)
        )
        self.new_box()
        self.triples, self.labels = [], []
        with self.page.client.atomic(), self.box:
            if isinstance(result, str):
                self.gui.add_markdown(html.escape(result))
                return
            order = 0
            self.gui.add_markdown(f"**Whole signals for {session.signal.label}**", order=order)
            if isinstance(whole, str):
                self.gui.add_markdown(f"*{html.escape(whole)}*", order=order + 0.5)
            for n, (parts, score, why) in enumerate(triples[:3]):
                order += 10
                self.triples.append(parts)
                rows = " · ".join(
                    f"{CARD_PART[p]}: **{html.escape(services.behavior(parts[p]).label)}**"
                    for p in MODALITIES
                    if p in parts
                )
                self.gui.add_markdown(f"{n + 1}. {rows}", order=order)
                self.gui.add_markdown(f"*{html.escape(why)}*", order=order + 0.5)
                play = self.gui.add_button(
                    f"Play whole signal {n + 1}",
                    icon="player-play",
                    color="gray",
                    hint=f"score {score:.2f} (the sum of its parts' standardized scores)",
                    order=order + 1,
                )
                play.on_click(self.page.guard(lambda n=n: self._play_triple(n)))
                use = self.gui.add_button(
                    f"Use whole signal {n + 1}", icon="check", order=order + 2
                )
                use.on_click(self.page.guard(lambda n=n: self._use(list(self.triples[n].values()))))
            order += 10
            self.gui.add_markdown(f"**{m.value.capitalize()} options**", order=order)
            for k, s in enumerate(result):
                order += 10
                b = services.behavior(s.ref)
                pct = (share or {}).get(s.ref)
                word = gallery.match_word(pct) if pct is not None else "possible"
                detail = f"score {s.score:.2f}" + (
                    f", above {100 * pct:.1f} % of the library" if pct is not None else ""
                )
                self.labels.append(f"{k + 1}. {b.label} — {word}")
                btn = option_button(
                    self.page,
                    b,
                    label=self.labels[-1],
                    order=order,
                    large=True,
                    hint=f"{word}: {detail}. {b.description}",
                )
                btn.on_click(self.page.guard(lambda ref=s.ref: self._try(ref)))
                why = html.escape(s.why or "top predicted")
                self.gui.add_markdown(f"*{why}*", order=order + 1)
                use = self.gui.add_button(
                    f"Use {k + 1}", icon="check", hint=f"Keep {b.label}", order=order + 2
                )
                use.on_click(self.page.guard(lambda ref=s.ref: self._use([ref])))

    def _try(self, ref: Any) -> None:
        self.page.session.try_option(ref, context="suggestions")
        self.page.final.refresh()

    def _play_triple(self, n: int) -> None:
        refs = list(self.triples[n].values())
        self.page.session.play(refs, fill=True)

    def _use(self, refs: list[BehaviorRef]) -> None:
        self.page.session.use(refs)
        names = ", ".join(self.page.services.behavior(r).label for r in refs)
        self.page.notify(f"Kept in {self.page.session.signal.label}: {names}")
        self.page.final.refresh()
        self.page.refresh_signal()
        self.page.changed()
