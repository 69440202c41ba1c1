"""Per-user files are named injectively and owned by record: deleting one user never touches
another user's exports, models or cached embeddings (issue 15, "Data loss")."""

from __future__ import annotations

from pathlib import Path

import pytest
from export_fakes import FakeLibrary
from hypothesis import given, settings
from hypothesis import strategies as st

from kuri_customizer import paths
from kuri_customizer.export.bundle import export_bundle
from kuri_customizer.export.userdata import default_export_path, delete_user
from kuri_customizer.learning.features.models import user_scope
from kuri_customizer.store import Store

CHOICE = {"idle": {"kinetic": "kinetic:4", "visual": "visual:3"}}


def _home_with(tmp_path: Path, names: list[str]) -> Path:
    root = tmp_path / "home"
    with Store.open(root) as store:
        for name in names:
            for signal, per in CHOICE.items():
                for modality, ref in per.items():
                    store.finalize(name, signal, modality, ref)
    return root


def _export_each(root: Path, names: list[str]) -> dict[str, Path]:
    lib = FakeLibrary()
    return {
        n: export_bundle(root, n, default_export_path(root, n, zip=True), zip=True, library=lib)
        for n in names
    }


def _fake_model(root: Path, user: str) -> Path:
    """A personal-model folder as learning.features.models lays it out (one version + current.json)."""
    folder = root / "models" / "features" / f"{user_scope(user)}.kinetic.all.clea.d8"
    folder.mkdir(parents=True)
    (folder / "v0001.pt").write_bytes(b"weights of " + user.encode())
    (folder / "current.json").write_text('{"version": 1}')
    cache = root / "cache" / "learning"
    cache.mkdir(parents=True, exist_ok=True)
    (cache / f"emb-{user_scope(user)}.kinetic.all.clea.d8@1-lib.npz").write_bytes(b"x")
    return folder


def test_delete_bob_keeps_bob_smiths_export(tmp_path: Path) -> None:
    names = ["bob", "bob-smith"]
    root = _home_with(tmp_path, names)
    exported = _export_each(root, names)
    rows, removed = delete_user(root, "bob")
    assert removed == [exported["bob"]]
    assert not exported["bob"].exists()
    assert exported["bob-smith"].is_file()
    with Store.open(root) as store:
        assert [u.name for u in store.list_users()] == ["bob-smith"]


@pytest.mark.parametrize("victim", ["a/b", "a_b", "a.b"])
def test_delete_one_of_colliding_names_keeps_the_others(tmp_path: Path, victim: str) -> None:
    names = ["a/b", "a_b", "a.b", "A_B"]
    root = _home_with(tmp_path, names)
    exported = _export_each(root, names)
    assert len({p.name for p in exported.values()}) == len(names)  # no shared export names
    models = {n: _fake_model(root, n) for n in names}
    assert len(set(models.values())) == len(names)  # no shared model folders
    _, removed = delete_user(root, victim)
    assert not exported[victim].exists() and not models[victim].exists()
    for other in set(names) - {victim}:
        assert exported[other].is_file(), other
        assert (models[other] / "v0001.pt").read_bytes() == b"weights of " + other.encode()
    cache = sorted(p.name for p in (root / "cache" / "learning").iterdir())
    assert cache == sorted(
        f"emb-{user_scope(n)}.kinetic.all.clea.d8@1-lib.npz" for n in set(names) - {victim}
    )
    assert exported[victim] in removed and models[victim] in removed


def test_export_outside_data_dir_is_not_recorded_or_deleted(tmp_path: Path) -> None:
    root = _home_with(tmp_path, ["carol"])
    outside = export_bundle(root, "carol", tmp_path / "mine", library=FakeLibrary())
    _, removed = delete_user(root, "carol")
    assert removed == [] and (outside / "signals.json").is_file()


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.text(min_size=1, max_size=64), st.text(min_size=1, max_size=64))
def test_user_file_key_is_injective_and_file_safe(a: str, b: str) -> None:
    ka, kb = paths.user_file_key(a), paths.user_file_key(b)
    assert (ka == kb) == (a == b)
    assert (ka.lower() == kb.lower()) == (a == b)  # also on case-insensitive file systems
    assert len(ka) <= paths.MAX_USER_KEY
    assert all(c.isascii() and (c.isalnum() or c in "-_+") for c in ka)


def test_user_file_key_examples() -> None:
    assert paths.user_file_key("alice") == "alice"  # simple names keep their old file names
    assert paths.user_file_key("a/b") == "a_2fb"
    assert paths.user_file_key("a_b") == "a_5fb"
    assert paths.user_file_key("a.b") == "a_2eb"
    assert paths.user_file_key("x" * 64).startswith("x")
    assert paths.user_file_key("é" * 64).startswith("+")
