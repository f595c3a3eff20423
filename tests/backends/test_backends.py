"""The contract every backend keeps (backends/base.py), one parametrized check per
invariant over all engines in BACKENDS: ids, shapes and values are checked the same
way, and the terrain moves per environment wherever it was compiled."""
from __future__ import annotations

import numpy as np
import pytest

from skatesim.backends.base import SimulationError
from skatesim.backends.engines import make_backend
from skatesim.description import Scene, Terrain
from skatesim.robots import load_robot
from skatesim.terrain import interpolate_height

NUM_ENVS = 3


@pytest.fixture
def simple_batch(backend_name):
    with make_backend(backend_name, Scene(load_robot("simple")), NUM_ENVS) as b:
        yield b


@pytest.mark.parametrize("bad", [-1, NUM_ENVS, 1.0, [0, 1]], ids=["negative", "past_end", "float", "two"])
def test_probes_refuse_a_bad_env_id(simple_batch, bad):
    b = simple_batch
    with pytest.raises(SimulationError, match="env id"):
        b.ray_heights(bad, [[2.0, 0.0]])
    with pytest.raises(SimulationError, match="env id"):
        b.site_poses(bad, b.scene.robot.skate_sites)
    if b.name == "mujoco":
        with pytest.raises(SimulationError, match="env id"):
            b.data_for(bad)


@pytest.mark.parametrize("bad", [[NUM_ENVS], [-1], np.ones(NUM_ENVS + 1, dtype=bool), [0.5]],
                         ids=["past_end", "negative", "mask_shape", "float"])
def test_batch_calls_refuse_bad_env_ids(simple_batch, bad):
    with pytest.raises(SimulationError, match="env"):
        simple_batch.reset(env_ids=bad)
    with pytest.raises(SimulationError, match="env"):
        simple_batch.set_terrain_params(env_ids=bad, friction=0.5)


def test_bad_targets_terrain_values_and_sites_are_refused(simple_batch):
    b = simple_batch
    n_act = b.num_actuators
    for shape in ((NUM_ENVS + 1, n_act), (NUM_ENVS, n_act + 1), (n_act,)):
        with pytest.raises(SimulationError, match="targets must have shape"):
            b.step(np.zeros(shape))
    nan = b.references.copy()
    nan[0, 0] = np.nan
    with pytest.raises(SimulationError, match="NaN"):
        b.step(nan)
    with pytest.raises(SimulationError, match="references must have shape"):
        b.step_references(np.zeros((NUM_ENVS, 1, n_act)))
    with pytest.raises(SimulationError, match="friction"):
        b.set_terrain_params(friction=-1.0)
    with pytest.raises(SimulationError, match="NaN"):
        b.reset(joint_pos=np.full(len(b.joint_names), np.nan))
    with pytest.raises(SimulationError, match="no site 'no_such_site'"):
        b.site_poses(0, ["no_such_site"])


def test_unknown_backend_and_foreign_options_are_refused():
    scene = Scene(load_robot("simple"))
    with pytest.raises(SimulationError, match="unknown backend"):
        make_backend("bullet3", scene, 1)
    # MuJoCo's thread count means nothing to PyBullet: refused, not ignored
    with pytest.raises(TypeError, match="num_threads"):
        make_backend("pybullet", scene, 1, num_threads=2)


def test_step_hook_counts_physics_time_and_keeps_the_references(simple_batch):
    b = simple_batch
    target = b.references + 0.01
    before = b.physics_seconds
    b.step(target)
    refs = b.last_references
    assert refs.shape == (NUM_ENVS, b.scene.decimation, b.num_actuators)
    assert np.array_equal(refs[:, -1], b.references) and b.physics_seconds > before


def test_terrain_compiled_at_the_origin_still_shifts(backend_name):
    """A height field centred on the origin whose lowest sample is 0 compiles to a geom at
    (0, 0, 0); MuJoCo marks such a geom ``geom_sameframe`` and would ignore later
    ``geom_pos`` edits, so a shift must still move it (and only in its own env)."""
    x = np.linspace(-5.0, 5.0, 101)
    X, Y = np.meshgrid(x, x)
    h = 0.05 * (2 + np.sin(X + 0.3) + np.sin(Y + 1.1))
    h -= h.min()
    terrain = Terrain(heights=h, x_range=(-5.0, 5.0), y_range=(-5.0, 5.0), kind="probe")
    pts = np.array([[2.0, 2.5], [-3.0, 3.0], [3.5, -2.0], [-2.5, -3.5]])
    shift = (0.8, -0.6)
    with make_backend(backend_name, Scene(load_robot("simple"), terrain=terrain), 2) as b:
        b.set_terrain_params([1], shift=shift)
        h0 = interpolate_height(terrain, pts[:, 0], pts[:, 1])
        h1 = interpolate_height(terrain, pts[:, 0] - shift[0], pts[:, 1] - shift[1])
        assert np.abs(h1 - h0).min() > 0.005  # the shift changes every probed height (2.5x the tolerance)
        assert np.allclose(b.ray_heights(0, pts), h0, atol=2e-3)
        assert np.allclose(b.ray_heights(1, pts), h1, atol=2e-3)
