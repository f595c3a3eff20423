"""Every command the documentation shows runs, and every flag it names exists.

The pages are README.md and docs/*.md. A fenced ``bash`` block is preceded by one of
two marks: ``<!-- runnable -->`` (this test runs it) or ``<!-- not-runnable: why -->``
(a GPU, a cluster address, a display, an installer or the main job itself). Each page's
runnable blocks run in order in one fresh directory, so a page can train a run and then
evaluate it. Fenced ``python`` blocks run too, each as its own script.

Commands run at smoke sizes: SMOKE below rewrites each full size to the smallest that
still does the same thing (one PPO iteration, one episode, two terrains, ...). The page
keeps the full size a user runs. ``skatesim`` lines run inside one Python process per
page (importing torch and the engines once); any other line runs in bash.
"""
from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUNNABLE = "<!-- runnable -->"
NOT_RUNNABLE = re.compile(r"<!-- not-runnable: (\S.*?) -->")
FENCE = re.compile(r"^```(\w*)\s*$")
RUN_TIMEOUT_S = 900  # every page and python block, in one process


@dataclass(frozen=True)
class Block:
    """One fenced code block of a page, with the mark above it."""
    page: Path
    line: int  # 1-based line of the opening fence
    lang: str
    text: str
    mark: str | None  # "runnable", "not-runnable", or None

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of ``page`` in order, each with the mark on the line above its fence."""
    lines = page.read_text().splitlines()
    found, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
        above = next((lines[j].strip() for j in range(i - 1, -1, -1) if lines[j].strip()), "")
        mark = "runnable" if above == RUNNABLE else "not-runnable" if NOT_RUNNABLE.fullmatch(above) else None
        found.append(Block(page, i + 1, m.group(1), "\n".join(lines[i + 1:end]), mark))
        i = end + 1
    return found


def commands(text: str) -> list[str]:
    """The command lines of a shell block: continuations joined, blank and comment lines dropped."""
    joined = re.sub(r"\\\n\s*", " ", text)
    return [ln.strip() for ln in joined.splitlines() if ln.strip() and not ln.strip().startswith("#")]


def _strip_comment(cmd: str) -> str:
    return re.sub(r"\s+#.*$", "", cmd)


def _ensure(cmd: str, flag: str, value: str) -> str:
    """``cmd`` with ``flag value`` set: replaced where given, appended otherwise."""
    if re.search(rf"(^|\s){re.escape(flag)}(\s|$)", cmd):
        return re.sub(rf"{re.escape(flag)}\s+\S+", f"{flag} {value}", cmd)
    return f"{cmd} {flag} {value}"


def _train(cmd: str) -> str:
    cmd = re.sub(r"checkpoints/model_\d+\.pt", "checkpoints/", cmd)  # the smoke run saves only its first
    if "--resume" in cmd:
        # extending a run: one iteration past the smoke run's one
        return re.sub(r"--steps\s+\d+", "--steps 4096", cmd)
    if "--backend warp" in cmd:
        return cmd  # the page's warp run is already test-sized
    if "--backend pybullet" in cmd:
        cmd = _ensure(cmd, "--num-envs", "8")  # building 64 PyBullet clients costs more than the iteration
    return _ensure(cmd, "--steps", "2048")  # one PPO iteration of the paper's 2048-step batch


def _first_seed(cmd: str) -> str:
    return re.sub(r"--seeds\s+(\d+)[\d,]*", r"--seeds \1", cmd)


def _first_knob_values(cmd: str) -> str:
    """A sweep over one value of each knob: a grid of one cell per engine and checkpoint."""
    return re.sub(r"(--(?:friction|amplitude|mass-scale|gain-scale))\s+(\S+)(?:\s+[\d.]+)+", r"\1 \2", cmd)


# subcommand (with its sub-subcommand) -> how a full-size line becomes a smoke-size one
SMOKE = {
    "train": _train,
    "openloop": lambda c: _ensure(c, "--steps", "100"),
    "reproduce": lambda c: _ensure(c, "--jobs", "1"),
    "eval": lambda c: _ensure(c, "--episodes", "1"),
    "terrain generate": lambda c: _ensure(c, "--count", "2"),
    "eval-checkpoints": lambda c: _ensure(_ensure(_ensure(c, "--every", "1"), "--episodes", "1"), "--jobs", "1"),
    "sweep": lambda c: _first_knob_values(_ensure(_ensure(c, "--episodes", "1"), "--jobs", "1")),
    "ablation": lambda c: " ".join([_first_seed(_ensure(_ensure(c, "--terrains", "2"), "--jobs", "1")),
                                    "--steps 2048 --num-envs 8 --episode-length 20"]),
    "pretrained check": lambda c: c if len(shlex.split(c)) > 3 else f"{c} straight_ss_mujoco_paper",
    "crosscheck": lambda c: _ensure(c, "--steps", "50"),
    "play": lambda c: _ensure(c, "--seconds", "0.2"),
}


def smoke(cmd: str) -> str:
    """``cmd`` at smoke size (see SMOKE); benchmark scripts with ``--help`` (they take minutes)."""
    cmd = _strip_comment(cmd)
    if cmd.startswith("python benchmarks/"):
        return f"{cmd.split()[0]} {cmd.split()[1]} --help"
    words = shlex.split(cmd) if cmd.startswith("skatesim ") else []
    for key in (" ".join(words[1:3]), " ".join(words[1:2])):
        if key in SMOKE:
            return SMOKE[key](cmd)
    return cmd


def runnable_pages() -> list[Path]:
    return [p for p in PAGES if any(b.mark == "runnable" for b in blocks(p))]


def test_every_shell_block_is_marked_runnable_or_says_why_not():
    unmarked = [b.where for p in PAGES for b in blocks(p) if b.lang in ("bash", "sh", "shell") and b.mark is None]
    assert not unmarked, f"shell blocks without {RUNNABLE} or <!-- not-runnable: why -->: {unmarked}"


def test_smoke_sizes_shrink_what_they_name():
    assert smoke("skatesim train --steps 1000000 --out runs/ss  # note") == "skatesim train --steps 2048 --out runs/ss"
    assert smoke("skatesim train --recipe staged --init-from runs/p --out r").endswith("--steps 2048")
    assert smoke("skatesim train --resume --steps 2000000 --out r") == "skatesim train --resume --steps 4096 --out r"
    assert smoke("skatesim eval --checkpoint r --episodes 20") == "skatesim eval --checkpoint r --episodes 1"
    assert smoke("skatesim train --backend pybullet --out r") == (
        "skatesim train --backend pybullet --out r --num-envs 8 --steps 2048")
    assert smoke("skatesim ablation --variants a,b --seeds 0,1,2 --terrains 100 --out d").startswith(
        "skatesim ablation --variants a,b --seeds 0 --terrains 2 --out d --jobs 1")
    assert smoke("python benchmarks/bench_ik.py   # x") == "python benchmarks/bench_ik.py --help"
    assert smoke("skatesim reproduce --smoke --out d") == "skatesim reproduce --smoke --out d --jobs 1"
    assert smoke("skatesim sweep --checkpoints c --friction 0.5 1.0 --mass-scale 0.8 1.2 --episodes 10 --out d") == (
        "skatesim sweep --checkpoints c --friction 0.5 --mass-scale 0.8 --episodes 1 --out d --jobs 1")


# Runs every page's commands and every python block in one Python process, so torch and
# the engines are imported once: jobs [{"id", "dir", "cmds"} or {"id", "dir", "code"}] in,
# one line of JSON per job out (each command's exit status and seconds; a job stops at
# its first failure).
DRIVER = r"""
import json, os, runpy, shlex, subprocess, sys, time, traceback

def run_command(cmd):
    words = shlex.split(cmd)
    script = words[0] == "python" and len(words) > 1 and words[1].endswith(".py")
    if not (words[0] == "skatesim" or script) or any(c in cmd for c in "|&;<>$"):
        return subprocess.run(["bash", "-o", "pipefail", "-c", cmd]).returncode
    try:
        if script:  # a benchmark script, in this process: its imports are the commands' own
            sys.argv = words[1:]
            runpy.run_path(words[1], run_name="__main__")
            return 0
        from skatesim.cli import main
        return main(words[1:])
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else 1

for job in json.load(sys.stdin):
    os.chdir(job["dir"])
    results = []
    for cmd in job.get("cmds", [None]):
        t0 = time.perf_counter()
        print(f"@@ {job['id']}: {cmd or 'python block'}", flush=True)
        try:
            rc = run_command(cmd) if cmd else exec(compile(job["code"], job["id"], "exec"), {"__name__": "__main__"})
        except BaseException:
            traceback.print_exc()
            rc = 1
        sys.stdout.flush(); sys.stderr.flush()
        results.append({"cmd": cmd, "rc": rc or 0, "s": round(time.perf_counter() - t0, 1)})
        if rc:
            break
    print("@@RESULTS@@ " + json.dumps({"id": job["id"], "results": results}), flush=True)
"""


def python_blocks() -> list[Block]:
    return [b for p in PAGES for b in blocks(p) if b.lang == "python" and b.mark != "not-runnable"]


@dataclass(frozen=True)
class Job:
    """What one page (its shell blocks) or one python block runs, and where."""
    id: str
    commands: tuple[str, ...] = ()
    code: str | None = None


def jobs() -> list[Job]:
    pages = [Job(str(p.relative_to(ROOT)), tuple(smoke(c) for b in blocks(p) if b.mark == "runnable"
                                                 for c in commands(b.text))) for p in runnable_pages()]
    return pages + [Job(b.where, code=b.text) for b in python_blocks()]


# `reproduce --smoke` is what the session's `smoke_reproduction` fixture runs (the reproduction
# tests share it); a page's `reproduce --smoke --out DIR` starts from a copy of it in DIR, so
# the command runs (and finds its parts done) without training the smoke preset again.
RESULTS = "docs/results-2026-12-14"
SMOKE_REPRODUCTION = re.compile(r"^skatesim reproduce --smoke .*--out (\S+)")


def run_jobs(todo: list[Job], root: Path, smoke_reproduction) -> dict[str, dict]:
    """Every job run once, each in its own fresh directory under ``root``:
    ``{id: {"results": [...], "log": str}}``. ``smoke_reproduction()`` gives the folder to copy."""
    specs = []
    for k, job in enumerate(todo):
        d = root / f"job{k}"
        d.mkdir()
        # benchmark scripts are named relative to the checkout; everything else writes into d
        (d / "benchmarks").symlink_to(ROOT / "benchmarks")
        for out in {m.group(1) for m in map(SMOKE_REPRODUCTION.match, job.commands) if m}:
            shutil.copytree(smoke_reproduction(), d / out)
        if any(RESULTS in c for c in job.commands):  # `skatesim report` rewrites the folder: a copy
            shutil.copytree(ROOT / RESULTS, d / RESULTS, ignore=shutil.ignore_patterns("__pycache__"))
        specs.append({"id": job.id, "dir": str(d), **({"cmds": list(job.commands)} if job.commands
                                                       else {"code": job.code})})
    env = {**os.environ, "PATH": f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ.get('PATH', '')}",
           "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", DRIVER], input=json.dumps(specs), cwd=root, env=env,
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    out = {}
    for chunk in proc.stdout.split("@@RESULTS@@ ")[1:]:
        line, _, _ = chunk.partition("\n")
        r = json.loads(line)
        out[r["id"]] = r
    log = proc.stdout + "\n--- stderr ---\n" + proc.stderr
    return {j.id: {**out.get(j.id, {"results": []}), "log": log, "stderr": proc.stderr} for j in todo}


def _failure(job: Job, run: dict) -> str | None:
    """What went wrong in ``job``'s run, with its output from there; None if every command passed."""
    results = run["results"]
    n = len(job.commands) or 1
    failed = [r for r in results if r["rc"]]
    if not failed and len(results) == n:
        return None
    log = run["log"]
    at = log.rfind(f"@@ {job.id}:")
    return (f"{job.id}: {failed or 'no result'} ({len(results)} of {n} ran)\n"
            f"output from there:\n{log[at:at + 3000] if at >= 0 else log[-3000:]}\n"
            f"stderr (every job's), its end:\n{run['stderr'][-3000:]}")


# Two shards, not one test per page: each shard's pages share one Python process (one import
# of torch and the engines), and the two shards run side by side on pytest-xdist's two workers.
SHARDS = 2


@pytest.mark.slow
@pytest.mark.parametrize("shard", range(SHARDS))
def test_every_documented_command_and_python_block_runs_at_smoke_size(tmp_path, request, shard):
    todo = jobs()[shard::SHARDS]  # read once: the pages may change while this runs
    assert todo and all(j.commands or j.code is not None for j in todo)
    runs = run_jobs(todo, tmp_path, lambda: request.getfixturevalue("smoke_reproduction"))
    failures = [f for j in todo if (f := _failure(j, runs[j.id]))]
    timings = [f"{r['s']:6.1f} s  {j.id}: {r['cmd'] or 'python block'}" for j in todo for r in runs[j.id]["results"]]
    print("\n".join(timings))  # shown with pytest -s or -rP
    assert not failures, "\n\n".join(failures) + "\n\ntimings:\n" + "\n".join(timings)


# ---- every `skatesim SUBCOMMAND --flag` the pages name is a flag of that subcommand ----

CODE_SPAN = re.compile(r"`([^`\n]+(?:\n[^`\n]+)?)`")
GROUPS = ("pretrained", "terrain")  # subcommands whose first word picks a sub-subcommand


HELP_DRIVER = r"""
import contextlib, io, json, sys
from skatesim.cli import main
out = {}
for words in json.load(sys.stdin):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            main([*words, "--help"])
        except SystemExit:
            pass
    out[" ".join(words)] = buf.getvalue()
print(json.dumps(out))
"""


def helps(commands: list[tuple[str, ...]]) -> dict[tuple[str, ...], str]:
    """``skatesim WORDS --help`` for each, from one Python process."""
    proc = subprocess.run([sys.executable, "-c", HELP_DRIVER], input=json.dumps([list(w) for w in commands]),
                          capture_output=True, text=True, timeout=300, check=True)
    text = json.loads(proc.stdout)
    return {w: text[" ".join(w)] for w in commands}


def subcommands() -> list[str]:
    text = helps([()])[()]
    block = text.split("positional arguments:", 1)[1].split("options:", 1)[0]
    return sorted(set(re.findall(r"^\s{4}([a-z][a-z-]+)\s", block, re.M)))


def named_commands(text: str, subs: list[str]) -> list[tuple[tuple[str, ...], set[str], str]]:
    """``(subcommand words, flags, where)`` for every ``skatesim SUB ...`` (or a code span
    starting with a subcommand) in ``text``: code blocks line by line, and code spans."""
    pieces = []
    for b_text in re.findall(r"^```\w*\n(.*?)^```", text, re.S | re.M):
        pieces += commands(b_text)
    prose = re.sub(r"^```\w*\n.*?^```", "", text, flags=re.S | re.M)
    pieces += [" ".join(s.split()) for s in CODE_SPAN.findall(prose)]
    found = []
    for piece in pieces:
        for part in re.split(r"&&|\|\||;|\|", _strip_comment(piece)):
            words = part.split()
            while words and words[0] != "skatesim" and words[0] not in subs:
                words = words[1:]
            if not words:
                continue
            if words[0] == "skatesim":
                words = words[1:]
            if not words or words[0] not in subs:
                continue
            sub = tuple(words[:2]) if words[0] in GROUPS and len(words) > 1 and not words[1].startswith("-") \
                else tuple(words[:1])
            flags = {w.split("=", 1)[0] for w in words if re.fullmatch(r"--[a-z][a-z0-9-]*(=.*)?", w)}
            if flags:
                found.append((sub, flags, part.strip()))
    return found


def test_every_flag_the_pages_name_exists():
    subs = subcommands()
    assert "train" in subs and "reproduce" in subs, subs
    named = [(sub, flags, f"{p.relative_to(ROOT)}: {where}")
             for p in PAGES for sub, flags, where in named_commands(p.read_text(), subs)]
    assert len(named) > 50, "the pages name fewer commands than expected: is the parser above still right?"
    known = {sub: set(re.findall(r"--[a-z][a-z0-9-]*", h))
             for sub, h in helps(sorted({sub for sub, _, _ in named})).items()}
    missing = [f"{where}: {sorted(flags - known[sub])}" for sub, flags, where in named if flags - known[sub]]
    assert not missing, "flags the documentation names that the CLI does not have:\n" + "\n".join(missing)


def test_the_flag_check_catches_a_flag_the_cli_lacks():
    named = named_commands("Run `skatesim sweep --workers 2 --out d` or\n```bash\nskatesim pretrained check x\n```\n",
                           ["sweep", "pretrained"])
    assert named == [(("sweep",), {"--workers", "--out"}, "skatesim sweep --workers 2 --out d")]
    assert "--workers" not in set(re.findall(r"--[a-z][a-z0-9-]*", helps([("sweep",)])[("sweep",)]))


if __name__ == "__main__":  # print what each page would run, at smoke size
    for p in runnable_pages():
        print(f"== {p.relative_to(ROOT)}")
        for b in blocks(p):
            if b.mark == "runnable":
                for c in commands(b.text):
                    print("  ", smoke(c))
