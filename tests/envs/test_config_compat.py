"""A config.yaml written before engine options were dataclasses still reads: its env section's
keys (``num_threads``, ``num_workers``, ``device``) are the config's fields, its flat
``warp_nconmax`` / ``warp_njmax`` are the ``warp`` section's (skatesim.envs.config.RENAMED), and
they reach each engine only through its options dataclass."""
from __future__ import annotations

import dataclasses

import yaml

from skatesim.backends.options import WarpLimits, WarpOptions
from skatesim.envs.config import ADDED_LATER, RENAMED, EnvConfig

# the env section of a run's config.yaml as skatesim wrote it before this change
OLD_ENV_SECTION = """\
task: skate-to-goal
system: fs-cs
backend: warp
num_envs: 64
ik_mode: table
episode_length: 1000
dt: 0.002
decimation: 10
eps_y: 0.01
eps_phi: 0.01
eps_joint: 0.01
box_y: 0.1
box_phi: 0.3
friction_range: [0.5, 1.0]
terrain_amplitude: 0.1
terrain_amplitude_range: null
terrain_period: 6.283185307179586
terrain_seed: 0
shift_range: [-1.0, 1.0]
init_joint_noise: 0.01
init_velocity_noise: 0.05
mass_scale: 1.0
gain_scale: 1.0
mass_scale_range: null
gain_scale_range: null
amplitude_curriculum_steps: 0
height_scan_radius: 0.0
goal: [5.0, 0.0]
success_radius: 0.2
success_bonus: 0.0
max_base_speed: 50.0
max_joint_speed: 500.0
seed: 0
num_threads: null
num_workers: 1
device: cuda:0
warp_nconmax: 128
warp_njmax: 512
"""


def test_an_old_env_section_has_exactly_the_config_fields_and_reads_back():
    data = yaml.safe_load(OLD_ENV_SECTION)
    # the strict reader's key check: every field but those added later (absent: the value they had),
    # the warp section as the two flat keys it was
    moved = {new.partition(".")[0] for new in RENAMED.values()}
    assert [k for k in data if k not in RENAMED] == [f.name for f in dataclasses.fields(EnvConfig)
                                                     if f.name not in ADDED_LATER and f.name not in moved]
    assert set(RENAMED) <= set(data)
    cfg = EnvConfig.from_dict(data)
    flat = {k: v for k, v in data.items() if k not in RENAMED}
    assert cfg.to_dict() == {**flat, **ADDED_LATER, "friction_range": (0.5, 1.0), "shift_range": (-1.0, 1.0),
                             "goal": (5.0, 0.0), "warp": {"nconmax": 128, "njmax": 512}}
    assert cfg.warp == WarpLimits(nconmax=128, njmax=512)


def test_an_old_configs_warp_limits_reach_the_engine_as_warp_options():
    cfg = EnvConfig.from_dict(yaml.safe_load(OLD_ENV_SECTION))
    assert cfg.engine_options() == WarpOptions(device="cuda:0", nconmax=128, njmax=512)


def test_an_old_config_yaml_reads_with_the_strict_reader(tmp_path):
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.ppo.config_io import read_config, write_config

    path = tmp_path / "config.yaml"
    write_config(TrainConfig(env=EnvConfig()), path)
    text = yaml.safe_load(path.read_text())
    text["env"] = yaml.safe_load(OLD_ENV_SECTION)
    path.write_text(yaml.safe_dump(text, sort_keys=False))
    assert read_config(path).env == EnvConfig.from_dict(yaml.safe_load(OLD_ENV_SECTION))
