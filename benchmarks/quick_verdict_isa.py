"""Does the quick reproduction's live verdict hang on the CPU's code paths? Trains only the
live part of `reproduce --quick` (its seeds of ss, one per core at once, each to the criterion
or the cap, as units on the same job runner) once per instruction-set setting, each setting
a subprocess with its environment, and prints every setting's verdict and the env steps to
the criterion per seed, with the machine.

    python benchmarks/quick_verdict_isa.py                                  # unset, aten-default, no-avx2
    python benchmarks/quick_verdict_isa.py --settings unset aten-avx2 avx512-off --out runs/isa
    python benchmarks/quick_verdict_isa.py --list                           # the settings and their variables

Each setting changes which kernels numpy (``NPY_DISABLE_CPU_FEATURES``), torch
(``ATEN_CPU_CAPABILITY``, MKL's ``MKL_ENABLE_INSTRUCTIONS``), OpenBLAS (``OPENBLAS_CORETYPE``)
and glibc's libm (``GLIBC_TUNABLES=glibc.cpu.hwcaps=...``) run, so the same seed draws a
different run where a last digit moves it. A setting naming a feature this CPU lacks changes
nothing. The verdict must be the same under every setting.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

AVX512 = "-AVX512F,-AVX512CD,-AVX512BW,-AVX512DQ,-AVX512VL,-AVX512_VNNI"
SETTINGS: dict[str, dict[str, str]] = {
    "unset": {},
    "aten-default": {"ATEN_CPU_CAPABILITY": "default"},
    "aten-avx2": {"ATEN_CPU_CAPABILITY": "avx2"},
    "numpy-no-avx512": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL"},
    # an AVX-512 machine seen as an AVX2 one by every library that dispatches
    "avx512-off": {"ATEN_CPU_CAPABILITY": "avx2", "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL",
                   "OPENBLAS_CORETYPE": "Haswell", "MKL_ENABLE_INSTRUCTIONS": "AVX2",
                   "GLIBC_TUNABLES": f"glibc.cpu.hwcaps={AVX512}"},
    # an AVX2 machine seen as a plain x86-64 one (SSE only) by the same libraries
    "no-avx2": {"ATEN_CPU_CAPABILITY": "default", "NPY_DISABLE_CPU_FEATURES": "X86_V3",
                "OPENBLAS_CORETYPE": "Sandybridge", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2",
                "GLIBC_TUNABLES": f"glibc.cpu.hwcaps=-AVX2,-FMA,-AVX_Fast_Unaligned_Load,{AVX512}"},
}
DEFAULT = ("unset", "aten-default", "no-avx2")


def child(out: Path, cap_steps: int | None) -> None:
    """The live part of the quick preset under this process's environment: one JSON line."""
    from dataclasses import asdict, replace

    from skatesim.train.experiments.presets import QuickConfig
    from skatesim.train.experiments.quick import run_task, task_ss_live
    from skatesim.train.jobs.units import JobRunner, Unit
    from skatesim.train.runs.provenance import software_environment

    qc = QuickConfig() if cap_steps is None else replace(QuickConfig(), live_cap_steps=cap_steps)
    units = [Unit(f"ss_live_s{seed}", run_task, (task_ss_live, str(out), qc, seed), cost=1.0) for seed in qc.live_seeds]
    t0 = time.perf_counter()
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")  # as reproduce: every seed's speed checks in the log
    with JobRunner(num_cpus=len(units)) as runner:  # the quick preset's runner: one seed per core at once
        outcomes = runner.run(units)
    seeds = []
    for o in outcomes:
        [rec] = o.value["records"]
        m = rec["metrics"]
        seeds.append({"seed": rec["value"], "met": m["met"], "steps_to_target": m["steps_to_target"],
                      "training_min_to_target": m["wall_clock_to_target_s"] and m["wall_clock_to_target_s"] / 60,
                      "best_speed": max(c["speed"] for c in m["checks"]), "checks": len(m["checks"])})
    print(json.dumps({"seeds": seeds, "verdict": "yes" if all(s["met"] for s in seeds) else "no",
                      "wall_s": time.perf_counter() - t0, "config": asdict(qc),
                      "environment": software_environment()}), flush=True)


def run_setting(name: str, out: Path, timeout_s: float, cap_steps: int | None) -> dict:
    """One setting in a subprocess with its environment, from fresh run directories; its log
    (the seeds' speed checks) in OUT/NAME.log."""
    env = {**os.environ, **SETTINGS[name]}
    shutil.rmtree(out / name, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, __file__, "--child", "--out", str(out / name)]
    cmd += ["--cap-steps", str(cap_steps)] if cap_steps else []
    t0 = time.perf_counter()
    with open(out / f"{name}.log", "w") as log:
        try:
            p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=log, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return {"setting": name, "error": f"timed out after {timeout_s:.0f} s"}
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        tail = (out / f"{name}.log").read_text().strip().splitlines() or ["no output"]
        return {"setting": name, "error": tail[-1]}
    return {"setting": name, "elapsed_s": time.perf_counter() - t0, **json.loads(lines[-1])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", nargs="+", choices=sorted(SETTINGS), default=list(DEFAULT))
    ap.add_argument("--out", default="runs/quick_verdict_isa", help="run directories, one folder per setting")
    ap.add_argument("--timeout", type=float, default=1800, help="seconds per setting")
    ap.add_argument("--cap-steps", type=int, default=None, help="the live step cap (default: the quick preset's)")
    ap.add_argument("--list", action="store_true", help="print the settings and exit")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    out = Path(args.out)
    if args.child:
        return child(out, args.cap_steps)
    if args.list:
        for name, env in SETTINGS.items():
            print(f"{name}: {' '.join(f'{k}={v}' for k, v in env.items()) or '(nothing set)'}")
        return
    rows = []
    for name in args.settings:
        r = run_setting(name, out, args.timeout, args.cap_steps)
        rows.append(r)
        if "error" in r:
            print(f"{name}: error: {r['error']}", flush=True)
            continue
        per_seed = "; ".join(f"seed {s['seed']}: " + (f"{s['steps_to_target']:,} steps "
                                                      f"({s['training_min_to_target']:.1f} min)" if s["met"] else
                                                      f"not met, best {s['best_speed']:.2f} m/s") for s in r["seeds"])
        print(f"{name}: verdict {r['verdict']}; {per_seed}; torch kernels "
              f"{r['environment']['torch_cpu_capability']}; {r['elapsed_s']:.0f} s", flush=True)
    envs = [r["environment"] for r in rows if "environment" in r]
    if envs:
        e = envs[0]
        print(f"machine: {e['cpu']} ({e['cpu_identity']}), Python {e['python']}, "
              + ", ".join(f"{k} {v}" for k, v in e["packages"].items() if v), flush=True)
    verdicts = {r["verdict"] for r in rows if "verdict" in r}
    print(f"verdicts agree: {'yes' if len(verdicts) == 1 and all('verdict' in r for r in rows) else 'no'} "
          f"({', '.join(sorted(verdicts)) or 'none'})", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "quick_verdict_isa.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
