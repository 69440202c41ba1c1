"""The per-page controller: who is designing which signal, what the page shows, every event.

A :class:`ClientSession` knows nothing of widgets. Each method commits its event through
:class:`~kuri_customizer.app.services.Services` before it returns, so whatever the page shows
afterwards as done is on disk. Where the user is (signal, modality, searches, current choices)
is kept in the store's ``ui_state`` so a closed tab or a restarted server resumes there.
"""

from __future__ import annotations

import threading
import zlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from kuri_customizer.app.scene import DISPLAY_DEFAULTS
from kuri_customizer.app.services import Services
from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.library.records import Behavior
from kuri_customizer.names import (
    MODALITIES,
    SIGNALS,
    BehaviorRef,
    Modality,
    Signal,
    parse_modality,
    parse_signal,
)

if TYPE_CHECKING:
    from kuri_customizer.app.protocol import RankingProtocol
    from kuri_customizer.robot.player import Player

RANK_SIZE = 5
"""Options in one ranking."""
GALLERY_PAGE = 24
"""Options the Explore gallery shows of a list at first, and how many more each "Show more"
adds (a list holds up to ``services.RESULT_LIMIT``). Each view is logged as presented with
what it shows: options never shown are not "ignored"."""
PLAY_LOOP_S = 60.0
"""A try or a whole signal repeats until another play or Stop, for about this long at most
(at least 2 cycles), so that a forgotten page falls quiet."""


@dataclass
class OptionSet:
    """Options a page shows together and the presented-set row that logged them."""

    context: str
    """``search``, ``query``, ``ranking`` or ``suggestions``."""
    behaviors: list[Behavior] = field(default_factory=list)
    """In display order."""
    presented_id: int | None = None
    """Store row of the presented set (None before it is shown)."""
    n_shown: int | None = None
    """How many of :attr:`behaviors` (the first) the page shows; None: all of them."""
    search_id: int | None = None
    """Store row of the search that found them (Explore lists)."""

    @property
    def refs(self) -> list[BehaviorRef]:
        """The listed refs in display order."""
        return [b.ref for b in self.behaviors]

    @property
    def shown(self) -> list[Behavior]:
        """The options the page shows (the first :attr:`n_shown`)."""
        return self.behaviors if self.n_shown is None else self.behaviors[: self.n_shown]

    @property
    def shown_refs(self) -> list[BehaviorRef]:
        """The refs of :attr:`shown`."""
        return [b.ref for b in self.shown]


@dataclass
class RankState:
    """A ranking in progress: five options and the order clicked so far (worst first)."""

    options: OptionSet
    """The five options."""
    order: list[BehaviorRef] = field(default_factory=list)
    """Clicked so far, worst first."""
    trial: int | None = None
    """Protocol trial (0-based), None outside ``launch --protocol ranking``."""
    conditions: dict[BehaviorRef, str | None] = field(default_factory=dict)
    """Protocol condition (method) per option."""


class ClientSession:
    """Everything one page does, bound to one user at a time.

    Args:
        services: The app's access to the other layers.
        player: The page's robot player; set later with :attr:`player` when the scene is
            ready.
    """

    def __init__(
        self, services: Services, *, player: Player | None = None, client: str = ""
    ) -> None:
        self.services = services
        self.player = player
        self.client = client
        self.user: str | None = None
        self.session_id: int | None = None
        self.signal: Signal = SIGNALS[0]
        self.modality: Modality = MODALITIES[0]
        self.queries: dict[Modality, tuple[str, tuple[str, ...]]] = {
            m: ("", ()) for m in MODALITIES
        }
        self.results: dict[Modality, OptionSet] = {m: OptionSet("search") for m in MODALITIES}
        self.quick: OptionSet | None = None
        self.rank: RankState | None = None
        self.suggested: OptionSet | None = None
        self.candidates: dict[Signal, dict[Modality, BehaviorRef]] = {s: {} for s in SIGNALS}
        self._display: dict[str, bool] = {}
        """The display switches this profile set (the others follow the app's defaults)."""
        self.now_playing: list[BehaviorRef] = []
        self.protocol: RankingProtocol | None = None
        """A :class:`~kuri_customizer.app.protocol.RankingProtocol` in protocol mode."""
        self._asked = 0
        self._lock = threading.RLock()

    # ------------------------------------------------------------ who / which
    def select_user(self, name: str, *, unfinished: bool = False) -> None:
        """Open (creating it if needed) the profile ``name`` and resume where it was.

        Args:
            name: The profile.
            unfinished: Go to the first unfinished signal when the remembered one is done
                (``launch --user``).
        """
        name = " ".join(str(name).split())
        if not name:
            raise ValidationError("user: enter a name for the profile")
        with self._lock:
            user = self.services.user(name)
            if user != self.user:
                self.close()
                self.session_id = self.services.start_session(user, client=self.client)
            self.user = user
            state = self.services.ui_state(self.user)
            self._restore(state)
            done = self.services.final_signals(self.user).get(self.signal, {})
            if "signal" not in state or (unfinished and len(done) == len(MODALITIES)):
                self.signal = self.services.first_unfinished_signal(self.user)
            if self.protocol is not None:
                self.signal, self.modality = self.protocol.signal, self.protocol.modality
            self._reset_views()
            self._save()

    def close(self) -> None:
        """The page closed (or switched user): end its store session and stop the robot."""
        if self.session_id is not None:
            self.services.end_session(self.session_id)
            self.session_id = None

    def _restore(self, state: dict) -> None:
        try:
            self.signal = parse_signal(state.get("signal", SIGNALS[0]))
            self.modality = parse_modality(state.get("modality", MODALITIES[0]))
        except KuriError:
            self.signal, self.modality = SIGNALS[0], MODALITIES[0]
        self.queries = {m: ("", ()) for m in MODALITIES}
        for key, value in (state.get("searches") or {}).items():
            try:
                m = parse_modality(key)
                self.queries[m] = (str(value.get("query", "")), tuple(value.get("tags", ())))
            except (KuriError, AttributeError):
                continue
        stored = state.get("display")
        self._display = {
            key: value
            for key, value in (stored.items() if isinstance(stored, dict) else ())
            if key in DISPLAY_DEFAULTS and isinstance(value, bool)
        }
        self.candidates = {s: {} for s in SIGNALS}
        for s_key, per in (state.get("candidates") or {}).items():
            for m_key, ref in (per or {}).items():
                try:
                    self.candidates[parse_signal(s_key)][parse_modality(m_key)] = BehaviorRef.parse(
                        ref
                    )
                except KuriError:
                    continue

    def reload_candidates(self) -> None:
        """Take the current choices from the store (another page of this user saved them)."""
        with self._lock:
            if self.user is None:
                return
            signal, modality, queries, display = (
                self.signal,
                self.modality,
                self.queries,
                self._display,
            )
            self._restore(self.services.ui_state(self.user))
            self.signal, self.modality, self.queries, self._display = (
                signal,
                modality,
                queries,
                display,
            )

    def _reset_views(self) -> None:
        self.results = {m: OptionSet("search") for m in MODALITIES}
        self.quick = None
        self.rank = None
        self.suggested = None

    def ui_state(self) -> dict:
        """Where this page is, as stored."""
        return {
            "view": "explore",
            "signal": self.signal.value,
            "modality": self.modality.value,
            "searches": {
                m.value: {"query": q, "tags": list(t)} for m, (q, t) in self.queries.items()
            },
            "candidates": {
                s.value: {m.value: str(r) for m, r in per.items()}
                for s, per in self.candidates.items()
                if per
            },
            "display": dict(self._display),
        }

    @property
    def display(self) -> dict[str, bool]:
        """The page's display switches for this profile: what it set, else the app's
        defaults (``Services.default_display``)."""
        return {**self.services.default_display, **self._display}

    def set_display(self, name: str, on: bool) -> None:
        """Set one of the page's display switches for this profile, and remember it."""
        if name not in DISPLAY_DEFAULTS:
            raise ValidationError(
                f"display: expected one of {', '.join(sorted(DISPLAY_DEFAULTS))}, got {name!r}"
            )
        with self._lock:
            self._display[name] = bool(on)
            self._save()

    def _save(self) -> None:
        if self.user is not None:
            self.services.set_ui_state(self.user, self.ui_state())

    def _need_user(self) -> str:
        if self.user is None:
            raise ValidationError("user: choose who you are first (Who panel)")
        return self.user

    def select_signal(self, signal: Signal | str) -> None:
        """Design ``signal`` next."""
        with self._lock:
            self._need_user()
            self.signal = parse_signal(signal)
            self._reset_views()
            self._save()

    def select_modality(self, modality: Modality | str) -> None:
        """Show the explore list of ``modality``."""
        with self._lock:
            self._need_user()
            self.modality = parse_modality(modality)
            self._save()

    def progress(self) -> dict[Signal, dict[Modality, BehaviorRef | None]]:
        """Finalized choices per signal (absent modality = not decided)."""
        if self.user is None:
            return {}
        return self.services.final_signals(self.user)

    # ----------------------------------------------------------------- explore
    def search(self, modality: Modality | str, query: str = "", tags=()) -> OptionSet:
        """Search, log the search and the presented list, and return the list."""
        with self._lock:
            user = self._need_user()
            m = parse_modality(modality)
            query, tags = str(query or "").strip(), tuple(t for t in tags if t)
            search_id = self.services.log_search(
                user, self.signal, m, query, tags, session=self.session_id
            )
            found = self.services.explore(user, self.signal, m, query, tags)
            options = OptionSet(
                "search", found, n_shown=min(len(found), GALLERY_PAGE), search_id=search_id
            )
            if found:
                options.presented_id = self._log_shown(m, options)
            self.results[m] = options
            # A search that finds nothing is not remembered: the modality's next list (another
            # signal's, after a reload) would be empty too, with nothing on the page saying why.
            self.queries[m] = (query, tags) if found else ("", ())
            self.modality = m
            self._save()
            return options

    def show_more(self, modality: Modality | str) -> OptionSet:
        """Show :data:`GALLERY_PAGE` more options of the modality's list (a new view of it,
        logged as presented with everything it shows); the list unchanged when all show."""
        with self._lock:
            self._need_user()
            m = parse_modality(modality)
            options = self.results[m]
            n = len(options.shown)
            if n < len(options.behaviors):
                options.n_shown = min(len(options.behaviors), n + GALLERY_PAGE)
                options.presented_id = self._log_shown(m, options)
            return options

    def _log_shown(self, m: Modality, options: OptionSet) -> int:
        user = self._need_user()
        return self.services.log_presented(
            user,
            self.signal,
            m,
            options.shown_refs,
            context="search",
            search_id=options.search_id,
            session=self.session_id,
        )

    def restore_search(self, modality: Modality | str) -> OptionSet:
        """Run the modality's remembered search again (a new page view of the list)."""
        m = parse_modality(modality)
        query, tags = self.queries[m]
        return self.search(m, query, tags)

    def _find(self, ref: BehaviorRef, context: str) -> OptionSet:
        sets: list[OptionSet | None] = []
        if context == "search":
            sets = [self.results[ref.modality]]
        elif context == "query":
            sets = [self.quick]
        elif context == "ranking":
            sets = [self.rank.options if self.rank else None]
        elif context == "suggestions":
            sets = [self.suggested]
        for s in sets:
            if s is not None and s.presented_id is not None and ref in s.shown_refs:
                return s
        raise ValidationError(f"try: {ref} is not among the {context} options on this page")

    def try_option(self, ref: BehaviorRef | str, *, context: str = "search") -> int:
        """Log an exploratory action on a shown option, make it the current choice of its
        modality, and play it on the robot (stopping what played before)."""
        with self._lock:
            user = self._need_user()
            ref = BehaviorRef.parse(ref)
            shown = self._find(ref, context)
            assert shown.presented_id is not None
            event = self.services.log_try(user, shown.presented_id, ref)
            self.candidates[self.signal][ref.modality] = ref
            self._save()
        screen = [r for r in self.whole_signal() if r.modality is Modality.VISUAL]
        if ref.modality is Modality.VISUAL or not screen:
            self.play([ref])
        else:  # a sound or movement is tried with the chosen visual on the chest screen
            self.play([screen[0], ref], label=self.services.behavior(ref).label)
        return event

    def play(
        self, refs: list[BehaviorRef], *, label: str | None = None, fill: bool = False
    ) -> None:
        """Play ``refs`` (at most one per modality) together on the robot, looping until
        another play or :meth:`stop` (at least 2 cycles, at most about ``PLAY_LOOP_S``).

        Args:
            refs: What to play.
            label: The status line's words (default: the names of ``refs``).
            fill: Repeat a shorter part until the longest ends (a whole signal).
        """
        if self.player is None:
            return
        data: dict[str, Any] = {}
        for ref in refs:
            data[ref.modality.value] = self.services.load(ref)
        names = label or ", ".join(self.services.behavior(r).label for r in refs)
        self.player.stop()
        self.now_playing = list(refs)
        self.player.play(
            visual=data.get("visual"),
            auditory=data.get("auditory"),
            kinetic=data.get("kinetic"),
            info={"label": names, "refs": [str(r) for r in refs]},
            loop=True,
            at_least_s=PLAY_LOOP_S,
            fill=fill,
        )

    def whole_signal(self) -> list[BehaviorRef]:
        """The current choice per modality: finalized, else the last tried or chosen."""
        finals = self.progress().get(self.signal, {})
        out: list[BehaviorRef] = []
        for m in MODALITIES:
            if m in finals:
                final = finals[m]
                if final is not None:
                    out.append(final)
            elif m in self.candidates[self.signal]:
                out.append(self.candidates[self.signal][m])
        return out

    def play_whole_signal(self) -> list[BehaviorRef]:
        """Play the current visual + auditory + kinetic choice together."""
        refs = self.whole_signal()
        if not refs:
            raise ValidationError(
                f"play whole signal: nothing chosen for {self.signal.label} yet; try options first"
            )
        self.play(refs, fill=True)
        return refs

    def stop(self) -> None:
        """Stop the robot."""
        if self.player is not None:
            self.player.stop()

    # ------------------------------------------------------------ quick choice
    def new_quick_choice(self, modality: Modality | str | None = None) -> OptionSet:
        """Pick three options of ``modality`` and log them as shown (context ``query``)."""
        with self._lock:
            user = self._need_user()
            m = parse_modality(modality or self.modality)
            pool = self.results[m].behaviors or self.services.explore(user, self.signal, m)
            # Deterministic per (user, signal, modality, how many were asked on this page).
            self._asked += 1
            key = f"{user}|{self.signal.value}|{m.value}|{self._asked}"
            seed = zlib.crc32(key.encode())
            picked = self.services.quick_query(user, self.signal, m, pool, seed=seed)
            q = OptionSet("query", picked)
            q.presented_id = self.services.log_presented(
                user, self.signal, m, q.refs, context="query", session=self.session_id
            )
            self.quick = q
            return q

    def answer_quick_choice(self, index: int | None) -> BehaviorRef | None:
        """Log the answer (``index`` 0–2, or None for "none of these")."""
        with self._lock:
            user = self._need_user()
            if self.quick is None:
                raise ValidationError("quick choice: ask for three options first")
            q = self.quick
            if index is not None and not 0 <= index < len(q.behaviors):
                raise ValidationError(f"quick choice: option {index} is not one of the three")
            choice = None if index is None else q.refs[index]
            m = q.behaviors[0].modality
            self.services.log_query_answer(
                user,
                self.signal,
                m,
                q.refs,
                choice,
                presented_id=q.presented_id,
                session=self.session_id,
            )
            if choice is not None:
                self.candidates[self.signal][m] = choice
                self._save()
            self.quick = None
            return choice

    # ------------------------------------------------------------------ rank
    def new_ranking(self, modality: Modality | str | None = None) -> RankState:
        """Five options of ``modality`` to order: the most informative, diverse five of the
        user's model; before it is ready the current choice, then the top results (in
        protocol mode: the next planned trial)."""
        with self._lock:
            user = self._need_user()
            if self.protocol is not None:
                return self._protocol_ranking(user, self.protocol)
            m = parse_modality(modality or self.modality)
            # informative and diverse when the learning layer is ready (gallery.rank_refs)
            picked: list[Behavior] = self.services.rank_options(user, self.signal, m, RANK_SIZE)
            if len(picked) == RANK_SIZE:
                return self._ranking(user, m, picked)
            pool = self.results[m].behaviors or self.services.explore(user, self.signal, m)
            picked = []
            cand = self.candidates[self.signal].get(m)
            for b in pool:
                if b.ref == cand:
                    picked.append(b)
            for b in pool:
                if len(picked) >= RANK_SIZE:
                    break
                if b not in picked:
                    picked.append(b)
            if len(picked) < RANK_SIZE:
                raise ValidationError(f"rank: need {RANK_SIZE} {m.value} options to rank")
            return self._ranking(user, m, picked)

    def _ranking(self, user: str, m: Modality, picked: list[Behavior]) -> RankState:
        opts = OptionSet("ranking", picked)
        opts.presented_id = self.services.log_presented(
            user, self.signal, m, opts.refs, context="ranking", session=self.session_id
        )
        self.rank = RankState(opts)
        return self.rank

    def protocol_trial(self) -> int | None:
        """The next protocol trial (0-based), None when complete or not in protocol mode."""
        if self.protocol is None or self.user is None:
            return None
        return self.protocol.next_trial(self.services.events, self.user)

    def _protocol_ranking(self, user: str, p: RankingProtocol) -> RankState:
        self.signal, self.modality = p.signal, p.modality
        trial, items = p.items(self.services.events, user)
        opts = OptionSet("ranking", [self.services.behavior(r) for r, _ in items])
        opts.presented_id = self.services.log_presented(
            user, p.signal, p.modality, opts.refs, context="ranking", session=self.session_id
        )
        self.rank = RankState(opts, trial=trial, conditions=dict(items))
        return self.rank

    def rank_pick(self, ref: BehaviorRef | str) -> list[BehaviorRef]:
        """Add ``ref`` as the next worst-to-best position; returns the order so far."""
        with self._lock:
            if self.rank is None:
                raise ValidationError("rank: start a ranking first")
            ref = BehaviorRef.parse(ref)
            if ref not in self.rank.options.refs:
                raise ValidationError(f"rank: {ref} is not one of the five options")
            if ref not in self.rank.order:
                self.rank.order.append(ref)
            return list(self.rank.order)

    def rank_reset(self) -> None:
        """Clear the order clicked so far."""
        with self._lock:
            if self.rank is not None:
                self.rank.order.clear()

    def submit_ranking(self) -> list[BehaviorRef]:
        """Log the completed ranking (worst first) and return it."""
        with self._lock:
            user = self._need_user()
            if self.rank is None or len(self.rank.order) != RANK_SIZE:
                raise ValidationError(f"rank: order all {RANK_SIZE} options before saving")
            order = list(self.rank.order)
            extra: dict[str, Any] = {}
            if self.rank.trial is not None:
                conds = [self.rank.conditions.get(r) for r in order]
                extra = {"trial": self.rank.trial, "conditions": conds}
            self.services.log_ranking(
                user, self.signal, order[0].modality, order, session=self.session_id, **extra
            )
            self.candidates[self.signal][order[-1].modality] = order[-1]
            self._save()
            self.rank = None
            return order

    # ------------------------------------------------------------ suggestions
    def suggestions(self, modality: Modality | str | None = None):
        """Suggestions for the current signal, shown as a set, or what they still need."""
        with self._lock:
            user = self._need_user()
            m = parse_modality(modality or self.modality)
            result = self.services.suggestions(user, self.signal, m)
            if isinstance(result, str):
                self.suggested = None
                return result
            opts = OptionSet("suggestions", [self.services.behavior(s.ref) for s in result])
            opts.presented_id = self.services.log_presented(
                user, self.signal, m, opts.refs, context="suggestions", session=self.session_id
            )
            self.suggested = opts
            return result

    # ---------------------------------------------------------------- finalize
    def finalize(self, modality: Modality | str, ref: BehaviorRef | str | None) -> None:
        """Commit the final behavior (or None) of ``modality`` for the current signal."""
        with self._lock:
            user = self._need_user()
            m = parse_modality(modality)
            parsed = None if ref is None else BehaviorRef.parse(ref)
            if parsed is not None and parsed.modality != m:
                raise ValidationError(f"finalize: {parsed} is not a {m.value} behavior")
            self.services.finalize(user, self.signal, m, parsed, session=self.session_id)
            self._save()

    def use(self, refs: list[BehaviorRef]) -> None:
        """Keep ``refs`` (a suggestion: one behavior, or one per modality) as the current
        signal's final choices, in one transaction, and play the whole signal."""
        with self._lock:
            user = self._need_user()
            per = {r.modality: r for r in refs}
            kept: dict[Modality, BehaviorRef | None] = dict(per)
            self.services.events.finalize_many(user, {self.signal: kept}, session=self.session_id)
            self.candidates[self.signal].update(per)
            self._save()
        self.play_whole_signal()

    # ------------------------------------------------------------ history / undo
    def history(self, limit: int = 30) -> list[tuple[BehaviorRef, float]]:
        """The tries of the current signal, newest first, each behavior once (its last try):
        (ref, unix time)."""
        user = self._need_user()
        seen: dict[BehaviorRef, float] = {}
        for ps in self.services.events.presented_sets(user=user, signal=self.signal):
            for ref, t in ps.tries:
                seen[ref] = max(t, seen.get(ref, 0.0))
        return sorted(seen.items(), key=lambda kv: -kv[1])[:limit]

    def replay(self, ref: BehaviorRef | str) -> None:
        """Play a behavior of the history again and make it its modality's current choice
        (not a new try: it was not shown in a new set)."""
        with self._lock:
            self._need_user()
            ref = BehaviorRef.parse(ref)
            self.candidates[self.signal][ref.modality] = ref
            self._save()
        self.play([ref])

    def undo(self) -> tuple[str, Modality, BehaviorRef | None] | None:
        """Take back the newest kept choice or quick-choice answer of the current signal
        (:meth:`Store.undo_last`, one transaction). An answer's evidence leaves the user's
        model too: the cached suggester is dropped and rebuilt from the store on next use."""
        with self._lock:
            user = self._need_user()
            done = self.services.events.undo_last(user, self.signal)
            if done is not None and done[0] == "answer":
                self.services.release_user(user)
            self._save()
            return done

    def export(self):
        """Export the user's final signals; returns (file name, bytes, path)."""
        return self.services.export(self._need_user())
