"""Signal processing of the auditory library: fades, loudness, normalization, MFCC.

Loudness follows ITU-R BS.1770 in a simplified form ("LUFS-like"): a K-weighting
approximation (RBJ high shelf +4 dB at 1.5 kHz and a 38 Hz high-pass, designed for the
actual sample rate), 400 ms blocks with 75 % overlap (one block for shorter sounds), an
absolute gate at -70 and a relative gate 10 LU below the ungated level.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

SAMPLE_RATE = 22050
"""Samples per second of every built-in sound."""
TARGET_LUFS = -20.0
"""Common loudness of the built-in sounds."""
PEAK_MAX = 0.98
"""Largest sample magnitude after normalization (below the 0.99 clipping guard)."""
FADE_IN_S = 0.01
FADE_OUT_S = 0.03


def fade(
    x: np.ndarray, sr: int, *, fade_in_s: float = FADE_IN_S, fade_out_s: float = FADE_OUT_S
) -> np.ndarray:
    """Raised-cosine fade in and out, so the first and last samples are exactly 0 (no clicks).

    Args:
        x: shape (N,) waveform.

    Returns:
        A faded copy, shape (N,).
    """
    y = np.array(x, dtype=np.float64)
    n_in = min(len(y) // 2, max(2, int(fade_in_s * sr)))
    n_out = min(len(y) // 2, max(2, int(fade_out_s * sr)))
    y[:n_in] *= np.sin(0.5 * np.pi * np.linspace(0.0, 1.0, n_in)) ** 2
    y[len(y) - n_out :] *= np.cos(0.5 * np.pi * np.linspace(0.0, 1.0, n_out)) ** 2
    return y


def _biquad_high_shelf(f0: float, gain_db: float, sr: int) -> np.ndarray:
    a_ = 10 ** (gain_db / 40)
    w0 = 2 * np.pi * f0 / sr
    alpha = np.sin(w0) / 2 * np.sqrt(2.0)  # Q = 1/sqrt(2)
    cw = np.cos(w0)
    b = [
        a_ * ((a_ + 1) + (a_ - 1) * cw + 2 * np.sqrt(a_) * alpha),
        -2 * a_ * ((a_ - 1) + (a_ + 1) * cw),
        a_ * ((a_ + 1) + (a_ - 1) * cw - 2 * np.sqrt(a_) * alpha),
    ]
    a = [
        (a_ + 1) - (a_ - 1) * cw + 2 * np.sqrt(a_) * alpha,
        2 * ((a_ - 1) - (a_ + 1) * cw),
        (a_ + 1) - (a_ - 1) * cw - 2 * np.sqrt(a_) * alpha,
    ]
    return np.array([*(np.array(b) / a[0]), 1.0, a[1] / a[0], a[2] / a[0]])


@lru_cache(maxsize=8)
def _k_weighting(sr: int) -> np.ndarray:
    from scipy.signal import butter

    hp = butter(2, 38.0, btype="highpass", fs=sr, output="sos")
    return np.vstack([_biquad_high_shelf(1500.0, 4.0, sr)[None, :], hp])


def loudness_lufs(x: np.ndarray, sr: int) -> float:
    """Integrated loudness (LUFS-like, see the module docstring) of a mono waveform (N,)."""
    from scipy.signal import sosfilt

    y = sosfilt(_k_weighting(sr), np.asarray(x, np.float64))
    block, hop = int(0.4 * sr), int(0.1 * sr)
    if len(y) <= block:
        z = np.array([np.mean(y**2)])
    else:
        c = np.concatenate([[0.0], np.cumsum(y**2)])
        starts = np.arange(0, len(y) - block + 1, hop)
        z = (c[starts + block] - c[starts]) / block
    z = z[-0.691 + 10 * np.log10(np.maximum(z, 1e-20)) > -70.0]
    if len(z) == 0:
        return -70.0
    rel = -0.691 + 10 * np.log10(np.mean(z)) - 10.0
    z = z[-0.691 + 10 * np.log10(np.maximum(z, 1e-20)) > rel]
    return float(-0.691 + 10 * np.log10(np.mean(z)))


def normalize(
    x: np.ndarray, sr: int, *, target_lufs: float = TARGET_LUFS, peak_max: float = PEAK_MAX
) -> np.ndarray:
    """Scale to ``target_lufs`` with a soft limiter on the peaks, never above ``peak_max``.

    Sounds whose peaks would exceed ``peak_max`` at the target loudness (clicks, thumps) go
    through ``peak_max * tanh(y / peak_max)`` and are re-measured (twice at most); a final
    plain scale guarantees the peak bound.

    Returns:
        Shape (N,), float32.
    """
    y = np.asarray(x, np.float64)
    for _ in range(3):
        level = loudness_lufs(y, sr)
        y = y * 10 ** ((target_lufs - level) / 20.0)
        if float(np.max(np.abs(y))) <= peak_max:
            break
        y = peak_max * np.tanh(y / peak_max)
    peak = float(np.max(np.abs(y)))
    if peak > peak_max:
        y = y * (peak_max / peak)
    return y.astype(np.float32)


@lru_cache(maxsize=8)
def _mel_filters(sr: int, n_fft: int, n_mels: int, fmin: float, fmax: float) -> np.ndarray:
    def hz_to_mel(f: np.ndarray) -> np.ndarray:
        return 2595.0 * np.log10(1.0 + f / 700.0)

    mels = np.linspace(hz_to_mel(np.array(fmin)), hz_to_mel(np.array(fmax)), n_mels + 2)
    hz = 700.0 * (10 ** (mels / 2595.0) - 1.0)
    freqs = np.fft.rfftfreq(n_fft, 1.0 / sr)
    fb = np.zeros((n_mels, len(freqs)))
    for m in range(n_mels):
        lo, mid, hi = hz[m], hz[m + 1], hz[m + 2]
        fb[m] = np.maximum(0.0, np.minimum((freqs - lo) / (mid - lo), (hi - freqs) / (hi - mid)))
    return fb


def mfcc(
    x: np.ndarray,
    sr: int,
    *,
    n_mfcc: int = 13,
    n_fft: int = 1024,
    hop: int = 512,
    n_mels: int = 40,
    floor_db: float = 50.0,
) -> np.ndarray:
    """Mel-frequency cepstral coefficients.

    Log-mel power in dB (floored ``floor_db`` below the loudest band of the loudest frame, so
    silence and faint noise read the same), DCT-II (orthonormal).

    Returns:
        Shape (frames, n_mfcc); column 0 is the log-energy term.
    """
    from scipy.fft import dct

    y = np.asarray(x, np.float64)
    if len(y) < n_fft:
        y = np.pad(y, (0, n_fft - len(y)))
    n = 1 + (len(y) - n_fft) // hop
    idx = np.arange(n_fft)[None, :] + hop * np.arange(n)[:, None]
    spec = np.abs(np.fft.rfft(y[idx] * np.hanning(n_fft), axis=1)) ** 2
    mel = spec @ _mel_filters(sr, n_fft, n_mels, 50.0, min(10000.0, sr / 2)).T
    db = 10 * np.log10(np.maximum(mel, 1e-20))
    db = np.maximum(db, db.max() - floor_db)
    return dct(db, type=2, norm="ortho", axis=1)[:, :n_mfcc]


def mfcc_stats(x: np.ndarray, sr: int) -> np.ndarray:
    """MFCC statistics: means of MFCC 1–12 over the first, middle and last third of the frames,
    and their standard deviation over all frames (c0 left out: loudness is normalized).

    The thirds keep the direction of a sound (a rising chirp differs from a falling one).

    Returns:
        Shape (48,): 3 × 12 means, then 12 standard deviations.
    """
    c = mfcc(x, sr)[:, 1:13]
    parts = np.array_split(c, 3) if len(c) >= 3 else [c, c, c]
    return np.concatenate([*(p.mean(axis=0) for p in parts), c.std(axis=0)])


def end_click(x: np.ndarray, sr: int, *, edge_s: float = 0.001, limit: float = 0.03) -> bool:
    """True when a sound would click at an end: its first or last sample above 1e-3, or any
    sample within ``edge_s`` of either end above ``limit`` (the fades keep both far below)."""
    y = np.abs(np.asarray(x, np.float64))
    k = max(1, int(edge_s * sr))
    return bool(y[0] > 1e-3 or y[-1] > 1e-3 or y[:k].max() > limit or y[-k:].max() > limit)
