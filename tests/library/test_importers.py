"""Importers: good and broken files of every supported kind, ids, tags, re-imports."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.library import open_library
from kuri_customizer.library.catalog import Library
from kuri_customizer.library.decode import DecodeError, Decoder
from kuri_customizer.library.importers import (
    import_collection,
    name_words,
    read_ids_csv,
    read_tags_csv,
)
from kuri_customizer.library.records import AuditoryData, KineticData, VisualData
from kuri_customizer.names import BehaviorRef, Modality


def visual(lib: Library, ref: str) -> VisualData:
    """The data of ``ref``, which must be a screen animation."""
    data = lib.load(ref)
    assert isinstance(data, VisualData), ref
    return data


def sound(lib: Library, ref: str) -> AuditoryData:
    """The data of ``ref``, which must be a sound."""
    data = lib.load(ref)
    assert isinstance(data, AuditoryData), ref
    return data


def movement(lib: Library, ref: str) -> KineticData:
    """The data of ``ref``, which must be a head movement."""
    data = lib.load(ref)
    assert isinstance(data, KineticData), ref
    return data


def _video(path, fourcc: str, n: int = 8, size=(64, 48)) -> None:
    import cv2

    codec = cv2.VideoWriter_fourcc(*fourcc)  # type: ignore[attr-defined]  # absent from cv2's stubs
    w = cv2.VideoWriter(str(path), codec, 10, size)
    assert w.isOpened()
    for i in range(n):
        frame = np.zeros((size[1], size[0], 3), np.uint8)
        frame[:, : (i + 1) * size[0] // n] = (0, 0, 255)
        w.write(frame)
    w.release()


@pytest.fixture
def visual_dir(tmp_path):
    import cv2
    from PIL import Image

    d = tmp_path / "vis"
    (d / "sub").mkdir(parents=True)
    frames = [Image.new("RGB", (40, 30), (i * 40, 80, 200)) for i in range(5)]
    frames[0].save(
        d / "blueLight.gif", save_all=True, append_images=frames[1:], duration=100, loop=0
    )
    _video(d / "sub" / "wipe_red.mp4", "mp4v")
    _video(d / "spinner.webm", "VP80")
    cv2.imwrite(str(d / "still-check.png"), np.full((300, 600, 3), (0, 255, 0), np.uint8))
    cv2.imwrite(str(d / "photo.jpg"), np.full((20, 20, 3), 128, np.uint8))
    (d / "broken.gif").write_bytes(b"GIF89a" + os.urandom(64))
    (d / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"nope")
    (d / "empty.mp4").write_bytes(b"")
    (d / "notes.txt").write_text("ignored")
    return d


def test_visual_import(fresh_home, visual_dir) -> None:
    lib = open_library(fresh_home, build=False)
    builtin_before = lib.count(collection="builtin")
    rep = import_collection(lib, visual_dir, modality="visual", collection="mine")
    # sorted path order: blueLight.gif broken.gif broken.png empty.mp4 photo.jpg spinner.webm
    #                    still-check.png sub/wipe_red.mp4
    assert [r.id for r in rep.imported] == [0, 4, 5, 6, 7]
    assert {f for f, _ in rep.skipped} == {"broken.gif", "broken.png", "empty.mp4"}
    assert all(reason for _, reason in rep.skipped) and rep.ignored == 1
    gif = lib.load("mine/visual:0")
    assert (
        isinstance(gif, VisualData)
        and gif.frames.shape == (5, 30, 40, 3)
        and gif.fps == pytest.approx(10)
    )
    assert gif.frames[0, 0, 0].tolist() == [0, 80, 200]
    still = visual(lib, "mine/visual:6")
    assert still.frames.shape == (1, 128, 256, 3)  # downscaled to <= 256 px, 1-frame animation
    assert tuple(still.frames[0, 0, 0]) == (0, 255, 0)  # RGB order
    mp4 = visual(lib, "mine/visual:7")
    assert mp4.frames.shape[0] == 8 and mp4.fps == pytest.approx(10)
    assert mp4.frames[-1, 24, 60, 0] > 200  # red, in RGB
    assert visual(lib, "mine/visual:5").frames.shape[0] == 8
    b = lib.get("mine/visual:0")
    assert b.tags == ("blue", "light") and b.name == "blueLight"
    assert lib.get("mine/visual:6").tags == ("still", "check")
    assert lib.count(collection="builtin") == builtin_before
    assert lib.thumbnail("mine/visual:0").is_file()
    assert [h.ref for h in lib.search("light", collection="mine")] == [
        BehaviorRef.parse("mine/visual:0")
    ]


@pytest.fixture
def audio_dir(tmp_path):
    import soundfile as sf

    d = tmp_path / "aud"
    d.mkdir()
    t = np.arange(16000) / 16000
    for name, f in [("beep.wav", 440), ("chirp.flac", 880), ("purr.ogg", 110), ("alarm.mp3", 660)]:
        sf.write(d / name, (0.4 * np.sin(2 * np.pi * f * t)).astype(np.float32), 16000)
    sf.write(d / "stereo.wav", np.stack([0.5 * np.sin(2 * np.pi * 300 * t)] * 2, 1), 22050)
    (d / "broken.wav").write_bytes(b"RIFF\x00\x00\x00\x00WAVEjunk")
    (d / "broken.mp3").write_bytes(os.urandom(200))
    return d


def test_auditory_import_with_ids_and_tags(fresh_home, audio_dir, tmp_path) -> None:
    ids = tmp_path / "ids.csv"
    ids.write_text(
        ",fname\n536,beep.wav\n2,chirp.flac\n7,purr.ogg\n9,alarm.mp3\n11,stereo.wav\n12,broken.wav\n"
    )
    tags = tmp_path / "tags.csv"
    tags.write_text('file,tags\nbeep.wav,short;high;robot\nchirp.flac,"bird,happy"\n')
    lib = open_library(fresh_home, build=False)
    rep = import_collection(
        lib, audio_dir, modality="auditory", collection="study", ids_csv=ids, tags_csv=tags
    )
    assert [r.id for r in rep.imported] == [2, 7, 9, 11, 536]
    skipped = dict(rep.skipped)
    assert "no id" in skipped["broken.mp3"] and "broken.wav" in skipped
    beep = lib.load("study/auditory:536")
    assert (
        isinstance(beep, AuditoryData)
        and beep.sample_rate == 16000
        and beep.waveform.dtype == np.float32
    )
    assert beep.waveform.shape == (16000,) and np.abs(beep.waveform).max() <= 1.0
    assert lib.get("study/auditory:536").tags == ("short", "high", "robot")
    assert lib.get("study/auditory:2").tags == ("bird", "happy")
    assert lib.get("study/auditory:9").tags == ("alarm",)
    stereo = sound(lib, "study/auditory:11")
    assert stereo.waveform.ndim == 1 and stereo.sample_rate == 22050
    assert lib.get("study/auditory:7").duration_s == pytest.approx(1.0)
    assert lib.thumbnail("study/auditory:7").is_file()


@pytest.fixture
def kinetic_dir(tmp_path):
    d = tmp_path / "kin"
    d.mkdir()
    t = np.linspace(0, 2, 21)
    rows = "\n".join(f"{ti:.3f},{0.3 * np.sin(ti):.4f},{-0.1:.2f},{0.1:.2f}" for ti in t)
    (d / "a_header.csv").write_text("time,pan,tilt,eyelids\n" + rows + "\n")
    (d / "b_plain.csv").write_text("0.1,0.0,0.1\n0.2,0.1,0.2\n0.3,0.2,0.3\n")
    np.save(d / "c_traj.npy", np.zeros((10, 3)) + [0.0, 0.0, 0.1])
    (d / "d_out_of_range.csv").write_text("pan,tilt,eyelids\n0,0,0.1\n0,0.5,0.1\n")
    np.save(d / "e_wrong_shape.npy", np.zeros((10, 2)))
    (d / "f_text.csv").write_text("pan,tilt,eyelids\n0,zero,0.1\n0,0,0.1\n")
    (d / "g_reordered.csv").write_text("eyelids,pan,tilt\n0.2,0.1,-0.5\n0.3,0.2,-0.6\n")
    return d


def test_kinetic_import(fresh_home, kinetic_dir) -> None:
    lib = open_library(fresh_home, build=False)
    rep = import_collection(
        lib, kinetic_dir, modality="kinetic", collection="moves", in_process=True
    )
    assert [r.id for r in rep.imported] == [0, 1, 2, 6]
    skipped = dict(rep.skipped)
    assert (
        "tilt = 0.5" in skipped["d_out_of_range.csv"]
        and "[-0.92, 0.29]" in skipped["d_out_of_range.csv"]
    )
    assert "(T, 3)" in skipped["e_wrong_shape.npy"]
    assert "line 2" in skipped["f_text.csv"]
    a = lib.load("moves/kinetic:0")
    assert isinstance(a, KineticData) and a.trajectory.shape == (21, 3)
    assert (
        a.times is not None and a.rate == pytest.approx(10.0) and a.duration_s == pytest.approx(2.0)
    )
    b = movement(lib, "moves/kinetic:1")
    assert b.times is None and b.rate == 10.0 and b.trajectory[2].tolist() == [0.3, 0.2, 0.3]
    g = movement(lib, "moves/kinetic:6")
    assert g.trajectory[0].tolist() == [0.1, -0.5, 0.2]
    assert lib.thumbnail("moves/kinetic:2").is_file()


def test_reimport_updates_consistently(fresh_home, kinetic_dir, tmp_path) -> None:
    lib = open_library(fresh_home, build=False)
    import_collection(lib, kinetic_dir, modality="kinetic", collection="moves", in_process=True)
    v1 = lib.version
    before = lib.get("moves/kinetic:1")
    # move the originals: data was cached, so it still loads
    moved = tmp_path / "moved"
    shutil.move(str(kinetic_dir), moved)
    assert movement(lib, "moves/kinetic:0").trajectory.shape == (21, 3)
    # break b_plain, delete g_reordered, change c_traj, then re-import
    (moved / "b_plain.csv").write_text("garbage,,\n")
    (moved / "g_reordered.csv").unlink()
    np.save(moved / "c_traj.npy", np.zeros((5, 3)) + [0.2, 0.0, 0.1])
    rep = import_collection(lib, moved, modality="kinetic", collection="moves", in_process=True)
    assert [str(r) for r in rep.removed] == ["moves/kinetic:6"]  # 6 files left: ids 0..5
    assert lib.get("moves/kinetic:1") == before  # broken this time: keeps its previous record
    assert movement(lib, "moves/kinetic:2").trajectory.shape == (5, 3)
    assert lib.count(collection="moves") == 3
    assert lib.version != v1


def test_reimport_removes_gone_files(fresh_home, kinetic_dir) -> None:
    lib = open_library(fresh_home, build=False)
    import_collection(lib, kinetic_dir, modality="kinetic", collection="moves", in_process=True)
    for f in ("d_out_of_range.csv", "e_wrong_shape.npy", "f_text.csv", "g_reordered.csv"):
        (kinetic_dir / f).unlink()
    (kinetic_dir / "c_traj.npy").unlink()
    rep = import_collection(
        lib, kinetic_dir, modality="kinetic", collection="moves", in_process=True
    )
    assert [r.id for r in rep.imported] == [0, 1]
    assert sorted(r.id for r in rep.removed) == [2, 6]
    assert [r.id for r in lib.refs("kinetic", collection="moves")] == [0, 1]
    assert len(list((fresh_home / "cache/imported/moves/kinetic").glob("*.npz"))) == 2


def test_bad_arguments(fresh_home, tmp_path) -> None:
    lib = open_library(fresh_home, build=False)
    with pytest.raises(NotFoundError, match="no such file"):
        import_collection(lib, tmp_path / "nope", modality="visual", collection="x")
    with pytest.raises(ValidationError, match="collection"):
        import_collection(lib, tmp_path, modality="visual", collection="builtin")
    with pytest.raises(ValidationError, match="modality"):
        import_collection(lib, tmp_path, modality="smell", collection="x")


def test_csv_readers(tmp_path) -> None:
    p = tmp_path / "ids.csv"
    p.write_text("id,file\n3,a.wav\n4,b.wav\n")
    assert read_ids_csv(p) == {"a.wav": 3, "b.wav": 4}
    p.write_text("a.wav,3\nb.wav,4\n")
    assert read_ids_csv(p) == {"a.wav": 3, "b.wav": 4}
    p.write_text(",fname\n0,a.wav\n0,b.wav\n")
    with pytest.raises(ValidationError, match="already given"):
        read_ids_csv(p)
    p.write_text("a,b\nc,d\n")
    with pytest.raises(ValidationError, match="integer id"):
        read_ids_csv(p)
    t = tmp_path / "tags.csv"
    t.write_text("x.gif,Red; Light ;blink\ny.gif,a,b,c\n")
    assert read_tags_csv(t) == {"x.gif": ("red", "light", "blink"), "y.gif": ("a", "b", "c")}
    t.write_text("lonely\n")
    with pytest.raises(ValidationError, match="FILE,TAGS"):
        read_tags_csv(t)
    assert name_words(tmp_path / "blueLight-02_big.gif") == ("blue", "light", "big")


@pytest.mark.study
def test_study_auditory_ids_csv(study_dir) -> None:
    ids = read_ids_csv(study_dir / "catalog" / "auditory_files.csv")
    assert len(ids) == 867 and sorted(ids.values()) == list(range(867))
    assert ids["discreet-song.wav"] == 0


def test_decoder_timeout_and_restart(tmp_path) -> None:
    import soundfile as sf

    fifo = tmp_path / "hang.wav"
    os.mkfifo(fifo)  # opening it for reading blocks forever: a hanging decoder
    good = tmp_path / "ok.wav"
    sf.write(good, np.zeros(800, np.float32), 8000)
    with Decoder(timeout_s=1.5) as dec:
        with pytest.raises(DecodeError, match="longer than"):
            dec.decode(fifo, Modality.AUDITORY, tmp_path / "out1.npz")
        out = dec.decode(good, Modality.AUDITORY, tmp_path / "out2.npz")
        assert out.duration_s == pytest.approx(0.1)


def test_reimport_same_folder_is_idempotent(fresh_home, kinetic_dir) -> None:
    lib = open_library(fresh_home, build=False)
    import_collection(lib, kinetic_dir, modality="kinetic", collection="moves", in_process=True)
    first = [lib.get(r) for r in lib.refs("kinetic", collection="moves")]
    version = lib.version
    rep = import_collection(
        lib, kinetic_dir, modality="kinetic", collection="moves", in_process=True
    )
    assert [lib.get(r) for r in lib.refs("kinetic", collection="moves")] == first
    assert lib.version == version and rep.removed == []
    other = import_collection(
        lib, kinetic_dir, modality="kinetic", collection="other", in_process=True
    )
    assert [r.id for r in other.imported] == [
        r.ref.id for r in first
    ]  # same ids, another collection
    assert lib.count(collection="moves") == len(first)
