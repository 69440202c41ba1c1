"""Loudness, normalization, fades and MFCC of the auditory library (pure functions)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kuri_customizer.library.builtin.auditory_dsp import (
    PEAK_MAX,
    end_click,
    fade,
    loudness_lufs,
    mfcc,
    mfcc_stats,
    normalize,
)

SR = 22050


def _sine(freq: float, seconds: float, amp: float = 1.0) -> np.ndarray:
    t = np.arange(int(seconds * SR)) / SR
    return amp * np.sin(2 * np.pi * freq * t)


def test_full_scale_1khz_sine_reads_about_minus_3() -> None:
    # BS.1770: a 0 dBFS 997 Hz sine reads -3.01 LKFS; our K-weighting approximation is close.
    assert loudness_lufs(_sine(997.0, 2.0), SR) == pytest.approx(-3.0, abs=0.8)


def test_loudness_scales_with_gain() -> None:
    x = _sine(440.0, 1.0, 0.5)
    assert loudness_lufs(0.1 * x, SR) == pytest.approx(loudness_lufs(x, SR) - 20.0, abs=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    freq=st.floats(60.0, 5000.0),
    amp=st.floats(1e-3, 10.0),
    seconds=st.floats(0.3, 2.0),
    clicky=st.booleans(),
)
def test_normalize_hits_target_or_peak(
    freq: float, amp: float, seconds: float, clicky: bool
) -> None:
    x = _sine(freq, seconds, amp)
    if clicky:  # a sparse impulse train: high crest factor
        x = np.zeros_like(x)
        x[:: SR // 4] = amp
    y = normalize(fade(x, SR), SR)
    assert y.dtype == np.float32
    assert float(np.max(np.abs(y))) <= PEAK_MAX + 1e-6
    if not clicky:
        assert loudness_lufs(y, SR) == pytest.approx(-20.0, abs=0.05)


def test_fade_zeroes_the_ends_and_keeps_the_middle() -> None:
    x = np.ones(SR)
    y = fade(x, SR)
    assert y[0] == 0.0 and y[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.all(y[SR // 4 : 3 * SR // 4] == 1.0)
    assert not end_click(y, SR)
    assert end_click(x, SR)


def test_mfcc_shapes_and_pitch_sensitivity() -> None:
    a, b = _sine(440.0, 1.0), _sine(1760.0, 1.0)
    assert mfcc(a, SR).shape[1] == 13
    assert mfcc_stats(a, SR).shape == (48,)
    assert np.linalg.norm(mfcc_stats(a, SR) - mfcc_stats(b, SR)) > 10.0
    assert np.linalg.norm(mfcc_stats(a, SR) - mfcc_stats(0.3 * a, SR)) < 1e-6
    # Direction matters: a rising glide differs from a falling one.
    t = np.arange(SR) / SR
    up = np.sin(2 * np.pi * np.cumsum(300 * 4**t) / SR)
    assert np.linalg.norm(mfcc_stats(up, SR) - mfcc_stats(up[::-1], SR)) > 4.0
    assert len(mfcc(np.zeros(100), SR)) == 1
