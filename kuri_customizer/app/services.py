"""The only place the app touches the other layers (library, store, robot, learning, export).

Everything the page needs from below goes through :class:`Services`, so the panels and the
per-client controller stay free of SQL, math and simulation. The suggester (scipy) and the
background trainer (torch) are imported inside the methods that use them, so a page opens
before they load; the robot's player and speaker are imported at the top and load their
heavy packages (mujoco or pybullet, simpleaudio) only when a player or a sound is made
(docs/architecture.md, "Lazy imports").
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from kuri_customizer.app import exporting, gallery
from kuri_customizer.app.scene import DISPLAY_DEFAULTS
from kuri_customizer.errors import KuriError
from kuri_customizer.learning.preference import explain
from kuri_customizer.library import open_library
from kuri_customizer.library.records import Behavior, BehaviorData
from kuri_customizer.names import MODALITIES, SIGNALS, BehaviorRef, Modality, Signal
from kuri_customizer.robot import model
from kuri_customizer.robot.player import SignalPlayer
from kuri_customizer.robot.speaker import SpeakerOutput
from kuri_customizer.store import Store

if TYPE_CHECKING:
    from kuri_customizer.app.scene import ScreenFrame
    from kuri_customizer.learning.preference.protocols import SuggesterSurface
    from kuri_customizer.library.protocols import LibraryCatalog
    from kuri_customizer.robot.outputs import PlayerOutput
    from kuri_customizer.robot.player import Player
    from kuri_customizer.store.protocols import EventLog

RESULT_LIMIT = 100
"""The most options one explore list shows (the study's search list length)."""

SEARCH_ORDERS = ("tiebreak", "blend")
"""How a text search's matches are ordered by the user's model (see :meth:`Services.rerank`)."""


SEARCH_ORDER = "tiebreak"
"""The default (benchmarks/bench_preference.py, section 6)."""


@dataclass(frozen=True)
class SuggestionRow:
    """One row of the Suggestions panel: a suggested behavior, its score and the reason
    rendered as text (the learning layer's ``Suggestion`` carries the structured record)."""

    ref: BehaviorRef
    """The suggested behavior."""
    score: float
    """Predicted preference (higher is better; the scale is the reward model's)."""
    why: str
    """Short human-readable reason ("resembles X that you chose"), worded by
    :func:`kuri_customizer.learning.preference.explain.why`."""


@dataclass
class LibraryStatus:
    """Progress of opening (and on first start, building) the behavior library."""

    ready: bool = False
    """True once the catalog is open and searchable."""
    message: str = "Opening the behavior library…"
    """What is happening, for the page."""
    fraction: float = 0.0
    """0..1 progress when known."""
    error: str | None = None
    """One-line error when opening failed."""


class Services:
    """Library, store, robot and learning as the app sees them.

    Args:
        data_dir: The user data directory.
        backend: Physics backend name for the players ("mujoco" or "pybullet").
        speaker: Also play sounds on this machine's speaker.
        library: An already opened library (tests); opened in :meth:`open` otherwise.
        store: An already opened store (tests).
        player_factory: ``f(outputs) -> player`` (tests); a real ``SignalPlayer`` otherwise.
        suggester_factory: ``f(user) -> suggester`` (tests); the learning layer's
            ``Suggester`` otherwise.
        learning: False leaves suggestions and preference order out (tests, slow machines).
    """

    def __init__(
        self,
        data_dir: Path,
        *,
        backend: str = "mujoco",
        speaker: bool = False,
        library: LibraryCatalog | None = None,
        store: EventLog | None = None,
        player_factory: Callable[[list[PlayerOutput]], Player] | None = None,
        suggester_factory: Callable[[str], SuggesterSurface] | None = None,
        learning: bool = True,
    ) -> None:
        self.data_dir = Path(data_dir)
        self.backend = backend
        self.speaker = speaker
        self.library: LibraryCatalog | None = library
        self.store: EventLog | None = store
        self._player_factory = player_factory
        self.status = LibraryStatus(ready=library is not None)
        self._ready = threading.Event()
        if library is not None:
            self._ready.set()
        self._trainer: Any = None
        self._lock = threading.RLock()
        self._learn_lock = threading.Lock()
        self._suggesters: dict[str, SuggesterSurface] = {}
        self._warmed: set[tuple[str, Signal, Modality]] = set()
        self._warming: set[tuple[str, Signal, Modality]] = set()
        self._learn_errors: dict[tuple[str, Signal, Modality], str] = {}
        self._pool: Any = None
        self._thumbs: dict[BehaviorRef, Path] = {}
        self._tags: dict[tuple[Modality, str], list[str]] = {}
        self._suggester_factory = suggester_factory
        self.learning = learning
        self.default_display: dict[str, bool] = dict(DISPLAY_DEFAULTS)
        """The display switches of a profile that has not set them (the server sets
        ``simple_shading`` from ``launch --shading``)."""
        self.explore_wait_s = 5.0
        """How long the first Explore list of a (user, signal, modality) waits for the
        learning layer's ordering (a fresh install's is ready in a few seconds)."""

    # ----------------------------------------------------------------- opening
    def open(self, *, progress: Callable[[LibraryStatus], None] | None = None) -> None:
        """Open the store and the library (building it on first start); blocking.

        Args:
            progress: Called with the status whenever it changes (from this thread).
        """

        def report(message: str, fraction: float) -> None:
            self.status.message = message
            self.status.fraction = fraction
            if progress is not None:
                progress(self.status)

        try:
            if self.store is None:
                self.store = Store.open(self.data_dir, create_users=False)  # see Store docs
            if self.library is None:
                report("Opening the behavior library (the first start builds it)…", 0.0)
                self.library = open_library(
                    self.data_dir,
                    build=True,
                    progress=True,
                    on_progress=lambda stage, done, total: report(
                        f"Building the behavior library (first start only): {stage} "
                        f"{done:,}/{total:,}",
                        done / total if total else 0.0,
                    ),
                )
            counts = ", ".join(f"{self.library.count(m):,} {m.value}" for m in MODALITIES)
            self.status.ready = True
            report(f"Library ready: {counts} behaviors.", 1.0)
        except KuriError as exc:
            self.status.error = str(exc)
            report(f"Could not open the library: {exc}", 0.0)
        except Exception as exc:  # a crashed build worker and the like: say it on the page
            self.status.error = f"{type(exc).__name__}: {exc}"
            report(f"Could not open the library: {self.status.error}", 0.0)
        finally:
            self._ready.set()

    def wait_ready(self, timeout: float | None = None) -> bool:
        """Block until :meth:`open` finished (successfully or not)."""
        return self._ready.wait(timeout)

    @property
    def catalog(self) -> LibraryCatalog:
        """The open library (RuntimeError before :meth:`open` opened it)."""
        if self.library is None:
            raise RuntimeError("the behavior library is not open yet")
        return self.library

    @property
    def events(self) -> EventLog:
        """The open store (RuntimeError before :meth:`open` opened it)."""
        if self.store is None:
            raise RuntimeError("the store is not open yet")
        return self.store

    # ----------------------------------------------------------------- library
    def search(
        self, modality: Modality, query: str = "", tags: Sequence[str] = ()
    ) -> list[Behavior]:
        """Up to :data:`RESULT_LIMIT` behaviors of ``modality`` by relevance."""
        return list(
            self.catalog.search(query, modality=modality, tags=tuple(tags), limit=RESULT_LIMIT)
        )

    def tags(self, modality: Modality, *, limit: int = 60) -> list[str]:
        """The most used tags of a modality, most used first (kept per library version: a
        page asks on every signal and modality shown)."""
        key = (modality, f"{self.catalog.version}/{limit}")
        if key not in self._tags:
            pairs = sorted(self.catalog.all_tags(modality), key=lambda p: (-p[1], p[0]))
            self._tags[key] = [tag for tag, _ in pairs[:limit]]
        return list(self._tags[key])

    def behavior(self, ref: BehaviorRef) -> Behavior:
        """The record of ``ref`` (NotFoundError when unknown)."""
        return self.catalog.get(ref)

    def load(self, ref: BehaviorRef) -> BehaviorData:
        """The data of ``ref`` (VisualData, AuditoryData or KineticData)."""
        return self.catalog.load(ref)

    def thumbnail_path(self, ref: BehaviorRef) -> Path:
        """The cached PNG summary of ``ref`` (a built-in's path is kept: a gallery asks for
        100 at a time, and it changes only when the library is rebuilt, before the server
        starts)."""
        path = self._thumbs.get(ref)
        if path is None:
            path = Path(self.catalog.thumbnail(ref))
            if ref.is_builtin:
                self._thumbs[ref] = path
        return path

    # ------------------------------------------------------------------- store
    def user(self, name: str) -> str:
        """Create (if needed) the profile ``name``; returns its name."""
        return self.events.user(name, create=True).name

    def users(self) -> list[str]:
        """Every profile name."""
        return [u.name for u in self.events.list_users()]

    def last_user(self) -> str | None:
        """The profile opened last on this data directory (survives reloads and restarts)."""
        return self.events.last_user()

    def ui_state(self, user: str) -> dict:
        """Where ``user`` was on the page."""
        return dict(self.events.ui_state(user) or {})

    def set_ui_state(self, user: str, state: dict) -> None:
        """Remember where ``user`` is on the page."""
        self.events.set_ui_state(user, state)

    def start_session(self, user: str, *, client: str) -> int:
        """Record that a page started working for ``user``; returns the session id."""
        return int(self.events.start_session(user, client=client))

    def end_session(self, session_id: int) -> None:
        """Record that the page closed."""
        self.events.end_session(session_id)

    def log_search(
        self, user: str, signal: Signal, modality: Modality, query: str, tags, *, session=None
    ) -> int:
        """Commit a search; returns its id."""
        return int(
            self.events.log_search(user, signal, modality, query, list(tags), session=session)
        )

    def log_presented(
        self,
        user: str,
        signal: Signal,
        modality: Modality,
        refs,
        *,
        context: str,
        search_id: int | None = None,
        session: int | None = None,
    ) -> int:
        """Commit the set of options a page shows; returns its id."""
        return int(
            self.events.log_presented(
                user,
                signal,
                modality,
                list(refs),
                context=context,
                search_id=search_id,
                session=session,
            )
        )

    def log_try(self, user: str, presented_id: int, ref: BehaviorRef) -> int:
        """Commit an exploratory action (a try on the robot)."""
        event = int(self.events.log_try(user, presented_id, ref))
        self._notify_trainer(user, ref.modality)
        return event

    def log_query_answer(
        self, user, signal, modality, options, choice, *, presented_id=None, session=None
    ) -> int:
        """Commit a quick-choice answer (``choice`` None = none of these)."""
        return int(
            self.events.log_query_answer(
                user,
                signal,
                modality,
                list(options),
                choice,
                presented_id=presented_id,
                session=session,
            )
        )

    def log_ranking(
        self, user, signal, modality, worst_to_best, *, session=None, trial=None, conditions=None
    ) -> int:
        """Commit a ranking, worst first (``trial``/``conditions`` in protocol mode)."""
        return int(
            self.events.log_ranking(
                user,
                signal,
                modality,
                list(worst_to_best),
                session=session,
                trial=trial,
                conditions=conditions,
            )
        )

    def finalize(self, user: str, signal: Signal, modality: Modality, ref, *, session=None) -> int:
        """Commit the final choice (or None) of one modality of one signal."""
        return int(self.events.finalize(user, signal, modality, ref, session=session))

    def final_signals(self, user: str) -> dict[Signal, dict[Modality, BehaviorRef | None]]:
        """Every finalized modality per signal (a modality absent = not decided yet)."""
        return self.events.final_signals(user)

    def first_unfinished_signal(self, user: str) -> Signal:
        """The first signal with a modality not finalized yet (idle when all are done)."""
        finals = self.final_signals(user)
        for signal in SIGNALS:
            if any(m not in finals.get(signal, {}) for m in MODALITIES):
                return signal
        return SIGNALS[0]

    # ------------------------------------------------------------------- robot
    def make_player(self, outputs: list[PlayerOutput]) -> Player:
        """A signal player driving the physics backend, with ``outputs`` attached."""
        if self._player_factory is not None:
            return self._player_factory(outputs)

        outs: list[PlayerOutput] = list(outputs)
        if self.speaker:
            outs.append(self._speaker_output())
        return SignalPlayer(backend=self.backend, outputs=outs, control_hz=30.0, realtime=True)

    def _speaker_output(self) -> PlayerOutput:

        return SpeakerOutput()

    def robot_model(self) -> tuple[Path, ScreenFrame]:
        """The Kuri URDF path and the chest screen in the floor frame (from
        :func:`~kuri_customizer.robot.model.screen_pose`, which is in ``body_link``)."""

        pose = model.screen_pose()
        # The pose is in body_link; the scene's root is the floor (base_footprint).
        lift = model.BODY_LINK_HEIGHT
        position = [float(pose.position[0]), float(pose.position[1]), pose.position[2] + lift]
        return model.urdf_path(), {"position": position, "wxyz": pose.wxyz, "size": pose.size[0]}

    # ---------------------------------------------------------------- learning
    # The learning layer can be slow the first time a (user, signal, modality) is used (it
    # computes the library's features); that happens on one background thread, and until it
    # is done the page keeps relevance order, random quick choices and says suggestions are
    # being prepared. Nothing here blocks a click on the learning layer.
    def _suggester(self, user: str) -> SuggesterSurface | None:
        with self._lock:
            if user in self._suggesters:
                return self._suggesters[user]
            if not self.learning:
                return None
            if self._suggester_factory is not None:
                self._suggesters[user] = self._suggester_factory(user)
                return self._suggesters[user]
            from kuri_customizer.learning.preference.suggest import (
                default_suggester,  # scipy, torch
            )

            suggester = default_suggester(self.events, self.data_dir, self.catalog, user=user)
            self._suggesters[user] = suggester
            return suggester

    def _warm(self, user: str, signal: Signal, modality: Modality) -> SuggesterSurface | None:
        """The user's suggester when it is ready for (signal, modality) and not busy, else
        None (and a warm-up is scheduled)."""
        suggester = self._suggester(user)
        if suggester is None:
            return None
        key = (user, signal, modality)
        with self._lock:
            ready = key in self._warmed
            if not ready and key not in self._warming:
                self._warming.add(key)
                self._executor().submit(self._warm_up, suggester, key)
        return suggester if ready else None

    @contextlib.contextmanager
    def learning_batch(self, user: str | None) -> Iterator[None]:
        """One page action of ``user`` (a click): the posterior updates it causes may leave
        their costly second tempering round (``Suggester.batch``), which runs on the learning
        thread once the action is done — after the page has been answered."""
        with self._lock:
            suggester = self._suggesters.get(user) if user else None
        if suggester is None or not hasattr(suggester, "batch"):
            yield
            return
        try:
            with suggester.batch():
                yield
        finally:
            if suggester.pending():
                self._executor().submit(self._settle, suggester)

    def _settle(self, suggester: SuggesterSurface) -> None:
        with self._learn_lock:
            suggester.settle()

    def _executor(self) -> Any:

        with self._lock:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(
                    max_workers=1, thread_name_prefix="kuri-learn", initializer=_one_torch_thread
                )
            return self._pool

    def _warm_up(self, suggester: SuggesterSurface, key: tuple[str, Signal, Modality]) -> None:
        try:
            # the slow part — the library's first features of this modality (up to a minute)
            # — runs outside the lock, so answers and suggestions of ready modalities go on
            suggester.prepare(key[1], key[2])
            with self._learn_lock:
                suggester.sync(key[1], key[2])
            with self._lock:
                if self._suggesters.get(key[0]) is suggester:  # not released meanwhile
                    self._warmed.add(key)
        except Exception as exc:  # a missing model: say it in the Suggestions panel
            with self._lock:
                self._learn_errors[key] = f"{type(exc).__name__}: {exc}"
        finally:
            with self._lock:
                self._warming.discard(key)

    def release_user(self, user: str) -> None:
        """Drop what is cached for ``user`` (their suggester and its features): the server
        calls this when the last page of ``user`` has left; the next page rebuilds it."""
        with self._lock:
            self._suggesters.pop(user, None)
            self._warmed = {k for k in self._warmed if k[0] != user}
            self._learn_errors = {k: v for k, v in self._learn_errors.items() if k[0] != user}

    def learning_ready(self, user: str, signal: Signal, modality: Modality) -> bool:
        """True once suggestions for (user, signal, modality) can be computed at once."""
        with self._lock:
            return (user, signal, modality) in self._warmed

    def explore(
        self,
        user: str,
        signal: Signal,
        modality: Modality,
        query: str = "",
        tags: Sequence[str] = (),
        *,
        mode: str = SEARCH_ORDER,
    ) -> list[Behavior]:
        """The Explore list: up to :data:`RESULT_LIMIT` behaviors for ``user`` and ``signal``.

        With an empty query and no tags, the best of the whole modality by the suggester's
        ranking (the signal's prior before any evidence, the same ordering as the quick
        choice, the five to rank and the suggestions); with tags only, the tagged behaviors in
        that ordering; with a query, the text matches ordered by ``mode``
        (:data:`SEARCH_ORDERS`). The first list waits up to :attr:`explore_wait_s` for the
        learning layer; if it is not ready by then, the library's own order.
        """
        if not query.strip() and not tags:
            suggester = self._warm(user, signal, modality)
            end = time.monotonic() + self.explore_wait_s  # the first list of a fresh install
            while suggester is None and self._suggester(user) is not None:
                with self._lock:
                    failed = (user, signal, modality) in self._learn_errors
                if failed or time.monotonic() > end:
                    break
                time.sleep(0.05)
                suggester = self._warm(user, signal, modality)
            ready = suggester is not None and hasattr(suggester, "top")
            if ready and self._learn_lock.acquire(timeout=0.5):
                try:
                    refs = gallery.default_refs(
                        cast("SuggesterSurface", suggester), signal, modality, RESULT_LIMIT
                    )
                    return self.catalog.get_many(refs)
                except KuriError:
                    pass
                finally:
                    self._learn_lock.release()
        found = self.search(modality, query, tags)
        if not query.strip():
            return self.rerank(user, signal, found)
        return self.rerank(user, signal, found, query=query, mode=mode)

    def rerank(
        self,
        user: str,
        signal: Signal,
        behaviors: list[Behavior],
        *,
        query: str = "",
        mode: str = SEARCH_ORDER,
    ) -> list[Behavior]:
        """``behaviors`` in the suggester's ordering (as is until it is ready).

        With a ``query`` the list is a text search's, best match first, and ``mode`` says how
        the two orders meet: ``tiebreak`` keeps behaviors that match the query's words better
        first (each word held: 2, only a synonym: 1) and orders each such tier by the user's
        model; ``blend`` fuses the text
        rank and the model's rank (reciprocal rank fusion, k = 60; Cormack et al. 2009).
        """
        if not behaviors:
            return behaviors
        if mode not in SEARCH_ORDERS:
            raise KuriError(f"search order: {mode!r} is not one of {', '.join(SEARCH_ORDERS)}")
        suggester = self._warm(user, signal, behaviors[0].modality)
        if suggester is None or not self._learn_lock.acquire(timeout=0.5):
            return behaviors
        try:
            order = suggester.order(signal, behaviors[0].modality, [b.ref for b in behaviors])
        except Exception:  # keep relevance order when the model cannot score
            return behaviors
        finally:
            self._learn_lock.release()
        by_ref = {b.ref: b for b in behaviors}
        model_rank = {r: i for i, r in enumerate(order)}
        if query.strip():
            text_rank = {b.ref: i for i, b in enumerate(behaviors)}
            if mode == "blend":
                key = {r: -(1 / (60 + text_rank[r]) + 1 / (60 + model_rank[r])) for r in by_ref}
            else:
                tiers = gallery.query_tiers(query, behaviors)
                key = {r: (-tiers[r], model_rank[r]) for r in by_ref}  # type: ignore[misc]
            return sorted(behaviors, key=lambda b: key[b.ref])
        return [by_ref[r] for r in order if r in by_ref]

    def suggestions(
        self, user: str, signal: Signal, modality: Modality, *, k: int = 5
    ) -> list[SuggestionRow] | str:
        """The top ``k`` suggestions, or a sentence saying what suggestions still need."""
        if self._suggester(user) is None:
            return (
                "Suggestions need the learning layer (kuri_customizer.learning), which is "
                "turned off or not installed here."
            )
        suggester = self._warm(user, signal, modality)
        if suggester is None:
            with self._lock:
                error = self._learn_errors.pop((user, signal, modality), None)
            if error:
                return f"Suggestions are not available: {error}"
            return (
                "Preparing suggestions: the features of the library are being computed "
                "(the first time takes a while). Press the button again in a moment."
            )
        # The background thread may hold the lock for minutes (the first features of another
        # modality): then say so rather than block the click.
        if not self._learn_lock.acquire(timeout=2.0):
            return (
                "Suggestions are being updated: the learning layer is busy preparing features. "
                "Press the button again in a moment."
            )
        try:
            raw = suggester.suggest(signal, modality, top=k)
            evidence = suggester.n_evidence(signal, modality)
        finally:
            self._learn_lock.release()
        out = []
        for item in raw:
            reason = explain.why(getattr(item, "explanation", None), self._name, evidence=evidence)
            out.append(SuggestionRow(BehaviorRef.parse(item.ref), float(item.score), reason))
        if not out:
            return "No suggestions yet: try a few options or answer a quick choice first."
        return out

    def _name(self, ref: BehaviorRef) -> str:
        """A behavior's display name (its ref when unknown)."""
        try:
            return self.behavior(BehaviorRef.parse(ref)).label
        except KuriError:
            return str(ref)

    def quick_query(
        self, user: str, signal: Signal, modality: Modality, pool: list[Behavior], *, seed: int
    ) -> list[Behavior]:
        """Three options for a quick choice: the most informative ones once the learning
        layer is ready, else three spread over ``pool`` (deterministic given ``seed``)."""

        suggester = self._warm(user, signal, modality)
        if suggester is not None and self._learn_lock.acquire(timeout=2.0):
            try:
                refs = suggester.next_query(signal, modality, k=3)
                picked = [self.behavior(r) for r in refs]
                if len(picked) == 3 and len(set(refs)) == 3:
                    return picked
            except Exception:  # fall back to a random triple below
                pass
            finally:
                self._learn_lock.release()
        if len(pool) < 3:
            raise KuriError(f"quick choice: need at least 3 {modality.value} options to ask")
        rng = np.random.default_rng(seed)
        idx = rng.choice(len(pool), size=3, replace=False)
        return [pool[int(i)] for i in idx]

    def learned(
        self, user: str, signal: Signal, modality: Modality, fn: Callable[[SuggesterSurface], Any]
    ) -> Any:
        """``fn(suggester)`` under the learning lock once (user, signal, modality) is ready;
        None while it is not (a warm-up is scheduled), when busy, or when ``fn`` fails."""
        suggester = self._warm(user, signal, modality)
        if suggester is None or not self._learn_lock.acquire(timeout=2.0):
            return None
        try:
            return fn(suggester)
        except Exception:  # noqa: BLE001 - the page falls back to what it has
            return None
        finally:
            self._learn_lock.release()

    def rank_options(self, user: str, signal: Signal, modality: Modality, k: int) -> list[Behavior]:
        """``k`` informative, diverse options to rank (:func:`gallery.rank_refs`), or []
        while the learning layer is not ready (the page then ranks its list's best)."""
        refs = self.learned(
            user, signal, modality, lambda s: gallery.rank_refs(s, signal, modality, k)
        )
        return [self.behavior(r) for r in refs or ()]

    def _notify_trainer(self, user: str, modality: Modality) -> None:
        """Tell the background trainer about a new exploration (it retrains when enough
        arrived; it never blocks the page)."""
        if not self.learning or self._suggester_factory is not None:
            return
        with self._lock:
            if self._trainer is None:
                from kuri_customizer.learning.features.worker import BackgroundTrainer  # torch

                self._trainer = BackgroundTrainer(self.data_dir, self.library)
            trainer = self._trainer
        with contextlib.suppress(Exception):
            trainer.notify(user, modality)

    def close(self) -> None:
        """Stop the background learning threads (the store and library stay open)."""
        with self._lock:
            trainer, self._trainer = self._trainer, None
            pool, self._pool = self._pool, None
        if trainer is not None:
            with contextlib.suppress(Exception):
                trainer.close()
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)

    # ------------------------------------------------------------------ export
    def export(self, user: str) -> tuple[str, bytes, Path]:
        """Export ``user``'s final signals; returns (file name, content, saved path)
        (:func:`kuri_customizer.app.exporting.export`)."""
        return exporting.export(self.data_dir, self.library, user)


def _one_torch_thread() -> None:
    """Learning in the background uses one CPU thread, so the page stays responsive."""
    import torch

    torch.set_num_threads(1)
