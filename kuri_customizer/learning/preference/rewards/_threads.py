"""Run small, latency-bound linear algebra on one BLAS thread.

The posterior updates, query selection and re-scoring multiply matrices of a few hundred
rows: a multi-threaded BLAS gains little there and, on a busy machine (the app's server, a
test run beside other jobs), oversubscribed BLAS threads make them 10-20× slower. When
``threadpoolctl`` is installed these code paths limit BLAS to one thread; without it they run
unchanged.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from threadpoolctl import ThreadpoolController

_CONTROLLER: Any = None
_TRIED = False


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Context manager: BLAS limited to one thread inside (a no-op without threadpoolctl)."""
    global _CONTROLLER, _TRIED
    if not _TRIED:
        _TRIED = True
        try:
            _CONTROLLER = ThreadpoolController()
        except Exception:  # noqa: BLE001 - optional helper; any failure means "no limit"
            _CONTROLLER = None
    if _CONTROLLER is None:
        yield
        return
    with _CONTROLLER.limit(limits=1, user_api="blas"):
        yield
