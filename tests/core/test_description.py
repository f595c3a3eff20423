"""Bad descriptions fail at construction with an error naming field and value."""
import numpy as np
import pytest

from skatesim.description import (Actuator, Body, DescriptionError, Geom, Inertial, Joint, Robot, Scene,
                                  Terrain)
from skatesim.robots import load_robot


def test_negative_mass_names_field():
    with pytest.raises(DescriptionError, match=r"'mass' = -1\.0"):
        Inertial(-1.0, (0, 0, 0), (1, 1, 1, 0, 0, 0))


def test_non_unit_axis_names_field():
    with pytest.raises(DescriptionError, match=r"Joint 'j'.*'axis'.*unit vector"):
        Joint("j", "hinge", (1.0, 1.0, 0.0))


def test_unknown_parent_body_names_it():
    root = Body("root", None, Inertial(1.0, (0, 0, 0), (1, 1, 1, 0, 0, 0)))
    child = Body("leg", "nonexistent", Inertial(1.0, (0, 0, 0), (1, 1, 1, 0, 0, 0)))
    with pytest.raises(DescriptionError, match=r"Body 'leg'.*'parent' = 'nonexistent'.*unknown parent"):
        Robot("r", (root, child), (), (), ())


def test_empty_terrain_grid():
    with pytest.raises(DescriptionError, match=r"'heights'.*empty terrain grid"):
        Terrain(heights=np.zeros((0, 0)))


def test_non_finite_height_names_cell():
    h = np.zeros((4, 5))
    h[2, 3] = np.nan
    with pytest.raises(DescriptionError, match=r"'heights\[2, 3\]' = nan"):
        Terrain(heights=h)


def test_other_bad_fields():
    with pytest.raises(DescriptionError, match="inertia"):
        Inertial(1.0, (0, 0, 0), (1, 1, 5, 0, 0, 0))  # violates the triangle inequality
    with pytest.raises(DescriptionError, match="kind"):
        Geom("torus", (1.0,))
    with pytest.raises(DescriptionError, match="range"):
        Joint("j", "hinge", (0, 0, 1), (1.0, -1.0))
    with pytest.raises(DescriptionError, match="kp"):
        Actuator("j", -5.0, 1.0, 1.0, 1.0)
    with pytest.raises(DescriptionError, match="dt"):
        Scene(load_robot("simple"), dt=0.0)
    with pytest.raises(DescriptionError, match="decimation"):
        Scene(load_robot("simple"), decimation=0)
    root = Body("root", None, Inertial(1.0, (0, 0, 0), (1, 1, 1, 0, 0, 0)))
    with pytest.raises(DescriptionError, match="names no joint"):
        Robot("r", (root,), (Actuator("missing", 1.0, 1.0, 1.0, 1.0),), (), ())


def test_both_robots_have_the_same_skate_sites_and_mass():
    simple, full = load_robot("simple"), load_robot("robosimian")
    assert simple.skate_sites == full.skate_sites
    assert abs(simple.total_mass - full.total_mass) < 1e-9
    assert len(full.actuators) == 28
    assert len(simple.actuators) == 16
