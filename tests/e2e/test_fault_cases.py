"""The fault probe's cases (issue 48) as tests, each one the case as a user meets it: bad
inputs to sweep, train and play; hostile run directories; exploding physics in a table.
Every case ends in a one-line error naming the problem, or in a correct result."""
import json
import math

import pytest
import torch
from skatesim.train.evaluation.checkpoint_curve import run_checkpoints
from skatesim.train.evaluation.evaluate import Episode, summarise
from skatesim.train.evaluation.results import Record
from skatesim.train.evaluation.sweep import (
    Cell,
    check_knobs,
    resolve_checkpoints,
    run_cells,
    sweep,
)
from skatesim.train.evaluation.sweep_table import (
    check_failures,
    sweep_markdown,
    write_sweep,
)
from skatesim.train.jobs.units import JobRunner
from skatesim.train.ppo.config import TrainConfig, apply_overrides
from skatesim.train.ppo.config_io import ConfigError, read_config
from skatesim.train.runs.checkpoints import (
    CheckpointError,
    checkpoint_path,
    load_checkpoint,
    load_resume_checkpoint,
)

from skatesim import pretrained

SHIPPED = "straight_ss_mujoco_paper"


@pytest.fixture(scope="module")
def shipped_dict():
    return load_checkpoint(pretrained.PREFIX + SHIPPED)


def make_run(root, shipped_dict, good=(1,), bad=(), latest=None):
    """A run directory with model_<it>.pt files: ``good`` ones hold the shipped policy, ``bad`` ones are truncated."""
    ck = root / "checkpoints"
    ck.mkdir(parents=True)
    for it in good:
        torch.save(shipped_dict, ck / f"model_{it}.pt")
    for it in bad:
        (ck / f"model_{it}.pt").write_bytes((ck / f"model_{good[0]}.pt").read_bytes()[:500])
    if latest is not None:
        (ck / "latest.json").write_text(json.dumps({"checkpoint": latest}))
    return root


# -- sweep: what eval accepts, resolved once, before anything starts -----------------------
@pytest.mark.parametrize("form", ["pretrained", "shipped-folder", "run-dir", "checkpoint-file"])
def test_sweep_takes_every_checkpoint_form_eval_takes(form, tmp_path, shipped_dict):
    run = make_run(tmp_path / "run", shipped_dict, good=(3,), latest="model_3.pt")
    spec = {"pretrained": pretrained.PREFIX + SHIPPED, "shipped-folder": str(pretrained.folder(SHIPPED)),
            "run-dir": str(run), "checkpoint-file": str(run / "checkpoints" / "model_3.pt")}[form]
    (data, engine), = resolve_checkpoints([spec]).values()
    assert engine == "mujoco"
    (tmp_path / "sent.pt").write_bytes(data)  # what a unit gets loads as the same policy
    sent = load_checkpoint(tmp_path / "sent.pt")
    assert torch.equal(sent["actor_state_dict"]["mlp.0.weight"], shipped_dict["actor_state_dict"]["mlp.0.weight"])


@pytest.mark.parametrize("spec, words", [("missing.pt", "does not exist"), ("pretrained:no_such", "no shipped policy"),
                                         ("empty-dir", "neither a run directory"), ("twice", "twice")])
def test_a_sweep_input_that_cannot_be_resolved_is_an_error_before_ray_starts(spec, words, tmp_path):
    import ray

    (tmp_path / "empty-dir").mkdir()
    specs = [pretrained.PREFIX + SHIPPED] * 2 if spec == "twice" else [
        str(tmp_path / spec) if not spec.startswith("pretrained:") else spec]
    runner = JobRunner(what="cells")
    with pytest.raises((ValueError, OSError), match=words) as e:
        sweep(specs, ["mujoco"], {"friction": [1.0]}, tmp_path / "out", episodes=1, runner=runner)
    assert "\n" not in str(e.value)
    assert not ray.is_initialized() and not (tmp_path / "out").exists()


@pytest.mark.parametrize("knobs", [{"friction": [1.0, 1.0]}, {"mass": [0.5, 1, 0.5]}, {"gain": [2, 2.0]}])
def test_a_knob_value_given_twice_is_refused(knobs):
    with pytest.raises(ValueError, match="repeat .*give each value once"):
        check_knobs(knobs)


def test_a_partly_failed_sweep_says_how_many_and_an_all_failed_one_is_an_error(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    cells = [Cell("sweep", name, "mujoco", name, "mujoco", episodes=1) for name in ("bad", "missing")]
    with JobRunner(in_process=True) as runner:
        records = run_cells(cells, {"bad": str(bad), "missing": str(tmp_path / "missing.pt")}, runner)
    assert all("error" in r.metrics for r in records)
    with pytest.raises(ValueError, match="2 of 2 cells failed"):
        check_failures(records, tmp_path / "sweep.md")
    ok = Record("sweep", "good", "mujoco", "mujoco", None, None,
                {"episodes": 1, "mean_return": 1.0, "mean_forward_speed_mps": 0.1, "fell_rate": 0.0, "diverged": 0})
    check_failures([ok] + records, tmp_path / "sweep.md")
    assert "2 of 3 cells failed" in capsys.readouterr().err
    md = write_sweep(tmp_path / "table", [ok] + records)["md"].read_text()
    assert md.startswith("3 cells, 2 of 3 cells failed") and md.count("| failed: ") == 2


# -- divergence in the tables ----------------------------------------------------------------
def test_a_diverged_episode_counts_and_keeps_its_speed_out_of_the_mean():
    ok = Episode(1000.0, 1000, [2.0, 0, 0.4], False, False, 2.0)
    blown = Episode(0.0, 1, [873.3, 0, 40.0], False, False, 873.3, diverged=True,
                    divergence="base speed 1869.9 m/s over max_base_speed 50 at base z 17.8 m, joint speed 5262.8 "
                               "rad/s over max_joint_speed 500")
    s = summarise([ok, blown, Episode.from_dict(blown.to_dict())], "skate-straight")
    assert s["mean_forward_speed_mps"] == 2.0 and s["diverged"] == 2
    assert s["divergence_reasons"] == {"base speed": 2, "joint speed": 2}
    assert summarise([blown], "skate-straight")["mean_forward_speed_mps"] is None


def test_a_sweep_cell_at_mass_scale_0_01_shows_its_divergences_and_no_speed(tmp_path):
    records = sweep([pretrained.PREFIX + SHIPPED], ["mujoco"], {"mass": [0.01]}, tmp_path, episodes=2,
                    runner=JobRunner(in_process=True))
    m = records[0].metrics
    assert m["diverged"] == m["episodes"] == 2 and m["divergence_reasons"]
    assert m["mean_forward_speed_mps"] is None  # every episode diverged: no speed, never 873 m/s
    md = (tmp_path / "sweep.md").read_text()
    assert "2 of 2 episodes diverged" in md and "no speed" in md
    row = (tmp_path / "sweep.csv").read_text().splitlines()[1].split(",")
    header = (tmp_path / "sweep.csv").read_text().splitlines()[0].split(",")
    assert row[header.index("mean_forward_speed_mps")] == "" and row[header.index("diverged")] == "2"


def test_the_markdown_table_marks_a_partly_diverged_cell():
    r = Record("sweep", "p", "mujoco", "pybullet", "mass", 0.01,
               {"episodes": 4, "mean_return": 3.0, "mean_forward_speed_mps": 0.7, "fell_rate": 0.25, "diverged": 1,
                "divergence_reasons": {"the engine reset it": 1}})
    assert "1 of 4 episodes diverged (the engine reset it: 1); speed over the others" in sweep_markdown([r])


# -- run directories -------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["../../elsewhere.pt", "/tmp/elsewhere.pt", "sub/model_1.pt", "..", "", 7])
def test_latest_json_may_only_name_a_file_of_its_run(name, tmp_path, shipped_dict):
    run = make_run(tmp_path / "run", shipped_dict, latest=name)
    with pytest.raises(CheckpointError, match="refused|unreadable") as e:
        checkpoint_path(run)
    assert "\n" not in str(e.value) and "latest.json" in str(e.value)


def test_a_resume_past_a_bad_checkpoint_moves_it_aside_for_later_commands(tmp_path, shipped_dict, capsys):
    run = make_run(tmp_path / "run", shipped_dict, good=(1,), bad=(2,), latest="model_2.pt")
    path, _ = load_resume_checkpoint(run)
    assert path.name == "model_1.pt"
    aside = run / "checkpoints" / "model_2.pt.bad"
    assert aside.is_file() and not (run / "checkpoints" / "model_2.pt").exists()
    assert str(aside) in capsys.readouterr().err  # the warning names where it went
    assert [it for it, _ in run_checkpoints(run)] == [1]  # eval-checkpoints no longer trips on it
    assert checkpoint_path(run).name == "model_1.pt"  # latest.json names the good one


# -- training settings, config files ---------------------------------------------------------
@pytest.mark.parametrize("assignment, field", [("ppo.hidden_dims=[]", "hidden_dims"),
                                               ("ppo.hidden_dims=[0]", "hidden_dims"),
                                               ("ppo.hidden_dims=[64,-1]", "hidden_dims"),
                                               ("ppo.num_mini_batches=3000", "num_mini_batches")])
def test_network_and_batch_settings_that_cannot_train_are_refused(assignment, field):
    with pytest.raises(ValueError, match=field) as e:
        apply_overrides(TrainConfig(), [assignment])
    assert "\n" not in str(e.value)
    apply_overrides(TrainConfig(), ["ppo.num_mini_batches=2048"])  # one step per mini-batch still trains


def test_a_binary_config_is_an_error_naming_the_file(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_bytes(b"\xff\xfe\x00\x01binary")
    with pytest.raises(ConfigError, match="not a text file") as e:
        read_config(path)
    assert str(path) in str(e.value)


@pytest.mark.parametrize("seconds, why", [(-1, "must be > 0"), (0, "must be > 0"), (math.nan, "finite"),
                                          (0.001, "at least one control step")])
def test_play_refuses_a_length_that_renders_nothing(seconds, why, tmp_path):
    from skatesim.train.deploy.video import play

    with pytest.raises(ValueError, match=why) as e:
        play(None, video=tmp_path / "v.mp4", seconds=seconds)
    assert "seconds" in str(e.value) and not (tmp_path / "v.mp4").exists()


# -- the same cases through the command: exit 2, one line, nothing made ----------------------
@pytest.mark.parametrize("case", ["sweep-missing-checkpoint", "sweep-repeated-value", "train-empty-network",
                                  "train-too-many-mini-batches", "train-binary-config", "play-negative-seconds"])
def test_the_command_refuses_each_case_in_one_line_and_makes_nothing(case, tmp_path, capsys):
    import ray

    from skatesim.cli import main

    out = tmp_path / "out"
    binary = tmp_path / "config.yaml"
    binary.write_bytes(b"\xff\x00")
    argv = {"sweep-missing-checkpoint": ["sweep", "--checkpoints", str(tmp_path / "gone.pt"), "--engines", "mujoco",
                                         "--friction", "0.5", "1.0", "--out", str(out)],
            "sweep-repeated-value": ["sweep", "--checkpoints", pretrained.PREFIX + SHIPPED, "--engines", "mujoco",
                                     "--friction", "1", "1", "--out", str(out)],
            "train-empty-network": ["train", "--set", "ppo.hidden_dims=[]", "--out", str(out)],
            "train-too-many-mini-batches": ["train", "--set", "ppo.num_mini_batches=3000", "--out", str(out)],
            "train-binary-config": ["train", "--config", str(binary), "--out", str(out)],
            "play-negative-seconds": ["play", "--seconds", "-1", "--video", str(out / "v.mp4")]}[case]
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "error:" in err, err
    assert not out.exists() and not ray.is_initialized()
