"""The tracking comparison on cases whose answer is known, in both CPU engines."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skatesim.analysis import (References, TrackedSystem, compare, format_table, gait_references, lag_seconds,
                               quantised, replay, step_references, tracking_report)
from skatesim.analysis.references import joint_rate_slewed, upsampled
from skatesim.ik import make_ik
from skatesim.robots import load_robot
from skatesim.robots.simple import SERVO_SLIDE, SimpleParams, simple

ENGINES = ("mujoco", "pybullet")


@pytest.mark.parametrize("backend", ENGINES)
def test_ss_against_itself_gives_zero_gap(backend):
    c = compare(gait_references(1.0), "ss", "ss", backend)
    assert np.all(c.gap_rms == 0.0)
    a, b = c.reports
    assert repr(a) == repr(b)  # repr: the lag of a fixed axis is NaN on both sides
    for f in ("achieved", "rates", "force", "base_pos", "wheel_load", "slip"):
        assert np.array_equal(getattr(c.traces[0], f), getattr(c.traces[1], f)), f
    # the servo itself lags the gait, so the figures are measured, not zero by construction
    assert a.skates[0].axes["y"].rms_error > 1e-4
    assert "| ss | fr | y |" in format_table(c)


def _crossings(backend: str, vmax: float, d: float = 0.1, start: float = 0.1) -> dict[float, float]:
    """Time from the step until the skates' mean y offset passes 10, 50 and 90 % of d."""
    slide_y = {**SERVO_SLIDE, "velocity_limit": vmax}
    robot = simple("simple", SimpleParams(slides=(SERVO_SLIDE, slide_y, SERVO_SLIDE)))
    refs = step_references("y", d, seconds=0.5, control_dt=0.002, start_s=start)
    tr = replay(TrackedSystem(robot), refs, backend, probe_loads=False)
    y = tr.achieved[:, :, 1].mean(axis=1)
    out = {}
    for frac in (0.1, 0.5, 0.9):
        k = int(np.argmax(y >= frac * d))
        # linear interpolation between the two samples around the crossing
        out[frac] = tr.t[k - 1] + (frac * d - y[k - 1]) / (y[k] - y[k - 1]) * (tr.t[k] - tr.t[k - 1]) - start
    return out


@pytest.mark.parametrize("backend", ENGINES)
def test_half_velocity_limit_shows_the_expected_slew(backend):
    # the reference slews at v, so the half-way point comes (d / 2) / v after the step, plus
    # the PD law's ramp-following lag kd / kp (the same for both): halving v adds d / 2 / v;
    # between 10 and 90 % the skate moves at the slew rate v
    d = 0.1
    full, half = _crossings(backend, 1.0, d), _crossings(backend, 0.5, d)
    lag = SERVO_SLIDE["kd"] / SERVO_SLIDE["kp"]
    assert full[0.5] == pytest.approx(d / 2 / 1.0 + lag, abs=0.006)
    assert half[0.5] == pytest.approx(d / 2 / 0.5 + lag, abs=0.006)
    assert half[0.5] - full[0.5] == pytest.approx(d / 2 / 0.5 - d / 2 / 1.0, abs=0.004)
    for v, c in ((1.0, full), (0.5, half)):
        assert 0.8 * d / (c[0.9] - c[0.1]) == pytest.approx(v, rel=0.1)


def test_lag_of_a_delayed_sine():
    t = np.arange(0, 10, 0.02)
    ref = np.sin(2 * np.pi * 0.5 * t)
    assert lag_seconds(ref, np.sin(2 * np.pi * 0.5 * (t - 0.13)), 0.02) == pytest.approx(0.13, abs=0.01)  # half a sample
    assert np.isnan(lag_seconds(np.zeros_like(t), ref, 0.02))


@pytest.mark.parametrize("backend", ENGINES)
def test_fs_cs_replay_reports_loads_equal_to_the_weight_and_no_slip_at_rest(backend):
    still = References("still", 0.02, np.zeros((40, 4, 4)))
    tr = replay("fs-cs", still, backend)
    assert np.max(np.abs(tr.slip[-1])) < 1e-2
    rep = tracking_report(tr)
    total = sum(s.mean_wheel_load for s in rep.skates)
    weight = sum(b.inertial.mass for b in load_robot("robosimian").bodies if b.inertial) * 9.81
    assert total == pytest.approx(weight, rel=0.02)


def test_references_sources_and_transforms():
    s = step_references("phi", 0.2, seconds=1.0, start_s=0.5, skates=("fr",))
    assert s.offsets.shape == (50, 4, 4)
    assert np.all(s.offsets[s.times > 0.5 + 1e-9, 0, 3] == 0.2) and np.all(s.offsets[s.times <= 0.5, 0, 3] == 0)
    assert np.all(s.offsets[:, 1:] == 0)
    q = quantised(gait_references(2.0), 0.01)
    assert np.allclose(q.offsets / 0.01, np.round(q.offsets / 0.01))
    u = upsampled(s, 5)
    assert u.control_dt == pytest.approx(0.004) and np.allclose(u.offsets[4::5], s.offsets)
    with pytest.raises(ValueError, match="axis"):
        step_references("w", 0.1)


def test_joint_rate_slew_keeps_every_joint_under_its_rate():
    robot = load_robot("robosimian")
    ik = make_ik(robot, "function")
    refs = step_references("y", 0.1, seconds=1.0)
    slewed = joint_rate_slewed(refs, ik, vmax=1.0)
    q = np.stack([ik.solve(ik.nominal[None] + o[None])[0] for o in slewed.offsets])
    assert np.max(np.abs(np.diff(q, axis=0))) <= 1.0 * refs.control_dt * 1.01
    assert slewed.offsets[-1, 0, 1] == pytest.approx(0.1)  # it gets there


def test_replay_refuses_an_ik_mode_that_does_not_fit():
    with pytest.raises(ValueError, match="ik_mode"):
        replay(TrackedSystem("robosimian"), gait_references(0.1), "mujoco")
    with pytest.raises(ValueError, match="ik_mode"):
        replay(TrackedSystem("simple", "function"), gait_references(0.1), "mujoco")
    with pytest.raises(ValueError, match="robot"):
        TrackedSystem("no-such-robot")
    assert dataclasses.is_dataclass(TrackedSystem.named("fs-cs"))


def test_plot_comparison_writes_a_png(tmp_path):
    from skatesim.analysis.figures import plot_comparison

    c = compare(gait_references(0.5), "ss", "ss", "mujoco")
    out = tmp_path / "cmp.png"
    plot_comparison(c, str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="skate"):
        plot_comparison(c, str(out), skate="xx")


def test_compare_systems_prints_json_and_refuses_bad_references(capsys):
    import argparse
    import json

    from skatesim.analysis.command import comparison
    from skatesim.cli.compare_systems import run

    def args(**kw):
        base = dict(a="ss", b="simple-derived", backend="mujoco", references="step-y", seconds=0.3, amplitude=0.02,
                    quantise=None, figure=None, json=True)
        return argparse.Namespace(**{**base, **kw})

    assert run(args()) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["system"] for r in out["reports"]] == ["ss", "simple-derived"]
    assert out["reports"][0]["skates"][0]["axes"]["x"]["lag_s"] is None  # NaN: x does not move
    with pytest.raises(ValueError, match="--references 'wobble'"):
        comparison(args(references="wobble"))
    with pytest.raises(ValueError, match="policy loader"):
        comparison(args(references="policy:straight_ss_mujoco_paper"))
