"""Warp's limits are the env config's ``warp`` section (backends/options.py ``WarpLimits``), not
flat ``warp_*`` fields: config.yaml holds ``warp: {nconmax: 64, njmax: 256}``, ``--set
env.warp.nconmax=128`` changes one, and everything written with the old flat keys (config.yaml
files, run directories, shipped manifests) still reads, resumes, evaluates and verifies
(skatesim.envs.config.RENAMED; shipped env configs hash in the old layout, ``old_layout``)."""
from __future__ import annotations

import dataclasses
import json
import warnings

import pytest
import torch
import yaml

from skatesim import pretrained
from skatesim.backends.options import WarpLimits, WarpOptions
from skatesim.envs.config import INTEGER_LIMITS, RENAMED, EnvConfig, old_layout
from skatesim.train.ppo.config import PPOConfig, TrainConfig, apply_overrides
from skatesim.train.ppo.config_io import ConfigError, read_config, write_config


def test_the_warp_limits_are_a_section_not_flat_fields():
    names = [f.name for f in dataclasses.fields(EnvConfig)]
    assert "warp" in names and not any(n.startswith("warp_") for n in names)
    cfg = EnvConfig(backend="warp", device="cpu", warp=WarpLimits(nconmax=80, njmax=300))
    assert cfg.to_dict()["warp"] == {"nconmax": 80, "njmax": 300}
    assert cfg.engine_options() == WarpOptions(device="cpu", nconmax=80, njmax=300)
    assert EnvConfig(warp={"njmax": 300}).warp == WarpLimits(njmax=300)  # a mapping is taken too
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg


def test_old_keys_read_where_they_are_now():
    assert RENAMED == {"warp_nconmax": "warp.nconmax", "warp_njmax": "warp.njmax"}
    old = EnvConfig.from_dict({"warp_nconmax": 80, "warp_njmax": 300})
    assert old.warp == WarpLimits(nconmax=80, njmax=300) and old == EnvConfig(warp=WarpLimits(80, 300))
    # one field of the section, by its new or its old name, keeps the other
    assert old.replace(**{"warp.njmax": 512}).warp == WarpLimits(nconmax=80, njmax=512)
    assert old.replace(warp_nconmax=96).warp == WarpLimits(nconmax=96, njmax=300)
    assert EnvConfig.for_task("skate-to-goal", warp_njmax=400).warp == WarpLimits(njmax=400)


@pytest.mark.parametrize("given, says", [
    ({"warp": {"nconmax": 0}}, f"field 'warp.nconmax' = 0 must be an integer in [1, {INTEGER_LIMITS['warp.nconmax']}]"),
    ({"warp": {"njmax": 2**20 + 1}}, f"field 'warp.njmax' = {2**20 + 1} must be an integer in [1, {2**20}]"),
    ({"warp": {"njmax": 1.5}}, "field 'warp.njmax' = 1.5 must be an integer"),
    ({"warp": {"njmax": True}}, "field 'warp.njmax' = True must be an integer"),
    ({"warp_njmax": -1}, "field 'warp.njmax' = -1 must be an integer in [1, "),
    ({"warp": {"nconmx": 64}}, "field 'warp.nconmx' = 64 is not a setting of section 'warp' (nconmax, njmax)"),
    ({"warp": 64}, "field 'warp' = 64 must be a mapping of nconmax, njmax"),
    ({"wrap.njmax": 64}, "field 'wrap.njmax' = 64 names no section of the config (sections: warp)"),
])
def test_a_bad_limit_is_one_line_naming_the_field(given, says):
    with pytest.raises(ValueError) as e:
        EnvConfig.from_dict(given)
    assert says in str(e.value) and "\n" not in str(e.value)


def _config_yaml(tmp_path, env: EnvConfig, flat: bool = False, drop: str | None = None):
    path = tmp_path / "config.yaml"
    write_config(TrainConfig(env=env), path)
    data = yaml.safe_load(path.read_text())
    if flat:  # as skatesim wrote it before the section
        data["env"] = old_layout(data["env"])
    if drop:
        del data["env"]["warp"][drop]
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_config_yaml_holds_the_section_and_reads_either_layout(tmp_path):
    env = EnvConfig(backend="warp", warp=WarpLimits(nconmax=128, njmax=512))
    path = _config_yaml(tmp_path, env)
    assert yaml.safe_load(path.read_text())["env"]["warp"] == {"nconmax": 128, "njmax": 512}
    assert "warp_njmax" not in path.read_text()
    assert read_config(path).env == env
    flat = _config_yaml(tmp_path, env, flat=True)
    assert yaml.safe_load(flat.read_text())["env"]["warp_njmax"] == 512
    assert read_config(flat).env == env


def test_the_strict_reader_refuses_a_section_missing_a_field_or_naming_an_unknown_one(tmp_path):
    with pytest.raises(ConfigError, match=r"missing key 'env\.warp\.njmax'"):
        read_config(_config_yaml(tmp_path, EnvConfig(), drop="njmax"))
    path = _config_yaml(tmp_path, EnvConfig())
    data = yaml.safe_load(path.read_text())
    data["env"]["warp"]["contacts"] = 8
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ConfigError, match=r"unknown key 'env\.warp\.contacts' \(known: nconmax, njmax\)"):
        read_config(path)


def test_set_changes_one_limit_by_its_section_or_its_old_name():
    cfg = apply_overrides(TrainConfig(), ["env.warp.nconmax=128", "env.warp_njmax=512", "env.num_envs=8"])
    assert cfg.env.warp == WarpLimits(nconmax=128, njmax=512) and cfg.env.num_envs == 8
    with pytest.raises(ValueError, match=r"env\.warp\.nconmax must be an integer, got 'many'"):
        apply_overrides(TrainConfig(), ["env.warp.nconmax=many"])
    with pytest.raises(ValueError, match=r"field 'warp\.njmax' = 0 must be an integer in \[1, "):
        apply_overrides(TrainConfig(), ["env.warp.njmax=0"])
    with pytest.raises(ValueError, match=r"WarpLimits has no field 'rows' \(fields: nconmax, njmax\)"):
        apply_overrides(TrainConfig(), ["env.warp.rows=1"])


@pytest.mark.parametrize("name", pretrained.names())
def test_a_shipped_policy_keeps_its_env_config_hash_in_either_layout(name):
    m = pretrained.manifest(name)
    shipped = m["expects"]["env_config"]
    assert set(RENAMED) <= set(shipped)  # hashed with the flat keys, and the manifests are not rewritten
    for env in (shipped, EnvConfig.from_dict(shipped).to_dict()):  # the old layout, the new one
        assert pretrained.env_config_hash(pretrained.canonical_env_config(env)) == m["expects"]["env_config_sha256"]
    sectioned = {**m, "expects": {**m["expects"], "env_config": json.loads(json.dumps(
        {k: v for k, v in EnvConfig.from_dict(shipped).to_dict().items() if k in shipped or k == "warp"}))}}
    assert pretrained.differences(m) == [] == pretrained.differences(sectioned)


def test_a_shipped_policy_expecting_other_limits_is_a_difference():
    m = pretrained.manifest("straight_ss_mujoco_paper")
    env = EnvConfig.from_dict(m["expects"]["env_config"]).replace(**{"warp.njmax": 512}).to_dict()
    assert pretrained.env_config_hash(pretrained.canonical_env_config(env)) != m["expects"]["env_config_sha256"]
    changed = {**m, "expects": {**m["expects"], "env_config": json.loads(json.dumps(env))}}
    [diff] = pretrained.differences(changed)
    assert diff.startswith("env config (sha256 ")


def test_a_shipped_policy_loads_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", pretrained.PretrainedMismatchWarning)
        pretrained.checkpoint_dict("goal_fs-cs_mujoco_paper")


def test_a_run_directory_written_with_the_flat_keys_resumes_and_evaluates(tmp_path):
    from skatesim.train.evaluation.evaluate import evaluate
    from skatesim.train.ppo.training import train

    out = tmp_path / "run"
    tiny = TrainConfig(env=EnvConfig(num_envs=4, episode_length=16, warp=WarpLimits(nconmax=96, njmax=320)),
                       ppo=PPOConfig(steps_per_update=64), total_steps=64, save_interval=1)
    train(tiny, out, quiet=True)
    # the run as older code wrote it: flat warp_* keys in config.yaml and in each checkpoint
    data = yaml.safe_load((out / "config.yaml").read_text())
    data["env"] = old_layout(data["env"])
    (out / "config.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    for ck in (out / "checkpoints").glob("model_*.pt"):
        saved = torch.load(ck, weights_only=False)
        meta = saved["infos"]["skatesim"]
        meta["config"]["env"] = old_layout(meta["config"]["env"])
        assert meta["config"]["env"]["warp_njmax"] == 320
        torch.save(saved, ck)
    assert read_config(out / "config.yaml") == tiny
    extended = yaml.safe_load((out / "config.yaml").read_text())
    extended["total_steps"] = 128
    (out / "config.yaml").write_text(yaml.safe_dump(extended, sort_keys=False))
    train(None, out, resume=True, quiet=True)
    assert (out / "checkpoints" / "model_1.pt").is_file()
    r = evaluate(out, episodes=1)
    assert r["episodes"] == 1 and r["mean_length"] == 16  # the run's episode length, read from the flat config
