"""Env fields added after runs were written and policies shipped (skatesim.envs.config.ADDED_LATER):
an old config.yaml without one reads with the value that reproduces it, and a shipped policy whose
manifest lacks one is no different from the current code (no warning, same env-config hash)."""
from __future__ import annotations

import warnings

import pytest
import yaml

from skatesim import pretrained
from skatesim.envs.config import ADDED_LATER, EnvConfig
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.ppo.config_io import ConfigError, read_config, write_config


def _written(tmp_path, env: EnvConfig, drop: tuple[str, ...] = ()):
    path = tmp_path / "config.yaml"
    write_config(TrainConfig(env=env), path)
    data = yaml.safe_load(path.read_text())
    for k in drop:
        del data["env"][k]
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_the_reference_slew_is_a_field_added_later_at_the_joint_slew():
    assert ADDED_LATER["reference_slew"] == "joint" == EnvConfig().reference_slew


def test_an_old_config_yaml_without_the_added_fields_reads_with_their_earlier_values(tmp_path):
    path = _written(tmp_path, EnvConfig(system="fs-cs"), drop=tuple(ADDED_LATER))
    env = read_config(path).env
    assert {k: getattr(env, k) for k in ADDED_LATER} == ADDED_LATER
    assert env == EnvConfig(system="fs-cs")


def test_a_config_yaml_with_the_task_slew_reads_it_back(tmp_path):
    assert read_config(_written(tmp_path, EnvConfig(system="fs-cs", reference_slew="task"))).env.reference_slew == "task"


def test_a_config_yaml_missing_a_field_not_added_later_is_still_refused(tmp_path):
    with pytest.raises(ConfigError, match="missing key 'env.box_y'"):
        read_config(_written(tmp_path, EnvConfig(), drop=("box_y",)))


@pytest.mark.parametrize("name", pretrained.names())
def test_a_shipped_policy_is_no_different_and_loads_without_a_warning(name):
    m = pretrained.manifest(name)
    env = m["expects"]["env_config"]
    # an added field is in a manifest only off its earlier value (a policy exported before the
    # field has none of them; one trained with the task slew names it)
    assert all(env[k] != ADDED_LATER[k] for k in set(ADDED_LATER) & set(env)), env
    assert pretrained.differences(m) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error", pretrained.PretrainedMismatchWarning)
        pretrained.checkpoint_dict(name)


def test_an_added_field_off_its_earlier_value_is_part_of_the_canonical_config_and_its_hash():
    joint = pretrained.canonical_env_config(EnvConfig(system="fs-cs").to_dict())
    task = pretrained.canonical_env_config(EnvConfig(system="fs-cs", reference_slew="task").to_dict())
    assert "reference_slew" not in joint and task["reference_slew"] == "task"
    assert pretrained.env_config_hash(joint) != pretrained.env_config_hash(task)
    # a shipped manifest's config with the task slew is a difference the warning names
    m = pretrained.manifest("straight_fs-cs_mujoco_paper")
    changed = {**m, "expects": {**m["expects"], "env_config": {**m["expects"]["env_config"],
                                                               "reference_slew": "task"}}}
    assert any("env config" in d for d in pretrained.differences(changed))
