"""The page's thumbnails as data URIs: a PNG that fits goes as it is, a larger one shrinks."""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np
from PIL import Image

from kuri_customizer.app import media


def _png(path: Path, w: int, h: int) -> Path:
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 255, (h, w, 3), dtype=np.uint8)).save(path)
    return path


def test_a_thumbnail_that_fits_is_sent_as_its_png_bytes(tmp_path: Path) -> None:
    path = _png(tmp_path / "t.png", 128, 96)
    uri = media.thumbnail_uri(path, px=media.GALLERY_PX[0])
    assert uri.startswith("data:image/png;base64,")
    assert base64.b64decode(uri.split(",", 1)[1]) == path.read_bytes()


def test_a_larger_thumbnail_is_shrunk_to_a_jpeg(tmp_path: Path) -> None:
    import io

    path = _png(tmp_path / "big.png", 128, 96)
    uri = media.thumbnail_uri(path, px=64)
    assert uri.startswith("data:image/jpeg;base64,")
    with Image.open(io.BytesIO(base64.b64decode(uri.split(",", 1)[1]))) as img:
        assert img.size == (64, 48)


def test_a_missing_or_unreadable_thumbnail_gives_no_uri(tmp_path: Path) -> None:
    assert media.thumbnail_uri(tmp_path / "absent.png") == ""
    assert media._png_size(b"not a png at all, 24 bytes") is None
