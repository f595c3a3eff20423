"""Terrain sets are verified when loaded, not trusted: every file's sha256, shape, amplitude
and friction are checked against the index, and the first mismatch is named (file, field,
recorded, found); bad files, empty or hashless indexes and bad amplitudes are one-line errors."""
import json
import math
import shutil

import numpy as np
import pytest

from skatesim.description import DescriptionError
from skatesim.terrain import (generate_terrain_set, load_terrain, load_terrain_set, sinusoid_height,
                              sinusoid_heightfield, terrain_of_amplitude)
from skatesim.cli.terrain import main as terrain_main

COUNT = 3


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A small set (coarse grid, so copies are cheap): its index path."""
    return generate_terrain_set(tmp_path_factory.mktemp("set") / "s", COUNT, 11, amplitude=(0.05, 0.2),
                                spacing=0.5)


@pytest.fixture
def copy(made, tmp_path):
    """A fresh copy of the set to tamper with: its index path."""
    shutil.copytree(made.parent, tmp_path / "s")
    return tmp_path / "s" / "index.json"


def _arrays(path) -> dict:
    with np.load(path) as z:
        return {k: np.array(z[k]) for k in z.files}


def _write(path, arrays: dict) -> None:
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def test_the_index_records_each_files_hash_shape_amplitude_and_friction(made):
    index = json.loads(made.read_text())
    assert index["version"] == 2
    for e, t in zip(index["terrains"], load_terrain_set(made)):
        assert len(e["sha256"]) == 64 and e["shape"] == list(t.heights.shape)
        assert e["amplitude"] == t.amplitude and e["friction"] == t.friction


def test_a_changed_finite_height_in_any_file_at_any_position_is_named(made, tmp_path):
    shape = load_terrain(made.parent / "terrain_000.npz").heights.shape
    positions = [(0, 0), (shape[0] // 2, shape[1] // 2), (shape[0] - 1, shape[1] - 1), (1, shape[1] - 2)]
    for k in range(COUNT):
        for i, j in positions:
            folder = tmp_path / f"t{k}_{i}_{j}"
            shutil.copytree(made.parent, folder)
            npz = folder / f"terrain_{k:03d}.npz"
            arrays = _arrays(npz)
            arrays["heights"][i, j] += 0.01  # finite, within the terrain's range: only the hash sees it
            _write(npz, arrays)
            with pytest.raises(DescriptionError) as e:
                load_terrain_set(folder / "index.json")
            msg = str(e.value)
            assert f"'{npz}' field 'sha256'" in msg and "\n" not in msg and "regenerate" in msg, (k, i, j)


def test_a_flipped_byte_anywhere_in_a_file_is_refused_naming_it(copy):
    npz = copy.parent / "terrain_001.npz"
    data = npz.read_bytes()
    for offset in np.linspace(0, len(data) - 1, 9).astype(int):
        bad = bytearray(data)
        bad[offset] ^= 0x04
        npz.write_bytes(bytes(bad))
        with pytest.raises(DescriptionError, match="terrain_001.npz") as e:
            load_terrain_set(copy)
        assert "\n" not in str(e.value), offset
    npz.write_bytes(data)
    assert len(load_terrain_set(copy)) == COUNT


def test_a_file_without_heights_is_refused_not_flat_ground(copy):
    npz = copy.parent / "terrain_000.npz"
    arrays = _arrays(npz)
    del arrays["heights"]
    _write(npz, arrays)
    for load in (load_terrain, lambda p: load_terrain_set(copy)):
        with pytest.raises(DescriptionError, match=r"terrain_000\.npz.*no 'heights' array.*kind 'sinusoid'"):
            load(npz)


def test_a_10_by_10_heights_is_refused_by_its_own_metadata_and_by_the_index(copy):
    npz = copy.parent / "terrain_000.npz"
    arrays = _arrays(npz)
    arrays["heights"] = np.zeros((10, 10))
    _write(npz, arrays)
    with pytest.raises(DescriptionError, match=r"terrain_000\.npz.*'heights' has shape \[10, 10\]"):
        load_terrain(npz)
    meta = json.loads(str(arrays["metadata"]))
    recorded = meta["shape"]
    meta["shape"] = [10, 10]  # a consistent file: only the index knows it is not the set's
    arrays["metadata"] = np.array(json.dumps(meta))
    _write(npz, arrays)
    assert load_terrain(npz).heights.shape == (10, 10)
    with pytest.raises(DescriptionError) as e:
        load_terrain_set(copy)
    assert f"'{npz}' field 'shape' = [10, 10], but index.json records {recorded!r}" in str(e.value)


def test_a_file_swapped_under_anothers_name_is_named(copy):
    index = json.loads(copy.read_text())
    shutil.copyfile(copy.parent / "terrain_001.npz", copy.parent / "terrain_000.npz")
    with pytest.raises(DescriptionError) as e:
        load_terrain_set(copy)
    want, got = index["terrains"][0]["amplitude"], index["terrains"][1]["amplitude"]
    assert f"terrain_000.npz' field 'amplitude' = {got!r}, but index.json records {want!r}" in str(e.value)


def test_an_edited_index_friction_is_named(copy):
    index = json.loads(copy.read_text())
    found = index["terrains"][2]["friction"]
    index["terrains"][2]["friction"] = 0.99
    copy.write_text(json.dumps(index))
    with pytest.raises(DescriptionError, match=rf"terrain_002\.npz' field 'friction' = {found!r}, but index\.json "
                                               r"records 0\.99"):
        load_terrain_set(copy)


def test_an_empty_set_is_refused_in_one_line(copy, capsys):
    index = json.loads(copy.read_text())
    index["terrains"] = []
    copy.write_text(json.dumps(index))
    with pytest.raises(DescriptionError, match="'terrains' is empty") as e:
        load_terrain_set(copy)
    assert "\n" not in str(e.value)
    with pytest.raises(SystemExit) as ex:
        terrain_main(["show", str(copy)])
    assert ex.value.code == 2 and "'terrains' is empty" in capsys.readouterr().err


def test_a_set_written_without_hashes_is_refused_with_the_command_that_regenerates_it(copy, capsys):
    terrains = load_terrain_set(copy)
    index = json.loads(copy.read_text())
    index["version"] = 1
    for e in index["terrains"]:
        del e["sha256"]
    copy.write_text(json.dumps(index))
    with pytest.raises(DescriptionError, match="records no sha256 of 'terrain_000.npz'.*regenerate it") as e:
        load_terrain_set(copy)
    command = str(e.value).split("regenerate it: ")[1].split()
    assert command[:3] == ["skatesim", "terrain", "generate"] and command[-1] == str(copy.parent)
    assert terrain_main(command[2:] + ["--quiet"]) == 0
    capsys.readouterr()
    again = load_terrain_set(copy)
    assert all(np.array_equal(a.heights, b.heights) and a.friction == b.friction for a, b in zip(terrains, again))


def test_show_and_mesh_refuse_a_tampered_set(copy, capsys):
    shutil.copyfile(copy.parent / "terrain_002.npz", copy.parent / "terrain_001.npz")
    for argv in (["show", str(copy), "--index", "1"], ["mesh", str(copy), "--quiet"]):
        with pytest.raises(SystemExit) as ex:
            terrain_main(argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert ex.value.code == 2 and "terrain_001.npz' field 'amplitude'" in err[-1], argv
    assert not list(copy.parent.glob("*.stl"))


BAD_AMPLITUDES = [math.nan, math.inf, -math.inf, -1.0, -1e-9]


@pytest.mark.parametrize("amplitude", BAD_AMPLITUDES)
def test_non_finite_or_negative_amplitudes_are_refused_everywhere(amplitude, tmp_path, capsys):
    with pytest.raises(DescriptionError, match="amplitude"):
        sinusoid_heightfield(amplitude, seed=0)
    with pytest.raises(DescriptionError, match="amplitude"):
        sinusoid_height(0.0, 0.0, amplitude)
    with pytest.raises(DescriptionError, match="terrain_of_amplitude: argument 'amplitude'"):
        terrain_of_amplitude(amplitude)
    for pair in (amplitude, (amplitude, 0.2), (0.0, amplitude)):
        with pytest.raises(DescriptionError, match="amplitude"):
            generate_terrain_set(tmp_path / "g", 1, 0, amplitude=pair, spacing=0.5)
    for text in (f"{amplitude}", f"{amplitude}:0.2", f"0:{amplitude}"):
        with pytest.raises(SystemExit) as ex:
            terrain_main(["generate", "--count", "1", f"--amplitude={text}", "--out", str(tmp_path / "c")])
        err = capsys.readouterr().err.strip().splitlines()
        assert ex.value.code == 2 and "amplitude" in err[-1], text
    assert not (tmp_path / "g").exists() and not (tmp_path / "c").exists()


def test_an_amplitude_of_0_is_flat_ground_and_a_positive_one_the_seeded_sinusoid():
    assert terrain_of_amplitude(0.0).is_flat and terrain_of_amplitude(0, friction=0.7).friction == 0.7
    t = terrain_of_amplitude(0.1)
    assert np.array_equal(t.heights, sinusoid_heightfield(0.1, seed=0).heights) and t.amplitude == 0.1


@pytest.mark.parametrize("text", ["nan", "-1", "-inf"])
def test_export_mjcf_refuses_a_bad_terrain_amplitude_writing_nothing(text, tmp_path, capsys):
    from skatesim.cli import main

    out = tmp_path / "mjcf"
    try:
        rc = main(["export", "--mjcf", str(out), "--system", "fs-cs", f"--terrain={text}"])
    except SystemExit as e:  # argparse-level refusals exit too
        rc = e.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "argument 'amplitude'" in err[0], err
    assert not out.exists()
