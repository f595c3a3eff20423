#!/usr/bin/env bash
# Issue 15's GPU goals, measured in one call of at most 10 minutes on one H100:
#   1. benchmarks/bench_warp.py: env, raw-rollout and PPO steps/s for ss, fs-cs (IK table)
#      and fs-js at 512-8192 envs on MuJoCo Warp, beside MuJoCo C on the machine's cores;
#   2. time to skate: `skatesim train --backend warp --device cuda:0 --num-envs 4096` on ss
#      skate-straight, then every checkpoint evaluated (MuJoCo C, deterministic, flat) until
#      one skates at the open-loop gait's speed; its training wall-clock is the figure;
#   3. results.json: each goal with its measured value and whether it is met.
# Every step has its own timeout, so the script ends inside 10 minutes even when one fails.
#
#   OUT=/path/to/results bash scripts/gpu_check.sh        (PYTHON=..., DEVICE=cuda:0)
#   DEVICE=cpu SIZES=2,4 MJ_SIZES=2,4 PPO_ENVS=4 TRAIN_ENVS=4 TRAIN_STEPS=2048 STEPS=3 \
#     bash scripts/gpu_check.sh                           (a plumbing check on Warp's CPU device)
#
# Needs this project's dependencies on that machine (mujoco, mujoco-warp, warp-lang, torch,
# rsl-rl-lib, gymnasium, tensordict, trimesh, pybullet; run from the repository root, no
# install needed). Warp compiles its CUDA kernels on first use (cached in ~/.cache/warp):
# that cost lands in the first benchmark case's warm-up, not in any rate.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-gpu-results}
PY=${PYTHON:-python}
DEV=${DEVICE:-cuda:0}
RUN=${RUN_DIR:-/tmp/skatesim-gpu-ss}
SIZES=${SIZES:-512,1024,4096,8192}
MJ_SIZES=${MJ_SIZES:-512,1024,4096}
STEPS=${STEPS:-30}
PPO_ENVS=${PPO_ENVS:-4096}
TRAIN_ENVS=${TRAIN_ENVS:-4096}
TRAIN_STEPS=${TRAIN_STEPS:-20000000}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1 MUJOCO_GL=${MUJOCO_GL:-egl}
log() { echo "[gpu_check $(date -u +%T) +${SECONDS}s] $*" | tee -a "$OUT/log.txt" >&2; }

log "machine"
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader; nproc
  $PY -c "import sys, torch, warp, mujoco, mujoco_warp; print(sys.version.split()[0], 'torch', torch.__version__, \
'warp', warp.__version__, 'mujoco', mujoco.__version__, 'cuda', torch.cuda.is_available())"; } >"$OUT/env.txt" 2>&1
cat "$OUT/env.txt" >&2

log "benchmark (warp at $SIZES envs, MuJoCo C at $MJ_SIZES, PPO at $PPO_ENVS envs)"
timeout 250 $PY benchmarks/bench_warp.py --device "$DEV" --sizes "$SIZES" --mujoco-sizes "$MJ_SIZES" \
  --steps "$STEPS" --ppo-envs "$PPO_ENVS" --ppo-steps-per-env 24 --ppo-iterations 4 --out "$OUT/bench.json" 2>>"$OUT/log.txt" \
  >/dev/null || log "benchmark failed or timed out (rc $?)"

log "time to skate: ss skate-straight, $TRAIN_ENVS envs, 24 steps per env per update"
rm -rf "$RUN"
timeout 170 $PY -m skatesim.cli train --task skate-straight --system ss --backend warp --device "$DEV" \
  --num-envs "$TRAIN_ENVS" --steps-per-env 24 --steps "$TRAIN_STEPS" --save-interval 5 --quiet --out "$RUN" \
  >"$OUT/train.json" 2>>"$OUT/log.txt" || log "training stopped by its time limit or failed (rc $?); checkpoints kept"
timeout 100 $PY benchmarks/time_to_skate.py --evaluate-only --out "$RUN" >"$OUT/time_to_skate.txt" 2>>"$OUT/log.txt" \
  || log "checkpoint evaluation failed or timed out (rc $?)"

log "goals"
$PY - "$OUT" <<'EOF' 2>>"$OUT/log.txt"
import json, sys
from pathlib import Path
out = Path(sys.argv[1])
res = {"goals": {}}
try:
    bench = json.loads((out / "bench.json").read_text())
    fs = [c for c in bench["cases"] if c["backend"] == "warp" and c["system"] == "fs-cs" and c["num_envs"] == 4096]
    if fs:
        res["goals"]["fs-cs env steps/s at 4096 envs >= 200000"] = {"value": fs[0]["env_steps_per_s"],
                                                                    "met": fs[0]["env_steps_per_s"] >= 200_000}
        res["goals"]["fs-cs env / raw MJWarp rollout >= 0.70"] = {"value": fs[0]["env_over_raw"],
                                                                  "met": fs[0]["env_over_raw"] >= 0.70}
    ppo = bench.get("ppo") or {}
    if ppo.get("train_steps_per_s"):
        res["goals"]["PPO training env steps/s >= 100000"] = {"value": ppo["train_steps_per_s"],
                                                              "met": ppo["train_steps_per_s"] >= 100_000}
except (OSError, ValueError, KeyError) as e:
    res["bench_error"] = repr(e)
lines = (out / "time_to_skate.txt").read_text().splitlines() if (out / "time_to_skate.txt").exists() else []
final = next((json.loads(l) for l in reversed(lines) if l.startswith("{") and "reached" in l), None)
if final:
    t = final["reached_at_wall_clock_s"]
    res["goals"]["ss skate-straight reaches the open-loop gait's speed in < 60 s"] = {
        "value": t, "met": bool(final["reached"] and t < 60), "detail": final}
res["goals"]["full reproduction's MuJoCo-side parts < 15 min"] = {
    "value": None, "met": None, "detail": "not measured: does not fit one 10-minute call"}
(out / "results.json").write_text(json.dumps(res, indent=1))
print(json.dumps(res, indent=1))
EOF
log "done"
