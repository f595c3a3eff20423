"""Terrain: the sinusoid formula, its grid, terrain sets on disk, the CLI, and
the heights MuJoCo actually sees (real rays, no mocks)."""
import json
import math

import numpy as np
import pytest
import trimesh

from skatesim.backends.mujoco_batch import MujocoBatch
from skatesim.description import DescriptionError, Scene, Terrain
from skatesim.robots import load_robot
from skatesim.terrain import (analytic_height, flat_terrain, generate_terrain_set, grid_coordinates,
                              interpolate_height, interpolation_bound, load_terrain, load_terrain_set,
                              save_terrain, sinusoid_height, sinusoid_heightfield, terrain_mesh)
from skatesim.cli.terrain import main as terrain_main

RAY_TOL = 2e-3  # m, on top of the interpolation bound: float32 storage and ray precision


def mujoco_batch(terrain: Terrain, num_envs: int) -> MujocoBatch:
    """The simple robot standing at the origin on ``terrain``, in a real MuJoCo batch."""
    return MujocoBatch(Scene(load_robot("simple"), terrain=terrain), num_envs)


# -- the formula and its grid ------------------------------------------------

def test_same_seed_same_heights_and_different_seeds_differ():
    a, b = sinusoid_heightfield(0.1, seed=5), sinusoid_heightfield(0.1, seed=5)
    assert np.array_equal(a.heights, b.heights) and a.phase == b.phase
    c = sinusoid_heightfield(0.1, seed=6)
    assert a.heights.shape == c.heights.shape
    assert np.abs(a.heights - c.heights).max() > 0.01
    assert sinusoid_heightfield(0.1, seed=None).phase == (0.0, 0.0)


def test_grid_samples_the_formula_and_covers_the_task_region():
    t = sinusoid_heightfield(0.1, seed=3)
    assert t.kind == "sinusoid" and t.amplitude == 0.1 and t.seed == 3
    assert t.x_range[0] <= -4 and t.x_range[1] >= 10 and t.y_range[0] <= -6 and t.y_range[1] >= 6
    assert np.allclose(t.spacing, (0.1, 0.1))
    xs, ys = grid_coordinates(t)
    gx, gy = np.meshgrid(xs, ys)  # heights[i, j] at (xs[j], ys[i])
    expected = sinusoid_height(gx, gy, 0.1, 2 * math.pi, t.phase)
    assert np.abs(t.heights - expected).max() < 1e-12
    assert np.abs(t.heights).max() <= 0.1 + 1e-12
    # the documented formula itself, written out at one grid point
    i, j = 17, 93
    px, py = t.phase
    h = 0.05 * (math.sin(xs[j] + px) + math.sin(ys[i] + py))
    assert t.heights[i, j] == pytest.approx(h, abs=1e-12)


def test_shift_moves_the_terrain_by_plus_shift():
    x, y = np.array([1.3, -2.0]), np.array([0.4, 3.1])
    moved = sinusoid_height(x + 0.7, y - 0.4, 0.1, 5.0, (0.2, 1.0), shift=(0.7, -0.4))
    assert np.allclose(moved, sinusoid_height(x, y, 0.1, 5.0, (0.2, 1.0)))


def test_interpolation_bound_is_an_upper_bound():
    for spacing, period in ((0.1, 2 * math.pi), (0.5, 3.0)):
        t = sinusoid_heightfield(0.2, period=period, seed=11, spacing=spacing)
        bound = interpolation_bound(t)
        assert bound == pytest.approx(0.1 * (2 * math.pi / period) ** 2 * 2 * spacing ** 2 / 8)
        pts = np.random.default_rng(0).uniform((-3, -5), (9, 5), size=(20000, 2))
        err = np.abs(interpolate_height(t, *pts.T) - analytic_height(t, *pts.T))
        assert err.max() <= bound, (err.max(), bound)
        assert err.max() > 0.3 * bound  # and not a uselessly loose one
    assert interpolation_bound(flat_terrain()) == 0.0


@pytest.mark.parametrize("kwargs, name", [
    (dict(amplitude=-0.1), "amplitude"),
    (dict(amplitude=0.1, period=0.0), "period"),
    (dict(amplitude=0.1, period=-1.0), "period"),
    (dict(amplitude=0.1, spacing=0.0), "spacing"),
    (dict(amplitude=float("nan")), "amplitude"),
    (dict(amplitude=0.1, period=float("inf")), "period"),
    (dict(amplitude=0.1, seed=-3), "seed"),
])
def test_bad_heightfield_arguments_raise_naming_the_argument(kwargs, name):
    with pytest.raises(DescriptionError, match=f"'{name}'"):
        sinusoid_heightfield(**kwargs)


def test_mesh_is_the_triangulated_grid():
    t = sinusoid_heightfield(0.1, seed=2, spacing=0.5)
    mesh = terrain_mesh(t)
    nrow, ncol = t.heights.shape
    assert len(mesh.vertices) == nrow * ncol and len(mesh.faces) == 2 * (nrow - 1) * (ncol - 1)
    assert np.allclose(np.sort(mesh.vertices[:, 2]), np.sort(t.heights.ravel()))
    assert (mesh.face_normals[:, 2] > 0).all()  # a surface seen from above
    # each triangle is flat where the interpolation says (same diagonal)
    c = mesh.triangles_center
    assert np.allclose(interpolate_height(t, c[:, 0], c[:, 1]), c[:, 2], atol=1e-12)


def test_save_load_round_trip(tmp_path):
    for t in (sinusoid_heightfield(0.07, seed=9, friction=0.6), flat_terrain(0.8)):
        back = load_terrain(save_terrain(t, tmp_path / "t.npz"))
        assert back.kind == t.kind and back.friction == t.friction and back.phase == t.phase
        assert back.seed == t.seed and back.x_range == t.x_range and back.amplitude == t.amplitude
        assert (back.heights is None) == (t.heights is None)
        if t.heights is not None:
            assert np.array_equal(back.heights, t.heights)


# -- terrain sets and the CLI ------------------------------------------------

def test_cli_generate_and_load_round_trip(tmp_path, capsys):
    out = tmp_path / "set"
    argv = ["terrain", "generate", "--count", "3", "--seed", "42", "--amplitude", "0.05:0.15",
            "--period", "6.2832", "--friction", "0.5:1.0", "--out", str(out)]
    assert terrain_main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    index_path = out / "index.json"
    assert lines[0] == str(index_path) and len(lines) == 4
    index = json.loads(index_path.read_text())
    assert len(index["terrains"]) == 3 and index["arguments"]["seed"] == 42
    for e in index["terrains"]:
        assert (out / e["file"]).stat().st_size > 0 and "mesh" not in e
        for key in ("amplitude", "period", "phase", "seed", "friction", "x_range", "y_range", "spacing"):
            assert key in e, key
        assert 0.05 <= e["amplitude"] <= 0.15 and 0.5 <= e["friction"] <= 1.0
    terrains = load_terrain_set(index_path)
    assert len(terrains) == 3
    for e, t in zip(index["terrains"], terrains):
        # the metadata alone regenerates the heights
        again = sinusoid_heightfield(e["amplitude"], e["period"], seed=e["seed"], friction=e["friction"])
        assert np.array_equal(t.heights, again.heights) and t.friction == e["friction"]
    assert len({t.seed for t in terrains}) == 3
    # same seed -> identical set; terrain k does not depend on count
    again = load_terrain_set(generate_terrain_set(tmp_path / "again", 2, 42, (0.05, 0.15), 6.2832))
    for a, b in zip(again, terrains):
        assert np.array_equal(a.heights, b.heights) and a.friction == b.friction
    other = load_terrain_set(generate_terrain_set(tmp_path / "other", 1, 43, (0.05, 0.15), 6.2832))
    assert not np.array_equal(other[0].heights, terrains[0].heights)
    assert not list(out.glob("*.tmp"))  # atomic writes leave no temporaries


def test_cli_show_writes_png(tmp_path, capsys):
    index = generate_terrain_set(tmp_path, 2, 1, amplitude=(0.1, 0.2), spacing=0.25)
    png = tmp_path / "view.png"
    assert terrain_main(["terrain", "show", str(index), "--index", "1", "--out", str(png)]) == 0
    assert capsys.readouterr().out.strip() == str(png)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert terrain_main(["show", str(tmp_path / "terrain_000.npz")]) == 0  # default output next to it
    assert (tmp_path / "terrain_000.png").stat().st_size > 10_000


@pytest.mark.parametrize("args, name", [
    (["--amplitude", "0.2:0.1"], "--amplitude"),
    (["--amplitude", "0.1:x"], "--amplitude"),
    (["--amplitude", "0.1:0.2:0.3"], "--amplitude"),
    (["--amplitude=-0.1:0.2"], "amplitude"),
    (["--period", "0"], "--period"),
    (["--period", "-2"], "--period"),
    (["--friction", "1.0:0.5"], "--friction"),
    (["--count", "0"], "--count"),
])
def test_cli_bad_arguments_exit_2_naming_the_argument(tmp_path, capsys, args, name):
    argv = ["terrain", "generate", "--count", "2", "--seed", "0", "--out", str(tmp_path / "s"), *args]
    with pytest.raises(SystemExit) as exc:
        terrain_main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    message = err.strip().splitlines()[-1]
    assert "error:" in message and name in message, message
    assert not (tmp_path / "s" / "index.json").exists()


@pytest.mark.parametrize("kwargs, name", [
    (dict(amplitude=(0.2, 0.1)), "amplitude"),
    (dict(amplitude=(-0.1, 0.1)), "amplitude"),
    (dict(period=0.0), "period"),
    (dict(friction=(1.0, 0.5)), "friction"),
    (dict(count=0), "count"),
])
def test_generate_terrain_set_rejects_bad_arguments(tmp_path, kwargs, name):
    args = dict(out_dir=tmp_path, count=2, seed=0) | kwargs
    with pytest.raises(ValueError, match=f"'{name}'"):
        generate_terrain_set(**args)


# -- what MuJoCo sees ----------------------------------------------------------

def test_mujoco_rays_match_the_formula_with_shift_and_scale(sinusoid, probe_xy):
    terrain = sinusoid(0.1)
    sim = mujoco_batch(terrain, 2)
    pts = probe_xy(200, seed=0)
    x, y = pts.T
    tol = RAY_TOL + interpolation_bound(terrain)
    got = sim.ray_heights(0, pts)
    assert not np.isnan(got).any(), "a ray outside the robot's footprint missed the terrain"
    err = np.abs(got - analytic_height(terrain, x, y)).max()
    assert err <= tol, f"env 0: max |ray - formula| = {err:.2e} m > 2 mm + interpolation bound = {tol:.2e} m"

    shift, scale = (0.7, -0.4), 1.8
    sim.set_terrain_params([1], shift=shift, amplitude_scale=scale)
    tol1 = RAY_TOL + interpolation_bound(terrain, scale)
    expected1 = sinusoid_height(x, y, 0.18, terrain.period, terrain.phase, shift=shift)
    got1 = sim.ray_heights(1, pts)
    err1 = np.abs(got1 - expected1).max()
    assert err1 <= tol1, f"env 1 (shift {shift}, A 0.18): max error {err1:.2e} m > bound {tol1:.2e} m"
    # the shifted, scaled terrain really is different there, and env 0 did not move
    assert np.abs(expected1 - analytic_height(terrain, x, y)).max() > 0.05
    err0 = np.abs(sim.ray_heights(0, pts) - analytic_height(terrain, x, y)).max()
    assert err0 <= tol, f"env 0 changed after env 1's terrain was shifted: {err0:.2e} m"


def test_mujoco_grid_orientation_on_an_asymmetric_terrain(probe_xy):
    """A coarse ramp with a cross term: a transposed grid, an x or y flip, or
    the other cell diagonal would each be off by centimetres or more."""
    xs, ys = np.linspace(-4, 10, 15), np.linspace(-6, 6, 7)  # 15 columns, 7 rows: not square
    gx, gy = np.meshgrid(xs, ys)
    terrain = Terrain(heights=0.3 + 0.05 * gx + 0.02 * gy + 0.01 * gx * gy,
                      x_range=(-4, 10), y_range=(-6, 6), kind="ramp")
    sim = mujoco_batch(terrain, 1)
    pts = probe_xy(200, seed=1)
    got = sim.ray_heights(0, pts)
    assert not np.isnan(got).any(), "a ray outside the robot's footprint missed the terrain"
    expected = interpolate_height(terrain, *pts.T)
    err = np.abs(got - expected).max()
    assert err <= 1e-5, f"max |ray - triangulated grid| = {err:.2e} m (orientation or diagonal wrong)"
    # grid points themselves, at distinct x and y (exact vertex heights)
    corner = np.array([[9.0, -4.0], [-3.0, 4.0], [8.0, 2.0]])
    vertex = 0.3 + 0.05 * corner[:, 0] + 0.02 * corner[:, 1] + 0.01 * corner[:, 0] * corner[:, 1]
    assert np.allclose(sim.ray_heights(0, corner), vertex, atol=1e-5)


def _tree_bytes(folder) -> int:
    return sum(f.stat().st_size for f in folder.iterdir() if f.is_file())


def test_hundred_terrain_set_is_heights_only_and_small(tmp_path, capsys):
    out = tmp_path / "eval100"
    assert terrain_main(["generate", "--count", "100", "--seed", "1", "--amplitude", "0:0.2", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "100/100 terrains" in err and "ETA" in err  # progress on stderr
    assert sorted({f.suffix for f in out.iterdir()}) == [".json", ".npz"]  # no meshes by default
    assert _tree_bytes(out) < 15e6, _tree_bytes(out)
    assert len(load_terrain_set(out / "index.json")) == 100


def test_meshes_on_request_and_sets_written_with_meshes_still_load(tmp_path, capsys):
    # the layout sets had before meshes became optional: a mesh per terrain, named in the index
    old = generate_terrain_set(tmp_path / "old", 3, 5, amplitude=(0.1, 0.2), spacing=0.25, mesh_format="obj")
    index = json.loads(old.read_text())
    assert all((old.parent / e["mesh"]).suffix == ".obj" for e in index["terrains"])
    terrains = load_terrain_set(old)
    again = load_terrain_set(generate_terrain_set(tmp_path / "new", 3, 5, amplitude=(0.1, 0.2), spacing=0.25))
    for a, b in zip(terrains, again):
        assert np.array_equal(a.heights, b.heights) and a.friction == b.friction
    # meshes added later to a heights-only set
    new_index = tmp_path / "new" / "index.json"
    assert terrain_main(["mesh", str(new_index), "--format", "stl", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    for e, t in zip(json.loads(new_index.read_text())["terrains"], again):
        mesh = trimesh.load(tmp_path / "new" / e["mesh"])
        assert len(mesh.vertices) == t.heights.size
