"""A run's plain-text files: ``config.yaml`` (the TrainConfig, read back strictly) and
``progress.csv`` (one row per iteration; a row a kill cut short is dropped)."""
from __future__ import annotations

import csv
import dataclasses
import io
from pathlib import Path

import yaml

from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.runs.rundir import atomic_write_bytes
from skatesim.validation import plain


CSV_FIELDS = ("iteration", "env_steps", "wall_clock_s", "mean_return", "mean_length", "success_rate",
              "fell_rate", "diverged_resets", "steps_per_s")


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


_SECTIONS = {"env": EnvConfig, "ppo": PPOConfig}


# settings added after runs were already being written, with the value every run written
# before them had: their absence is no silent default but what such a run did
ADDED_LATER = {"average_from": None, "torch_threads": None}


def read_config(path) -> TrainConfig:
    """Read a config.yaml written by :func:`write_config`. Every setting must be
    there and known: a missing one would silently become today's default."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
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
    names = [f.name for f in dataclasses.fields(cls)]
    for k in data:
        if k not in names:
            raise ConfigError(f"{path}: unknown key '{prefix}{k}' (known: {', '.join(names)})")
    for k in names:
        if k not in data and f"{prefix}{k}" in ADDED_LATER:
            data[k] = ADDED_LATER[f"{prefix}{k}"]
        elif k not in data:
            raise ConfigError(f"{path}: missing key '{prefix}{k}'")
        if k in _SECTIONS and cls is TrainConfig:
            _check_keys(path, data[k], _SECTIONS[k], f"{k}.")


def read_csv_rows(path: Path) -> list[dict]:
    """Complete rows only: a line a kill cut short (no newline, or fields missing) is dropped."""
    if not path.is_file():
        return []
    lines = path.read_text().split("\n")
    complete = lines[:-1]  # the text after the last newline is a partial row (or empty)
    rows = []
    for r in csv.DictReader(complete):
        if None in r or any(r.get(f) is None for f in CSV_FIELDS):
            continue
        try:
            int(r["iteration"])
        except ValueError:
            continue
        rows.append(r)
    return rows


def truncate_csv(path: Path, last_iteration: int) -> None:
    rows = [r for r in read_csv_rows(path) if int(r["iteration"]) <= last_iteration]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write_bytes(path, buf.getvalue().encode())


def last_row(csv_path: Path) -> dict:
    rows = read_csv_rows(csv_path)
    if not rows:
        return {}

    def num(v):
        try:
            return int(v) if v.lstrip("-").isdigit() else float(v)
        except ValueError:
            return v
    return {k: num(v) for k, v in rows[-1].items()}
