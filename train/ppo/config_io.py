"""A run's ``config.yaml``: the TrainConfig dumped as YAML, and read back strictly (every
setting present and known: a missing one would silently become today's default)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import yaml

from skatesim.envs.config import ADDED_LATER as ENV_ADDED_LATER
from skatesim.envs.config import RENAMED as ENV_RENAMED
from skatesim.envs.config import SECTIONS as ENV_SECTIONS
from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.runs.rundir import atomic_write_bytes
from skatesim.validation import plain


class ConfigError(ValueError):
    """A config.yaml that is unreadable, incomplete or names unknown settings."""


def write_config(cfg: TrainConfig, path: Path) -> None:
    """Dump the TrainConfig as YAML (plain types), atomically."""
    atomic_write_bytes(path, yaml.safe_dump(_to_yaml(cfg.to_dict()), sort_keys=False).encode())


def _to_yaml(x):
    if isinstance(x, dict):
        return {k: _to_yaml(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_yaml(v) for v in x]
    return plain(x)


# each mapping of settings, by its path in the file ('env.warp': the env's Warp limits)
_SECTIONS = {"env": EnvConfig, "ppo": PPOConfig, **{f"env.{k}": cls for k, cls in ENV_SECTIONS.items()}}


# settings added after runs were already being written, with the value every run written
# before them had: their absence is no silent default but what such a run did
# (the env's are skatesim.envs.config.ADDED_LATER, the one table the shipped policies' check reads too)
ADDED_LATER = {"average_from": None, "torch_threads": None, **{f"env.{k}": v for k, v in ENV_ADDED_LATER.items()}}
# settings that moved, old path -> new one (the env's are skatesim.envs.config.RENAMED): a
# config.yaml of older runs holds the old key, read as the new one
RENAMED = {f"env.{k}": f"env.{v}" for k, v in ENV_RENAMED.items()}


def read_config(path) -> TrainConfig:
    """Read a config.yaml written by :func:`write_config`. Every setting must be
    there and known: a missing one would silently become today's default."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:  # a binary file: say which, not only the codec's complaint
        raise ConfigError(f"{path}: not a text file (byte {e.start} is not UTF-8: {e.reason}); "
                          "expected the config.yaml a run writes") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({' '.join(str(e).split())})") from None
    if data is None:
        raise ConfigError(f"{path}: is empty (expected the TrainConfig a run writes)")
    _check_keys(path, data, TrainConfig, "")
    try:
        return TrainConfig.from_dict(data)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: {e}") from None


def _check_keys(path: Path, data, cls, prefix: str) -> None:
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: '{prefix.rstrip('.') or 'the file'}' must be a mapping of settings, "
                          f"got {type(data).__name__}")
    _move_renamed(data, prefix)
    names = [f.name for f in dataclasses.fields(cls)]
    for k in data:
        if k not in names:
            raise ConfigError(f"{path}: unknown key '{prefix}{k}' (known: {', '.join(names)})")
    for k in names:
        if k not in data and f"{prefix}{k}" in ADDED_LATER:
            data[k] = ADDED_LATER[f"{prefix}{k}"]
        elif k not in data:
            raise ConfigError(f"{path}: missing key '{prefix}{k}'")
        if f"{prefix}{k}" in _SECTIONS:
            _check_keys(path, data[k], _SECTIONS[f"{prefix}{k}"], f"{prefix}{k}.")


def _move_renamed(data: dict, prefix: str) -> None:
    """The old keys of section ``prefix`` (:data:`RENAMED`) moved, in place, to where they are now."""
    for old, new in RENAMED.items():
        section, _, key = old.rpartition(".")
        if f"{section}." == prefix and key in data:
            inner, _, field = new[len(prefix):].rpartition(".")
            holder = data.setdefault(inner, {}) if inner else data
            if isinstance(holder, dict):
                holder.setdefault(field, data[key])
                del data[key]
