"""The typed data between training stages keeps the plain layouts on disk and on stdout:
checkpoint metadata (old checkpoints and shipped manifests still read), the training summary
(``skatesim train``'s JSON line), the ablation table's rows and the result records' metrics."""
import json
from dataclasses import replace
from pathlib import Path

import pytest

from skatesim import pretrained
from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.ppo.training import TrainingSummary, train
from skatesim.train.runs.checkpoints import CheckpointError, checkpoint_meta, load_checkpoint
from skatesim.train.runs.meta import CheckpointMeta
from skatesim.train.runs.progress import CSV_FIELDS, last_row

ROOT = Path(__file__).resolve().parents[2]
# 2 updates of 128 env steps on 4 envs: the smallest run that writes checkpoints and a CSV
TINY = TrainConfig(env=EnvConfig(num_envs=4, episode_length=20), ppo=PPOConfig(steps_per_update=128, num_mini_batches=2),
                   total_steps=256, save_interval=1)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("typed") / "run"
    return out, train(TINY, out, quiet=True)


def test_checkpoint_meta_round_trips_and_is_what_the_file_holds(tiny_run):
    out, _ = tiny_run
    ck = load_checkpoint(out / "checkpoints" / "model_1.pt")
    meta = checkpoint_meta(ck)
    assert meta.to_dict() == ck["infos"]["skatesim"]
    assert list(meta.to_dict()) == ["system", "task", "num_obs", "num_actions", "iteration", "env_steps",
                                    "wall_clock_s", "config"]
    assert CheckpointMeta.from_dict(meta.to_dict()) == meta
    assert (meta.system, meta.iteration, meta.env_steps, meta.averaged_iterations) == ("ss", 1, 256, None)
    averaged = replace(meta, averaged_iterations=(0, 1))
    assert averaged.to_dict()["averaged_iterations"] == [0, 1]
    assert CheckpointMeta.from_dict(averaged.to_dict()) == averaged


@pytest.mark.parametrize("name", pretrained.names())
def test_every_shipped_policys_metadata_reads_and_writes_back_unchanged(name):
    """The manifests were written before the type: an old layout (with or without
    averaged_iterations) reads, and writes back the same dict."""
    old = pretrained.manifest(name)["checkpoint_meta"]
    meta = checkpoint_meta(load_checkpoint(f"pretrained:{name}"))
    assert meta.to_dict() == old
    assert meta.averaged_iterations == (None if "averaged_iterations" not in old else tuple(old["averaged_iterations"]))


@pytest.mark.parametrize("damage, message", [
    (lambda m: m.pop("env_steps"), "lacks ['env_steps']"),
    (lambda m: m.update(num_obs="27"), "key 'num_obs' = '27' must be an integer"),
    (lambda m: m.update(averaged_iterations=3), "averaged_iterations = 3, not a list"),
])
def test_metadata_that_is_missing_or_ill_typed_is_one_checkpoint_error(tiny_run, damage, message):
    out, _ = tiny_run
    ck = load_checkpoint(out / "checkpoints" / "model_1.pt")
    damage(ck["infos"]["skatesim"])
    with pytest.raises(CheckpointError, match=message.replace("[", r"\[").replace("]", r"\]")):
        checkpoint_meta(ck)


def test_the_training_summary_gives_the_json_train_returned_before(tiny_run):
    """``to_dict`` is the dict train() returned: the run, its length and the last CSV row (read
    back from the file, as a resumed finished run reads it), keys in the CSV's order."""
    out, summary = tiny_run
    assert isinstance(summary, TrainingSummary)
    before = {"run_dir": str(out), "iterations": TINY.iterations, **last_row(out / "progress.csv")}
    assert json.dumps(summary.to_dict()) == json.dumps(before)
    assert list(summary.to_dict()) == ["run_dir", "iterations", *CSV_FIELDS]
    assert summary.success_rate is None and summary.to_dict()["success_rate"] == ""  # skate-straight has none
    assert (summary.iteration, summary.env_steps) == (1, 256)
    resumed = train(None, out, resume=True, quiet=True)  # finished: its summary from progress.csv
    assert json.dumps(resumed.to_dict()) == json.dumps(summary.to_dict())


def test_a_summary_without_a_progress_row_is_the_run_and_its_length():
    empty = TrainingSummary.from_row(Path("r"), 3, {})
    assert empty.to_dict() == {"run_dir": "r", "iterations": 3} and empty.env_steps is None


ABLATION_FILES = sorted((ROOT / "docs").glob("results-*/**/ablation.json"))


@pytest.mark.parametrize("path", ABLATION_FILES, ids=lambda p: str(p.parent.relative_to(ROOT / "docs")))
def test_every_committed_ablation_table_reads_and_writes_back_its_json(path):
    """A table written before a column existed reads with that column None; every column it has
    writes back as it was, in its order."""
    from skatesim.train.experiments.ablation_table import AblationTable

    d = json.loads(path.read_text())
    table = AblationTable.from_dict(d)
    again = table.to_dict()
    assert {k: v for k, v in again.items() if k != "rows"} == {k: v for k, v in d.items() if k != "rows"}
    for row, old in zip(again["rows"], d["rows"], strict=True):
        assert [k for k in row if k in old] == list(old)
        assert {k: row[k] for k in old} == old
        assert all(row[k] is None for k in set(row) - set(old))
    assert AblationTable.from_dict(again) == table


@pytest.mark.slow  # the shared smoke reproduction
def test_every_smoke_record_fits_its_kinds_metrics_shape(smoke_reproduction):
    from skatesim.train.evaluation.results import Results, shape_problems

    results = Results.load(smoke_reproduction)
    assert {r.kind for r in results.records} >= {"training", "transfer", "goal", "skates", "matrix", "heldout",
                                                 "amplitude"}
    assert [p for r in results.records for p in shape_problems(r)] == []


def test_a_record_that_does_not_fit_its_shape_is_named():
    from skatesim.train.evaluation.results import Record, shape_problems

    assert shape_problems(Record("live_gait", "gait", metrics={"speed": 1.0, "episodes": 2, "pace": 3})) == [
        "live_gait metrics lack 'speed_std'", "live_gait metrics have 'pace', which SpeedMetrics does not name"]
    assert shape_problems(Record("sweep", "p", metrics={"error": "ValueError: x"})) == []
    assert shape_problems(Record("novel", "p")) == ["kind 'novel' has no metrics shape in METRICS_OF"]


def test_set_values_are_parsed_by_the_fields_types():
    """Optional tuples, integer tuples, Literal names, optional numbers: each by its field's real type."""
    from skatesim.train.ppo.config import apply_overrides

    cfg = apply_overrides(TrainConfig(), ["env.terrain_amplitude_range=null", "env.friction_range=[0.5, 1]",
                                          "ppo.hidden_dims=[32]", "env.system=fs-cs", "average_from=0.5",
                                          "torch_threads=null", "ppo.learning_rate=3e-4", "ppo.obs_normalization=false"])
    assert cfg.env.terrain_amplitude_range is None and cfg.env.friction_range == (0.5, 1.0)
    assert cfg.ppo.hidden_dims == (32,) and cfg.env.system == "fs-cs" and cfg.average_from == 0.5
    assert cfg.torch_threads is None and cfg.ppo.learning_rate == 3e-4 and cfg.ppo.obs_normalization is False
    with pytest.raises(ValueError, match=r"--set 'ppo.hidden_dims=\[wide\]': ppo.hidden_dims must be a list of ints"):
        apply_overrides(TrainConfig(), ["ppo.hidden_dims=[wide]"])
    with pytest.raises(ValueError, match="train.seed must be an integer, got 'null'"):
        apply_overrides(TrainConfig(), ["seed=null"])
