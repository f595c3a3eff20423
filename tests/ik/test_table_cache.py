"""The IK table's disk cache is verified at load, never trusted: a changed value anywhere
(finite, outside the solver's spot check), a changed builder or an older file without
hashes is rebuilt with a warning naming the file."""
from __future__ import annotations

import numpy as np
import pytest

from skatesim.ik import STALE_CHECK_POINTS, SkateBox, TableIK
from skatesim.ik import table_cache
from skatesim.robots.robosimian import robosimian


@pytest.fixture(scope="module")
def robot():
    return robosimian()


@pytest.fixture(scope="module")
def built(robot, tmp_path_factory):
    """A table built once into its own cache folder: (TableIK, the file's bytes)."""
    ik = TableIK(robot, cache_dir=tmp_path_factory.mktemp("ik_cache"))
    assert not ik.loaded_from_disk
    return ik, ik.path.read_bytes()


def _spot_checked(ik: TableIK) -> set[tuple[int, int]]:
    """(skate, flat lattice index) pairs the load-time solver spot check re-solves."""
    S = ik.kin.n_skates
    idx = np.random.default_rng(0).integers(ik.box.size, size=(STALE_CHECK_POINTS, S))
    return {(s, int(idx[p, s])) for p in range(STALE_CHECK_POINTS) for s in range(S)}


def _rewrite(path, **members) -> None:
    """Write ``path`` as a valid .npz again with some members replaced (hashes kept as they were)."""
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    arrays.update(members)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _positions(ik: TableIK) -> list[tuple[int, int, int]]:
    """(skate, flat lattice index, joint) positions to change: the lattice centre (the probe's
    case), the corners, and a seeded sample, none of them spot-checked by the solver."""
    size, J, S = ik.box.size, ik.kin.n_joints, ik.kin.n_skates
    centre = int(np.ravel_multi_index(tuple(-ik.box.k_lo), ik.box.shape))
    rng = np.random.default_rng(7)
    picks = [(0, centre, 0), (1, centre, 3), (S - 1, 0, 0), (0, size - 1, J - 1)]
    picks += [(int(rng.integers(S)), int(rng.integers(size)), int(rng.integers(J))) for _ in range(4)]
    checked = _spot_checked(ik)
    return [p for p in picks if (p[0], p[1]) not in checked]


def test_the_probes_case_is_outside_the_spot_check(built):
    ik, _ = built
    centre = int(np.ravel_multi_index(tuple(-ik.box.k_lo), ik.box.shape))
    assert (0, centre) not in _spot_checked(ik)  # so only the content hash can catch it
    assert len(_positions(ik)) >= 6


def test_a_changed_finite_value_anywhere_is_detected_and_rebuilt(built, tmp_path, caplog):
    ik, data = built
    S, J = ik.kin.n_skates, ik.kin.n_joints
    for s, flat, j in _positions(ik):
        path = tmp_path / ik.path.name
        path.write_bytes(data)
        q = np.array(ik.table).reshape(S, -1, J)
        q[s, flat, j] += 0.3  # rad: finite, within joint ranges' order of magnitude
        _rewrite(path, q=q.reshape(ik.table.shape))
        caplog.clear()
        with caplog.at_level("WARNING", logger="skatesim.ik"):
            again = TableIK(ik.robot, cache_dir=tmp_path)
        where = f"skate {s}, lattice point {flat}, joint {j}"
        assert not again.loaded_from_disk, where
        assert str(path) in caplog.text and "differ from the sha256" in caplog.text, where
        assert np.array_equal(again.table, ik.table), where
        assert TableIK(ik.robot, cache_dir=tmp_path).loaded_from_disk, where  # the rebuilt file is served


def test_a_flipped_byte_in_the_stored_values_is_detected(built, tmp_path, caplog):
    ik, data = built
    start = data.find(np.ascontiguousarray(ik.table).tobytes()[:64])
    assert start > 0
    n = ik.table.nbytes
    for offset in (0, 7, n // 3, n // 2 + 5, n - 1):
        path = tmp_path / ik.path.name
        flipped = bytearray(data)
        flipped[start + offset] ^= 0x10
        path.write_bytes(bytes(flipped))
        caplog.clear()
        with caplog.at_level("WARNING", logger="skatesim.ik"):
            again = TableIK(ik.robot, cache_dir=tmp_path)
        assert not again.loaded_from_disk and str(path) in caplog.text, offset
        assert np.array_equal(again.table, ik.table), offset


def test_a_changed_builder_is_detected_and_rebuilt(built, tmp_path, caplog, monkeypatch):
    ik, data = built
    path = tmp_path / ik.path.name
    path.write_bytes(data)
    assert TableIK(ik.robot, cache_dir=tmp_path).loaded_from_disk
    # as if the IK code (chain, solver, lattice, arrays) had been edited since the file was written
    monkeypatch.setattr(table_cache, "builder_code_sha256", lambda: "0" * 64)
    with caplog.at_level("WARNING", logger="skatesim.ik"):
        again = TableIK(ik.robot, cache_dir=tmp_path)
    assert not again.loaded_from_disk
    assert str(path) in caplog.text and "built by other IK code or settings" in caplog.text
    assert np.array_equal(again.table, ik.table)
    assert TableIK(ik.robot, cache_dir=tmp_path).loaded_from_disk  # rewritten by the new builder


def test_solver_settings_and_eps_are_part_of_what_built_a_table(robot, built):
    ik, _ = built
    keys = {ik.key}
    for kw in ({"damping": 0.2}, {"max_step": 0.2}, {"max_iters": 150}, {"tol": 1e-11}):
        keys.add(TableIK(robot, cache_dir=ik.cache_dir, **kw).key)
    keys.add(TableIK(robot, SkateBox(eps=(0.01, 0.02, 0.01, 0.05)), cache_dir=ik.cache_dir).key)
    assert len(keys) == 6


@pytest.mark.parametrize("dropped", ["builder", "content_sha256"])
def test_a_table_without_its_hashes_is_rebuilt(built, tmp_path, caplog, dropped):
    ik, data = built
    path = tmp_path / ik.path.name
    path.write_bytes(data)
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files if k != dropped}
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    with caplog.at_level("WARNING", logger="skatesim.ik"):
        again = TableIK(ik.robot, cache_dir=tmp_path)
    assert not again.loaded_from_disk and str(path) in caplog.text and "records no hash" in caplog.text


def test_an_unwritable_cache_warns_naming_the_file_and_still_serves_the_table(robot, built, tmp_path, caplog):
    ik, _ = built
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the cache folder should be")
    with caplog.at_level("WARNING", logger="skatesim.ik"):
        again = TableIK(robot, cache_dir=blocker)
    assert "could not be written" in caplog.text and str(again.path) in caplog.text
    assert np.array_equal(again.table, ik.table) and blocker.read_text().startswith("a file")
