"""Independent units of work as Ray tasks: the job boundary of ``reproduce`` and ``sweep``.

A *unit* is one training run or one evaluation shard (a policy x engine x knob
value x terrain slice). Each unit is a Ray task that declares what it holds
(:func:`unit_resources`: MuJoCo its rollout threads, PyBullet one CPU, Warp a GPU),
so that units never oversubscribe a node. Everything inside a unit stays in one
process: PPO updates, stepping a batch (MuJoCo's threads, PyBullet's
``WorkerBatch``), one evaluation's episodes.

Ray starts locally inside the command (``ray.init()`` on this machine's cores)
unless ``address`` (or ``RAY_ADDRESS``) names a running cluster. Units get their
inputs as values (checkpoint bytes, terrain sets, configs; large ones put in the
object store once) and return values: no shared filesystem is assumed, and the
driver alone writes the run directory. A unit whose worker or node dies is
resubmitted by Ray (``RETRIES``); a unit that raises is not retried (the same
inputs fail the same way) and comes back as an :class:`Outcome` with its error.
"""
from __future__ import annotations

import io
import os
import shutil
import sys
import tarfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from skatesim.backends.engines import ENGINES, engine
from skatesim.progress import format_eta

RETRIES = 3  # resubmissions of a unit whose worker process or node was lost


@dataclass(frozen=True)
class Unit:
    """One independent piece of work: ``fn(*args)`` holding ``num_cpus`` CPUs and ``num_gpus`` GPUs."""

    label: str
    fn: Callable
    args: tuple = ()
    num_cpus: float = 1.0
    num_gpus: float = 0.0
    # expected work, relative to the other units: Ray gets the costliest first, so that no
    # node sits idle at the end while another finishes a long unit submitted last
    cost: float = 1.0


@dataclass(frozen=True)
class Outcome:
    """What a unit gave back: its value, or the error that stopped it (after Ray's retries)."""

    label: str
    value: Any = None
    error: str | None = None


# one env step's cost per engine, relative to MuJoCo (the engine registry's step_cost): only
# the units' order uses it
ENGINE_STEP_COST = {name: e.step_cost for name, e in ENGINES.items()}


def unit_resources(backend: str, threads: int = 1) -> dict:
    """What a unit stepping ``backend`` holds (the engine registry says): MuJoCo its rollout
    threads, PyBullet one CPU, Warp one CPU and a GPU."""
    e = engine(backend)
    cpus = max(int(threads), 1) if e.unit_cpus == "threads" else 1
    return {"num_cpus": cpus, "num_gpus": e.unit_gpus}


def fitted_resources(units: list[Unit], nodes: list[dict]) -> list[tuple[float, float]]:
    """(num_cpus, num_gpus) each unit asks Ray for on a cluster of ``nodes`` (``ray.nodes()``):
    what it declares, cut to what the largest live node has. Ray waits forever for a task no
    node can hold, so a Warp unit on a cluster without GPUs runs on Warp's CPU device instead
    (its Warp device defaults to the preferred one), and a unit wanting more threads than any
    node has gets that node's CPUs; both are said on stderr."""
    live = [n.get("Resources", {}) for n in nodes if n.get("Alive")]
    max_cpus = max((r.get("CPU", 0.0) for r in live), default=0.0)
    max_gpus = max((r.get("GPU", 0.0) for r in live), default=0.0)
    out = [(min(u.num_cpus, max_cpus) if max_cpus else u.num_cpus, u.num_gpus if u.num_gpus <= max_gpus else 0.0)
           for u in units]
    no_gpu = sum(u.num_gpus > 0 and g == 0 for u, (_, g) in zip(units, out))
    cut = sum(c < u.num_cpus for u, (c, _) in zip(units, out))
    if no_gpu:
        print(f"[jobs] no node has a GPU: {no_gpu} Warp unit(s) run on Warp's CPU device", file=sys.stderr, flush=True)
    if cut:
        print(f"[jobs] {cut} unit(s) asked for more CPUs than any node has ({max_cpus:g}): they get {max_cpus:g}",
              file=sys.stderr, flush=True)
    return out


def submission_order(units: list[Unit]) -> list[int]:
    """Indices of ``units``, costliest first (ties in the order given): the order Ray gets them."""
    return sorted(range(len(units)), key=lambda i: -units[i].cost)


def _error_text(e: BaseException) -> str:
    cause = getattr(e, "cause", None)  # a RayTaskError carries the unit's own exception
    e = cause if isinstance(cause, BaseException) else e
    return f"{type(e).__name__}: {e}"


def _call(fn, *args):
    return fn(*args)


class JobRunner:
    """Runs units on Ray (a local instance by default, a cluster with ``address``),
    or one after another in this process (``in_process``: no Ray at all)."""

    def __init__(self, address: str | None = None, num_cpus: int | None = None, in_process: bool = False,
                 what: str = "units"):
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self.num_cpus = num_cpus
        self.in_process = in_process
        self.what = what
        self.startup_s = 0.0
        self._started = False
        self._remote = None

    @classmethod
    def for_jobs(cls, jobs: int | None, address: str | None = None, what: str = "units") -> "JobRunner":
        """The commands' ``--jobs``: that many units at once on Ray (None: one per core); ``jobs == 1``
        with no cluster named (``address`` or RAY_ADDRESS) runs them here, one after another, without Ray."""
        runner = cls(address=address, num_cpus=jobs, what=what)
        runner.in_process = jobs == 1 and runner.address is None
        return runner

    def start(self) -> "JobRunner":
        """Join the cluster, or start a local Ray instance (reused when this process already has one);
        ``put`` and ``run`` call it, so a command that runs nothing starts nothing."""
        if self.in_process or self._remote is not None:
            return self
        import ray

        if not ray.is_initialized():
            t0 = time.perf_counter()
            # "local": a fresh instance here, even when another Ray runs on this machine
            kw = {"address": self.address} if self.address else {"address": "local", "num_cpus": self.num_cpus}
            ray.init(include_dashboard=False, logging_level="WARNING", **kw)
            self.startup_s = time.perf_counter() - t0
            self._started = True
        self._remote = ray.remote(_call)
        return self

    def close(self) -> None:
        """Stop the local Ray instance this runner started (a cluster keeps running)."""
        if self._started:
            import ray

            ray.shutdown()
            self._started = False
        self._remote = None

    def __enter__(self) -> "JobRunner":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def put(self, value):
        """A handle to ``value`` for units' arguments: an object-store ref on Ray, the value itself in process."""
        if self.in_process:
            return value
        import ray

        self.start()
        return ray.put(value)

    def run(self, units: list[Unit], on_result: Callable[[int, Outcome], None] | None = None,
            raise_errors: bool = True, progress: Callable[[int, float], str] | None = None) -> list[Outcome]:
        """Every unit's outcome, in the order given (on Ray, submitted costliest first).
        ``on_result(i, outcome)`` sees each as it
        finishes (the driver writes results there); ``raise_errors`` raises the first error
        instead; progress (done / total, ETA) goes to stderr."""
        outcomes: list[Outcome | None] = [None] * len(units)
        t0 = time.perf_counter()

        def finished(i: int, outcome: Outcome) -> None:
            if raise_errors and outcome.error is not None:
                raise RuntimeError(f"{outcome.label} failed: {outcome.error}")
            outcomes[i] = outcome
            if on_result is not None:
                on_result(i, outcome)
            done = sum(o is not None for o in outcomes)
            elapsed = time.perf_counter() - t0
            eta = elapsed / done * (len(units) - done)
            line = progress(done, eta) if progress else f"{done}/{len(units)} {self.what} done, ETA {format_eta(eta)}"
            print(f"[jobs] {line}", file=sys.stderr, flush=True)

        if self.in_process:
            for i, u in enumerate(units):
                try:
                    out = Outcome(u.label, u.fn(*u.args))
                except Exception as e:  # noqa: BLE001 - a unit's failure is data (a row with its error)
                    out = Outcome(u.label, error=_error_text(e))
                finished(i, out)
            return outcomes
        import ray

        self.start()
        fit = fitted_resources(units, ray.nodes())
        refs = {}
        for i in submission_order(units):
            u = units[i]
            cpus, gpus = fit[i]
            # SPREAD: units are alike and independent, so fill every node rather than the local one first
            ref = self._remote.options(num_cpus=cpus, num_gpus=gpus, max_retries=RETRIES,
                                       retry_exceptions=False, scheduling_strategy="SPREAD",
                                       name=u.label[:100]).remote(u.fn, *u.args)
            refs[ref] = i
        pending = list(refs)
        while pending:  # many at a time: one wait per finished unit is slow for 10,000s of units
            ready, pending = ray.wait(pending, num_returns=min(len(pending), 256), timeout=0.5)
            for ref in ready:
                i = refs[ref]
                try:
                    out = Outcome(units[i].label, ray.get(ref))
                except Exception as e:  # noqa: BLE001 - task errors and lost workers beyond the retries
                    out = Outcome(units[i].label, error=_error_text(e))
                finished(i, out)
        return outcomes


# -- directories as values: a unit returns its run directory, the driver writes it ------------
def pack_dir(directory) -> bytes:
    """A directory's files as one gzipped tar, names relative to it."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(str(directory), arcname=".")
    return buf.getvalue()


def unpack_dir(data: bytes, directory) -> None:
    """Put a packed directory at ``directory``, replacing what is there in one rename."""
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = directory.with_name(f".{directory.name}.tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        if hasattr(tarfile, "data_filter"):  # Python >= 3.11.4 (Debian 12's 3.11.2 has no filters)
            tar.extractall(tmp, filter="data")
        else:  # the same refusal by hand: no absolute paths, no "..", no links
            for m in tar.getmembers():
                if m.name.startswith("/") or ".." in Path(m.name).parts or m.issym() or m.islnk():
                    raise ValueError(f"packed run directory holds an unsafe member '{m.name}'")
            tar.extractall(tmp)
    old = directory.with_name(f".{directory.name}.old{os.getpid()}")
    if directory.exists():
        os.replace(directory, old)
    os.replace(tmp, directory)
    shutil.rmtree(old, ignore_errors=True)
