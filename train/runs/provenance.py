"""What software and machine a run trained on, kept beside its config (``environment.json``).

A seed reproduces a run bit for bit only on the same code, library versions and CPU: MuJoCo's
and torch's floating point follow the instruction set, and an unpinned ``mujoco>=`` may install
a newer release on a fresh machine. When the same seed gives another policy, this file says
which of those changed. A model name such as "AMD EPYC" covers several generations, so the
CPU's family, model and stepping, the vector extensions floating point can use, and the kernel
level torch dispatches to are recorded too: a same-seed run that differs can then say whether
its CPU did (the model name alone cannot). A run resumed
elsewhere appends an entry, so a run trained in parts says so; a run from before this file
existed gets its first entry when it next resumes.
"""
from __future__ import annotations

import json
import platform
import sys
from importlib import metadata
from pathlib import Path

from skatesim.train.runs.rundir import atomic_write_bytes

ENVIRONMENT_FILE = "environment.json"
PACKAGES = ("mujoco", "pybullet", "mujoco-warp", "warp-lang", "torch", "numpy", "rsl-rl-lib", "gymnasium",
            "tensordict", "ray")


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def _first_cpu(cpuinfo: str | None = None) -> dict[str, str]:
    """The first processor's block of ``cpuinfo`` (default: /proc/cpuinfo; {} where there is none)
    as field -> value; it speaks for all."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return {}
    fields: dict[str, str] = {}
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if not key and fields:
            break
        fields.setdefault(key, value.strip())
    return fields


def _cpu_model() -> str:
    return _first_cpu().get("model name") or platform.processor() or platform.machine()


# the /proc/cpuinfo flags that change which floating-point kernels libraries pick
SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512_bf16", "amx_tile", "asimd", "sve")


def cpu_identity(cpuinfo: str | None = None) -> str:
    """The CPU's family, model and stepping and its SIMD flags among ``SIMD_FLAGS``, from
    ``cpuinfo`` (default: /proc/cpuinfo; "" where there is none), e.g. "family 25 model 17
    stepping 1; avx avx2 ..."."""
    fields = _first_cpu(cpuinfo)
    flags = set((fields.get("flags") or fields.get("Features") or "").split())
    ident = " ".join(f"{k.split()[-1]} {fields[k]}" for k in ("cpu family", "model", "stepping") if k in fields)
    return f"{ident}; {' '.join(f for f in SIMD_FLAGS if f in flags)}".strip("; ")


def _torch_cpu_capability() -> str | None:
    try:
        import torch

        return torch.backends.cpu.get_cpu_capability()
    except (ImportError, AttributeError):
        return None


def software_environment() -> dict:
    """This process's Python, machine, CPU (model, identity and torch's kernel level) and the versions
    of the packages training uses."""
    return {"python": platform.python_version(), "machine": platform.machine(), "system": platform.system(),
            "cpu": _cpu_model(), "cpu_identity": cpu_identity(), "torch_cpu_capability": _torch_cpu_capability(),
            "packages": {p: _version(p) for p in PACKAGES}}


def read_environment(run_dir) -> list[dict]:
    """The run's ``environment.json`` entries ([] for a run from before runs recorded them); a
    file that is not a list of environments raises ValueError naming it."""
    path = Path(run_dir) / ENVIRONMENT_FILE
    if not path.is_file():
        return []
    try:
        entries = json.loads(path.read_text())
    except ValueError as e:
        raise ValueError(f"{path}: unreadable ({' '.join(str(e).split())})") from None
    if not (isinstance(entries, list) and all(isinstance(e, dict) and isinstance(e.get("packages"), dict)
                                              for e in entries)):
        raise ValueError(f"{path}: unreadable (not a list of environments)")
    return entries


def _differences(old: dict, new: dict) -> list[str]:
    packages = sorted(k for k in {**old["packages"], **new["packages"]}
                      if old["packages"].get(k) != new["packages"].get(k))
    return packages + [k for k in new if k != "packages" and old.get(k) != new[k]]


def record_environment(run_dir: Path) -> list[dict]:
    """Append this process's environment to ``run_dir/environment.json`` unless the last entry
    already is it; returns the entries. A change on resume is said on stderr: from there on the
    run is not the one a fresh start on either environment would give. An unreadable file is
    kept aside (``.unreadable``), said on stderr and started again: what a run trained on must
    not stop it from resuming."""
    run_dir, now = Path(run_dir), software_environment()
    path = run_dir / ENVIRONMENT_FILE
    try:
        entries = read_environment(run_dir)
    except ValueError as e:
        aside = path.with_name(path.name + ".unreadable")
        path.replace(aside)
        print(f"[{run_dir.name}] {e}: kept as {aside.name}, started again", file=sys.stderr)
        entries = []
    if entries and entries[-1] == now:
        return entries
    if entries:
        print(f"[{run_dir.name}] resumed in another software environment ({', '.join(_differences(entries[-1], now))} "
              f"differ); recorded in {path}", file=sys.stderr)
    entries.append(now)
    atomic_write_bytes(path, json.dumps(entries, indent=1).encode())
    return entries
