"""benchmarks/transfer_study.py at a tiny size: a 2-iteration ss-derived run trained here, 2 episodes
of 20 steps; the JSON holds every part's numbers, and a second run measures only the cells missing."""
from __future__ import annotations

import importlib.util
import json
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from skatesim.train.evaluation.amplitude import amplitude_sweep
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.ppo.training import train

from skatesim.envs.config import EnvConfig

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "transfer_study.py"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("transfer_study", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["transfer_study"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("transfer_study", None)


@pytest.fixture(scope="module")
def ss_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("ssd") / "ssd_s0"
    cfg = TrainConfig(env=EnvConfig.for_task("skate-straight", system="ss-derived", num_envs=4, episode_length=20),
                      ppo=replace(PPOConfig(), steps_per_update=64), total_steps=128)
    train(cfg, run, quiet=True)
    return run


def test_every_part_recorded_and_done_cells_skipped(study, ss_run, tmp_path, capsys):
    sc = study.StudyConfig(episodes=2, backends=("mujoco",), amplitudes=(0.0, 0.25), transfer_steps=64,
                           env={"episode_length": 20})
    out = tmp_path / "study"
    data = study.run_study([ss_run], out, sc)
    on_disk = json.loads((out / "transfer.json").read_text())
    assert on_disk["summary"] == json.loads(json.dumps(data["summary"]))
    assert set(on_disk) >= {"cells", "study", "runs", "machine", "summary"}
    assert on_disk["runs"]["ssd_s0"]["system"] == "ss-derived" and on_disk["runs"]["ssd_s0"]["environment"]
    cells = on_disk["cells"]
    assert sorted(cells) == sorted([f"zero-shot/ssd_s0/mujoco/{c}" for c in ("own", "fs-cs-joint", "fs-cs-task")]
                                   + ["transfer/ssd_s0", "amplitude/ssd_s0/mujoco/0", "amplitude/ssd_s0/mujoco/0.25"])
    assert cells["zero-shot/ssd_s0/mujoco/own"]["evaluated_on"] == "ss-derived"
    assert cells["zero-shot/ssd_s0/mujoco/fs-cs-task"]["reference_slew"] == "task"
    assert cells["zero-shot/ssd_s0/mujoco/fs-cs-joint"]["reference_slew"] == "joint"
    assert {c["episodes"] for k, c in cells.items() if k.startswith("zero-shot")} == {2}
    summary = on_disk["summary"]
    assert set(summary) == {"zero_shot", "acceptance", "wanted", "transfer", "amplitude"}
    assert set(summary["acceptance"]["mujoco"]) == {"speed_ratio", "return_ratio", "speed_ok", "return_ok"}
    assert {"speed_ratio_fs-cs-joint", "speed_ratio_fs-cs-task", "return_ratio_fs-cs-task"} <= set(
        summary["zero_shot"]["mujoco"])
    run = summary["transfer"]["runs"]["ssd_s0"]
    assert run["env_steps"] == 64 and run["start_return"] == cells["zero-shot/ssd_s0/mujoco/fs-cs-task"]["return"]
    assert {(r["system"], r["amplitude"]) for r in summary["amplitude"]["pooled"]} == {
        (s, a) for s in ("ss", "fs-cs") for a in (0.0, 0.25)}
    assert set(summary["amplitude"]["claim"]) == {"per_seed", "per_engine", "all_engines"}
    assert (out / "transfer.png").stat().st_size > 0 and "## Transfer" in (out / "transfer.md").read_text()

    capsys.readouterr()
    progress = Path(run["run_dir"]) / "progress.csv"
    trained = progress.stat().st_mtime_ns
    study.run_study([ss_run], out, sc)  # every cell is done: nothing is measured or trained again
    assert "6 already in" in capsys.readouterr().err and progress.stat().st_mtime_ns == trained
    assert json.loads((out / "transfer.json").read_text())["cells"] == cells

    dropped = json.loads((out / "transfer.json").read_text())
    del dropped["cells"]["amplitude/ssd_s0/mujoco/0.25"]
    (out / "transfer.json").write_text(json.dumps(dropped))
    study.run_study([ss_run], out, sc)
    assert "5 already in" in capsys.readouterr().err and progress.stat().st_mtime_ns == trained
    again = json.loads((out / "transfer.json").read_text())["cells"]
    assert set(again) == set(cells) and again["zero-shot/ssd_s0/mujoco/own"] == cells["zero-shot/ssd_s0/mujoco/own"]


def test_amplitude_sweep_refuses_overrides_for_a_row_it_has_not(ss_run):
    with pytest.raises(ValueError, match="overrides for ss-derived; the rows are ss, fs-cs"):
        amplitude_sweep(ss_run, [0.0], backends=("mujoco",), episodes=1, overrides={"ss-derived": {}})
