"""The tabbed panels of a page: Explore, Quick choice, Rank, Suggestions and Finalize.

Each panel turns clicks into :class:`~kuri_customizer.app.session.ClientSession` calls and
shows their result only after the call returned (the event is then committed).
"""

from __future__ import annotations

import html
from typing import TYPE_CHECKING, Any

from kuri_customizer.app import media, viser_compat
from kuri_customizer.app.session import GALLERY_PAGE
from kuri_customizer.library.records import Behavior
from kuri_customizer.names import MODALITIES, Modality

if TYPE_CHECKING:
    from kuri_customizer.app.page import Page

ANY_TAG = "(any tag)"
IDLE_COLOR = "gray"
"""Colour of a signal or modality button that is not the one chosen."""
ACTIVE_COLOR = "blue"
"""Colour of the chosen signal or modality (its button stays clickable)."""
CURRENT_COLOR = "teal"
"""Colour of the gallery tile of the current choice of the shown modality."""


def mark(buttons: dict, active: Any) -> None:
    """Colour the button of ``active`` as chosen and the others as not."""
    for key, btn in buttons.items():
        color = ACTIVE_COLOR if key == active else IDLE_COLOR
        if btn.color != color:
            btn.color = color


CARD_PART = {Modality.VISUAL: "Screen", Modality.AUDITORY: "Sound", Modality.KINETIC: "Head"}
"""What a person calls each modality's part of a signal."""
LETTERS = "ABCDE"
MODALITY_HELP = {
    Modality.VISUAL: "animations for the chest screen",
    Modality.AUDITORY: "sounds",
    Modality.KINETIC: "head and eyelid movements",
}


def detail(b: Behavior) -> str:
    """The description a person reads under a name, with the study's string as a detail."""
    study = f" (study name: {b.study_name})" if b.study_name else ""
    return f"{b.description}{study}"


def option_button(
    page: Page,
    b: Behavior,
    *,
    label: str | None = None,
    order: float = 0,
    large: bool = False,
    hint: str | None = None,
    css: bool = True,
) -> Any:
    """A button with the behavior's thumbnail at its left (``data-ref`` names it); with
    ``large``, a gallery tile: the 128 × 96 preview and the readable name beside it."""
    btn = page.gui.add_button(label or b.label, hint=hint or detail(b) or None, order=order)
    if large:
        viser_compat.set_button_icon_html(btn, tile_icon(page, b, css=css))
    else:
        uri = media.thumbnail_uri(page.services.thumbnail_path(b.ref))
        viser_compat.set_button_icon_html(btn, media.option_icon_html(uri, ref=str(b.ref)))
    return btn


def tile_icon(page: Page, b: Behavior, *, css: bool = True) -> str:
    """A gallery tile's icon HTML: the 128 × 96 preview, ``data-ref`` naming the behavior."""
    uri = media.thumbnail_uri(page.services.thumbnail_path(b.ref), px=media.GALLERY_PX[0])
    return media.gallery_icon_html(uri, ref=str(b.ref), css=css)


def gallery_label(b: Behavior) -> str:
    """A gallery tile's words: the readable name, and a sound's duration."""
    if b.modality is Modality.AUDITORY and b.duration_s:
        return f"{b.label} · {b.duration_s:.1f} s"
    return b.label


def card(page: Page, b: Behavior, *, title: str, order: float = 0) -> Any:
    """A larger preview of ``b`` (thumbnail, title, description)."""
    uri = media.thumbnail_uri(page.services.thumbnail_path(b.ref))
    return page.gui.add_html(
        media.card_html(uri, title=title, subtitle=detail(b), ref=str(b.ref)), order=order
    )


class _Panel:
    """A tab whose lower part (``box``) is rebuilt for each new set of options."""

    title = ""
    icon: Any = None

    def __init__(self, page: Page) -> None:
        self.page = page
        self.gui = page.gui
        self.tab = page.tabs.add_tab(self.title, icon=self.icon)
        self.box: Any = None
        with self.tab:
            self.build()
        self.new_box()

    def build(self) -> None:
        """Add the fixed controls."""

    def new_box(self) -> None:
        """Replace the rebuilt part with an empty container."""
        if self.box is not None:
            self.box.remove()
        with self.tab:
            self.box = self.gui.add_folder(None, order=100)

    def clear(self) -> None:
        """Forget the shown options."""
        self.new_box()


class ExplorePanel(_Panel):
    """Search, tag filter and a gallery of the options to try per modality (the first
    ``GALLERY_PAGE`` of up to 100, more on "Show more")."""

    title = "Explore"
    icon = "search"

    def build(self) -> None:
        gui = self.gui
        self.modality_btns = {m: gui.add_button(m.value, color=IDLE_COLOR) for m in MODALITIES}
        self.help = gui.add_markdown("")
        self.query = gui.add_text("Search words", "", hint="e.g. heart, beep, nod")
        self.tag = gui.add_dropdown("Tag", [ANY_TAG], initial_value=ANY_TAG)
        self.search_btn = gui.add_button("Search", icon="search")
        self.count = gui.add_markdown("")
        for m, btn in self.modality_btns.items():
            btn.on_click(self.page.guard(lambda m=m: self.show_modality(m, search=True)))
        self.search_btn.on_click(self.page.guard(self._search))
        self.tag.on_update(self.page.guard(self._tag_changed))
        self.buttons: dict[str, Any] = {}
        """The shown tiles by behavior ref, in the list's order."""
        self.tiles: list[Any] = []
        """Every tile added so far, by place (those past the list are hidden)."""
        self.tile_refs: list[Any] = []
        """The behavior ref each tile shows (or last showed, when hidden), by place."""
        self.n_shown = 0
        """How many places the shown list fills (the first ``n_shown`` of :attr:`tile_refs`)."""
        self._showing: Modality | None = None
        # below the gallery (its box is the tab's order 100)
        self.more_btn = gui.add_button(
            "Show more", icon="chevron-down", color="gray", order=101, visible=False
        )
        self.more_btn.on_click(self.page.guard(self._more))

    def new_box(self) -> None:
        """Replace the gallery with an empty one (its tiles go with it)."""
        super().new_box()
        self.tiles, self.tile_refs, self.buttons, self.n_shown = [], [], {}, 0

    def show_modality(self, modality: Modality, *, search: bool) -> None:
        """Switch to ``modality``: its tags, its remembered search, and (re)list the options."""
        session = self.page.session
        session.select_modality(modality)
        self._showing = modality
        mark(self.modality_btns, modality)
        query, tags = session.queries[modality]
        self.help.content = (
            f"Options for **{session.signal.label}**: {MODALITY_HELP[modality]}. "
            "Click one to try it on the robot."
        )
        self.tag.options = [ANY_TAG, *self.page.services.tags(modality)]
        self.tag.value = tags[0] if tags and tags[0] in self.tag.options else ANY_TAG
        self.query.value = query
        if search:
            options = session.search(modality, query, tags)
            if not options.behaviors and (query or tags):  # remembered before it was forgotten
                self.query.value, self.tag.value = "", ANY_TAG
                options = session.search(modality)
            self.render(options)

    def _tag_changed(self) -> None:
        if self._showing is not None:
            self._search()

    def _search(self) -> None:
        m = self._showing or self.page.session.modality
        tags = () if self.tag.value == ANY_TAG else (self.tag.value,)
        self.render(self.page.session.search(m, self.query.value, tags))

    def render(self, options: Any) -> None:
        """Show ``options`` (an OptionSet already logged as presented).

        The gallery's tiles are kept between lists (one per place in the list): a new list
        sets the name, hint and preview of the places whose option changed and hides the
        places it does not fill, all in one atomic update. Removing and re-adding about 100
        image buttons per list cost the browser most of a search (tiles re-mounted) and the
        wire a remove and a full create per tile; viser's client does not re-sort on an
        ``order`` update, so the tiles keep their places and their contents move.
        """
        behaviors = options.shown
        listed = len(options.behaviors)
        query, tags = self.page.session.queries[self.page.session.modality]
        what = " ".join(
            x for x in (f"“{query}”" if query else "", f"tag {tags[0]}" if tags else "") if x
        )
        with self.page.client.atomic():
            self.count.content = (
                f"**{listed}** options{' for ' + html.escape(what) if what else ''}"
                + (" — click one to try it." if behaviors else ". Try other words or another tag.")
            )
            rest = listed - len(behaviors)
            label = f"Show {min(rest, GALLERY_PAGE)} more ({len(behaviors)} of {listed} shown)"
            if self.more_btn.label != label:
                self.more_btn.label = label
            if self.more_btn.visible != (rest > 0):
                self.more_btn.visible = rest > 0
            self.buttons = {}
            for i, b in enumerate(behaviors):
                self.buttons[str(b.ref)] = self._place(i, b)
            for tile in self.tiles[len(behaviors) :]:
                if tile.visible:
                    tile.visible = False
            self.n_shown = len(behaviors)
            self.mark_current()

    def _more(self) -> None:
        m = self._showing or self.page.session.modality
        self.render(self.page.session.show_more(m))

    def _place(self, i: int, b: Behavior) -> Any:
        """The gallery's tile at place ``i``, showing ``b`` (added on first use)."""
        if i == len(self.tiles):
            with self.box:
                tile = self.gui.add_button(gallery_label(b), hint=detail(b) or None, order=i)
            viser_compat.set_button_icon_html(tile, tile_icon(self.page, b, css=i == 0))
            tile.on_click(self.page.guard(lambda i=i: self._try_place(i)))
            self.tiles.append(tile)
            self.tile_refs.append(b.ref)
            return tile
        tile = self.tiles[i]
        if self.tile_refs[i] != b.ref:
            # (read before set: viser casts every assigned value before it compares)
            label, hint, icon = (
                gallery_label(b),
                detail(b) or None,
                tile_icon(self.page, b, css=i == 0),
            )
            if tile.label != label:
                tile.label = label
            if tile.hint != hint:
                tile.hint = hint
            if viser_compat.button_icon_html(tile) != icon:
                viser_compat.set_button_icon_html(tile, icon)
            self.tile_refs[i] = b.ref
        if not tile.visible:
            tile.visible = True
        return tile

    def _try_place(self, i: int) -> None:
        """A click on the tile at place ``i``: try what it shows now (a click sent just
        before a new list arrived tries the new list's option there; both are logged as
        presented)."""
        if i < self.n_shown:
            self._try(self.tile_refs[i])

    def _try(self, ref: Any) -> None:
        self.page.session.try_option(ref, context="search")
        self.mark_current()
        self.page.final.refresh()
        self.page.changed()

    def mark_current(self) -> None:
        """Colour the tile of the modality's current choice (the others keep the default)."""
        session = self.page.session
        current = session.candidates[session.signal].get(self._showing or session.modality)
        for ref, btn in self.buttons.items():
            color = CURRENT_COLOR if current is not None and ref == str(current) else None
            if btn.color != color:
                btn.color = color


class QuickChoicePanel(_Panel):
    """Three options and "none of these"."""

    title = "Quick choice"
    icon = "list-check"

    def build(self) -> None:
        self.intro = self.gui.add_markdown(
            "Not sure what to search for? Get three options of the current modality, try "
            "them, and pick the one you like best — or none of them."
        )
        self.ask = self.gui.add_button("Show me three options", icon="arrows-shuffle")
        self.ask.on_click(self.page.guard(self._ask))
        self.asked: Modality = self.page.session.modality
        """The modality of the last three options asked."""

    def _ask(self, note: str = "") -> None:
        """Show the next three options (under ``note``, what the last answer saved)."""
        q = self.page.session.new_quick_choice()
        self.asked = q.behaviors[0].modality
        self.new_box()
        with self.page.client.atomic(), self.box:
            if note:
                self.gui.add_markdown(f"{note} Here are three more.", order=-1)
            for i, b in enumerate(q.behaviors):
                letter = LETTERS[i]
                card(self.page, b, title=f"{letter} · {b.label}", order=3 * i)
                t = option_button(self.page, b, label=f"Try {letter}", order=3 * i + 1)
                t.on_click(self.page.guard(lambda ref=b.ref: self._try(ref)))
                c = self.gui.add_button(f"Choose {letter}", icon="check", order=3 * i + 2)
                c.on_click(self.page.guard(lambda i=i: self._answer(i)))
            none = self.gui.add_button("None of these", icon="x", color="gray", order=99)
            none.on_click(self.page.guard(lambda: self._answer(None)))

    def _try(self, ref: Any) -> None:
        self.page.session.try_option(ref, context="query")
        self.page.final.refresh()

    def _answer(self, index: int | None) -> None:
        choice = self.page.session.answer_quick_choice(index)
        if choice is None:
            note = "Saved: **none of these**."
        else:
            name = self.page.services.behavior(choice).label
            note = f"Saved: you chose **{html.escape(name)}**."
        self.page.final.refresh()
        self.page.suggest.refresh(self.asked)
        self.page.changed()
        self._ask(note)  # the next question at once


class RankPanel(_Panel):
    """Five options put in order from worst to best."""

    title = "Rank"
    icon = "sort-ascending"

    def build(self) -> None:
        self.gui.add_markdown(
            "Try five options, then click **Pick** on them from the one you like **least** "
            "to the one you like **most**."
        )
        self.start = self.gui.add_button("Rank five options", icon="list-numbers")
        self.start.on_click(self.page.guard(self._start))
        self.trial_md = self.gui.add_markdown("")
        self._show_trial()

    def _show_trial(self) -> None:
        """In protocol mode: which trial comes next, or that the session is complete."""
        session = self.page.session
        protocol = session.protocol
        if protocol is None or session.user is None:
            return
        trial = session.protocol_trial()
        if trial is None:
            self.trial_md.content = (
                f"**The session is complete** ({protocol.n_trials} of {protocol.n_trials} "
                "trials). Thank you!"
            )
            self.start.disabled = True
        else:
            self.trial_md.content = f"Next: **trial {trial + 1} of {protocol.n_trials}**"
            self.start.label = f"Start trial {trial + 1} of {protocol.n_trials}"
            self.start.disabled = False

    def clear(self) -> None:
        """Forget the shown options (and show the next protocol trial)."""
        super().clear()
        self._show_trial()

    def _start(self) -> None:
        state = self.page.session.new_ranking()
        self.new_box()
        with self.page.client.atomic(), self.box:
            if state.trial is not None and self.page.session.protocol is not None:
                n = self.page.session.protocol.n_trials
                self.gui.add_markdown(f"**Trial {state.trial + 1} of {n}**", order=-1)
            for i, b in enumerate(state.options.behaviors):
                letter = LETTERS[i]
                card(self.page, b, title=f"{letter} · {b.label}", order=3 * i)
                t = option_button(self.page, b, label=f"Try {letter}", order=3 * i + 1)
                t.on_click(self.page.guard(lambda ref=b.ref: self._try(ref)))
                p = self.gui.add_button(f"Pick {letter}", icon="arrow-right", order=3 * i + 2)
                p.on_click(self.page.guard(lambda ref=b.ref: self._pick(ref)))
            self.order_md = self.gui.add_markdown("Order so far (worst → best): —", order=90)
            reset = self.gui.add_button("Start over", color="gray", order=91)
            reset.on_click(self.page.guard(self._reset))
            self.save = self.gui.add_button("Save ranking", icon="device-floppy", order=92)
            self.save.disabled = True
            self.save.on_click(self.page.guard(self._save))

    def _try(self, ref: Any) -> None:
        self.page.session.try_option(ref, context="ranking")

    def _letter(self, ref: Any) -> str:
        rank = self.page.session.rank
        assert rank is not None
        return LETTERS[rank.options.refs.index(ref)]

    def _pick(self, ref: Any) -> None:
        order = self.page.session.rank_pick(ref)
        self.order_md.content = "Order so far (worst → best): " + " → ".join(
            self._letter(r) for r in order
        )
        self.save.disabled = len(order) < 5

    def _reset(self) -> None:
        self.page.session.rank_reset()
        self.order_md.content = "Order so far (worst → best): —"
        self.save.disabled = True

    def _save(self) -> None:
        order = self.page.session.submit_ranking()
        names = [self.page.services.behavior(r).label for r in order]
        self.new_box()
        with self.box:
            self.gui.add_markdown(
                "Saved ranking (worst → best): " + " → ".join(html.escape(n) for n in names)
            )
        self._show_trial()
        self.page.final.refresh()
        self.page.suggest.refresh(order[0].modality)
        self.page.changed()


class FinalizePanel(_Panel):
    """One behavior (or none) per modality for the current signal, and the export."""

    title = "Finalize"
    icon = "circle-check"

    def build(self) -> None:
        gui = self.gui
        self.summary = gui.add_markdown("")
        self.keep: dict[Modality, Any] = {}
        self.none: dict[Modality, Any] = {}
        for m in MODALITIES:
            self.keep[m] = gui.add_button(f"Keep {m.value}", icon="check")
            self.none[m] = gui.add_button(f"No {m.value}", icon="x", color="gray")
            self.keep[m].on_click(self.page.guard(lambda m=m: self._keep(m)))
            self.none[m].on_click(self.page.guard(lambda m=m: self._none(m)))
        gui.add_divider()
        self.export_btn = gui.add_button("Export my signals", icon="download")
        self.export_btn.on_click(self.page.guard(self._export))
        self.export_md = gui.add_markdown("")

    def refresh(self) -> None:
        """Show the current and final choice of every modality of the current signal."""
        session = self.page.session
        if session.user is None:
            return
        finals = session.progress().get(session.signal, {})
        current = session.candidates[session.signal]
        lines = [f"**{session.signal.label}** — the final choice per modality:\n"]
        for m in MODALITIES:
            if m in finals:
                ref = finals[m]
                if ref is None:
                    final = "✗ none (left out)"
                else:
                    final = f"✓ **{html.escape(self.page.services.behavior(ref).label)}**"
            else:
                final = "not decided"
            lines.append(f"- {m.value}: {final}")
            cur = current.get(m)
            if cur is None:
                self.keep[m].label = f"Keep {m.value}: try one first"
                self.keep[m].disabled = True
            else:
                self.keep[m].label = f"Keep {m.value}: {self.page.services.behavior(cur).label}"
                self.keep[m].disabled = False
        self.summary.content = "\n".join(lines)
        self.page.refresh_card()

    def _keep(self, m: Modality) -> None:
        session = self.page.session
        ref = session.candidates[session.signal].get(m)
        if ref is None:
            self.page.notify(f"finalize: try a {m.value} option first", error=True)
            return
        session.finalize(m, ref)
        self._done()

    def _none(self, m: Modality) -> None:
        self.page.session.finalize(m, None)
        self._done()

    def _done(self) -> None:
        self.refresh()
        self.page.refresh_signal()
        self.page.changed()

    def _export(self) -> None:
        name, content, path = self.page.session.export()
        # save_immediately: the browser saves the file at once (viser's default only shows
        # a link in a notification, which is what looked like "a truncated link").
        self.page.client.send_file_download(name, content, save_immediately=True)
        self.export_md.content = f"Your browser downloads **{html.escape(name)}**."
