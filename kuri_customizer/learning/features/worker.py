"""Background fine-tuning of a user's personal feature model while they explore.

    trainer = BackgroundTrainer(data_dir, lib, on_swap=lambda ev: print(ev.model.key))
    trainer.notify("alice", Modality.KINETIC)      # after each logged try; returns at once
    ...
    trainer.close()

After ``every`` new explorations of (user, modality) the trainer queues a job; one daemon
thread runs the jobs in order, so the caller (the page) never waits. A job:

1. starts from the features in use now (:func:`~kuri_customizer.learning.features.embeddings.default_model`:
   the user's model, else the population's, else the self-supervised default);
2. reads the user's logged presented sets of that modality (oldest first), holds out the newest
   ``val_fraction`` of them, and fine-tunes with ``method`` (CLEA by default) on the rest,
   stopping early on held-out triplet accuracy;
3. swaps the new weights in — a new version of ``user-<name>.<modality>.all.<method>.d<d>`` —
   only when their held-out triplet accuracy is at least the current model's and training
   changed them, then refreshes the library's embeddings and calls ``on_swap``.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kuri_customizer.learning.features.data import index_sets, local_sets
from kuri_customizer.learning.features.embeddings import (
    default_model,
    embed_table,
    library_embeddings,
)
from kuri_customizer.learning.features.inputs import library_inputs
from kuri_customizer.learning.features.models import (
    FeatureModel,
    model_name,
    save_model,
    user_scope,
)
from kuri_customizer.learning.features.train import TrainConfig, train
from kuri_customizer.learning.features.triplets import triplet_accuracy, validation_triplets
from kuri_customizer.library import open_library
from kuri_customizer.names import Modality, parse_modality
from kuri_customizer.store import Store

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader


@dataclass(frozen=True)
class RetrainEvent:
    """The outcome of one background job."""

    user: str
    """Whose model."""
    modality: Modality
    """Which modality."""
    swapped: bool
    """True when the new model replaced the old one."""
    old_acc: float
    """Held-out triplet accuracy of the model in use before the job."""
    new_acc: float
    """Held-out triplet accuracy of the fine-tuned model (NaN when not trained)."""
    model: FeatureModel
    """The model in use after the job."""
    reason: str
    """Why it swapped or not (one line)."""
    seconds: float
    """Wall time of the job."""


class BackgroundTrainer:
    """Fine-tunes personal models in a background thread (see the module docstring).

    Args:
        data_dir: the data directory (database, models, caches).
        lib: the open library (None: the trainer opens the data directory's catalog itself,
            without building, at its first job).
        every: new explorations of (user, modality) that trigger a job.
        method: training method of the personal model (a triplet method).
        epochs: maximum epochs per job.
        triplets_per_set: triplets drawn from each set per epoch (one user has few sets, each
            holding many possible triplets).
        val_fraction: share of the user's newest sets held out for validation.
        min_sets: fewest usable sets (train + validation) before a job trains.
        seed: seeds every job (job k uses ``seed + k``).
        on_swap: called (in the worker thread) with the event after a swap.
        on_done: called after every job, swapped or not.
    """

    def __init__(
        self,
        data_dir: Path,
        lib: LibraryReader | None = None,
        *,
        every: int = 10,
        method: str = "clea",
        epochs: int = 30,
        triplets_per_set: int = 16,
        val_fraction: float = 0.3,
        min_sets: int = 4,
        seed: int = 0,
        on_swap: Callable[[RetrainEvent], None] | None = None,
        on_done: Callable[[RetrainEvent], None] | None = None,
    ) -> None:
        if every < 1:
            raise ValueError("every must be ≥ 1")
        self.data_dir = Path(data_dir)
        self._lib = lib
        self.every = every
        self.method = method
        self.epochs = epochs
        self.triplets_per_set = triplets_per_set
        self.val_fraction = val_fraction
        self.min_sets = min_sets
        self.seed = seed
        self.on_swap = on_swap
        self.on_done = on_done
        self.events: list[RetrainEvent] = []
        """Every finished job, oldest first."""
        self.errors: list[str] = []
        """One line per job that failed."""
        self._counts: dict[tuple[str, Modality], int] = {}
        self._pending: set[tuple[str, Modality]] = set()
        self._queue: queue.Queue[tuple[str, Modality] | None] = queue.Queue()
        self._lock = threading.Lock()
        self._idle = threading.Event()
        self._idle.set()
        self._jobs = 0
        self._thread = threading.Thread(
            target=self._run, name="kuri-background-trainer", daemon=True
        )
        self._thread.start()

    @property
    def lib(self) -> Any:
        """The library the jobs read (opened at first use when none was given)."""
        with self._lock:
            if self._lib is None:
                self._lib = open_library(self.data_dir, build=False, progress=False)
            return self._lib

    # ---- what the app calls --------------------------------------------------------------
    def notify(self, user: str, modality: Modality | str, n: int = 1) -> bool:
        """Record ``n`` new explorations; returns True when this queued a retraining job."""
        key = (str(user), parse_modality(modality))
        with self._lock:
            self._counts[key] = self._counts.get(key, 0) + int(n)
            if self._counts[key] < self.every or key in self._pending:
                return False
            self._counts[key] = 0
        return self.request(*key)

    def request(self, user: str, modality: Modality | str) -> bool:
        """Queue a job now (False if one for the same user and modality is already waiting)."""
        key = (str(user), parse_modality(modality))
        with self._lock:
            if key in self._pending:
                return False
            self._pending.add(key)
            self._idle.clear()
        self._queue.put(key)
        return True

    def wait(self, timeout: float | None = None) -> bool:
        """Block until no job is queued or running; False on timeout."""
        return self._idle.wait(timeout)

    def close(self, timeout: float | None = 5.0) -> None:
        """Stop the thread after the running job (queued ones are dropped)."""
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                break
        self._queue.put(None)
        self._thread.join(timeout)

    # ---- the worker thread ---------------------------------------------------------------
    def _run(self) -> None:
        while True:
            key = self._queue.get()
            if key is None:
                return
            try:
                event = self.retrain(*key)
                self.events.append(event)
                if event.swapped and self.on_swap is not None:
                    self.on_swap(event)
                if self.on_done is not None:
                    self.on_done(event)
            except Exception as exc:  # a failed job must not kill the thread
                self.errors.append(f"{key[0]}/{key[1].value}: {type(exc).__name__}: {exc}")
            finally:
                with self._lock:
                    self._pending.discard(key)
                    if not self._pending:
                        self._idle.set()

    def retrain(self, user: str, modality: Modality) -> RetrainEvent:
        """Run one job synchronously (the thread calls this; tests may too)."""
        start = time.perf_counter()
        self._jobs += 1
        seed = self.seed + self._jobs
        current = default_model(self.data_dir, self.lib, modality, user=user)
        table = library_inputs(self.data_dir, self.lib, modality)
        with Store.open(self.data_dir) as store:
            logged = local_sets(store, user=user, modality=modality)
        sets = index_sets(logged, table).sets
        k_val = max(1, int(round(self.val_fraction * len(sets))))
        train_sets, val_sets = sets[: len(sets) - k_val], sets[len(sets) - k_val :]

        def done(
            swapped: bool, new_acc: float, model: FeatureModel, reason: str, old: float
        ) -> RetrainEvent:
            return RetrainEvent(
                user, modality, swapped, old, new_acc, model, reason, time.perf_counter() - start
            )

        if len(sets) < self.min_sets or not train_sets:
            return done(
                False, math.nan, current, f"{len(sets)} usable sets; need {self.min_sets}", math.nan
            )
        config = TrainConfig(
            modality=modality, method=self.method, dim=current.dim, epochs=self.epochs, seed=seed,
            patience=max(5, self.epochs // 4), batch_size=64, selection="val",
            triplets_per_set=self.triplets_per_set,
        )  # fmt: skip
        # the trainer scores the starting weights (epoch 0) and every epoch on the same fixed
        # held-out triplets, so old and new accuracies compare like with like
        vtrip = validation_triplets(val_sets, per_set=config.val_triplets_per_set, seed=seed + 7)
        old_acc = triplet_accuracy(embed_table(current, table), vtrip)
        init = {k: v.clone() for k, v in current.net.state_dict().items()}
        res = train(config, table.x, train_sets, val_sets, init_state=init)
        new_acc = res.val_acc
        if res.best_epoch == 0 or not new_acc >= old_acc:
            return done(
                False,
                new_acc,
                current,
                f"no epoch beat the current model on held-out sets ({new_acc:.3f} vs {old_acc:.3f}); kept",
                old_acc,
            )
        meta = {
            "name": model_name(user_scope(user), modality, None, self.method, current.dim),
            "scope": user_scope(user),
            "signal": None,
            "source": "local",
            "user": user,
            "data_fingerprint": f"local:{user}:{len(sets)}",
            "library_version": table.version,
            "inputs_version": current.meta.get("inputs_version"),
            "config": config.to_json(),
            "init": current.key,
            "n_train_sets": len(train_sets),
            "n_val_sets": len(val_sets),
            "metrics": {"val_acc": new_acc, "initial_val_acc": old_acc, "best_epoch": res.best_epoch,
                        "seconds": res.seconds, "steps": res.steps},
        }  # fmt: skip
        model = save_model(self.data_dir, res.net, meta)
        library_embeddings(self.data_dir, self.lib, modality, model)  # refresh the cache now
        return done(
            True, new_acc, model, f"held-out accuracy {old_acc:.3f} → {new_acc:.3f}", old_acc
        )
