"""Shared fixtures: the engines every contract test runs on, the probe scenes
(sinusoid terrain, free ball) the backend and terrain tests build on, and the one
uninterrupted smoke reproduction the reproduction tests compare with.

The run's shape on pytest-xdist's workers is set here too: the slow tests start first (so no
worker is left with a long test at the end), and a costly session result is built by one
worker and read by all (:func:`built_once`)."""
import fcntl
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from skatesim.backends.engines import BACKENDS# noqa: E402
from skatesim.robots.probes import free_ball  # noqa: E402
from skatesim.terrain import sinusoid_heightfield  # noqa: E402

# One seed for the probe terrain: its phase is drawn from it (see sinusoid_heightfield).
TERRAIN_SEED = 3


@pytest.fixture(params=BACKENDS)
def backend_name(request) -> str:
    """Each engine in turn: a new backend joins every contract test by joining BACKENDS."""
    return request.param


@pytest.fixture
def sinusoid():
    """Builds the probe sinusoid terrain (seeded phase) at a given amplitude (m)."""
    def make(amplitude: float = 0.1, **kwargs):
        return sinusoid_heightfield(amplitude, seed=TERRAIN_SEED, **kwargs)
    return make


@pytest.fixture
def ball():
    """A free 1 kg sphere of radius 0.1 m (I = 0.004 kg m^2), the single-body probe."""
    return free_ball(mass=1.0, radius=0.1)


@pytest.fixture
def probe_xy():
    """Draws n (x, y) in the task region x in [-3, 9], y in [-5, 5], outside the robot's
    footprint at the origin (|x| < 1 and |y| < 1.2), where a downward ray would hit it."""
    def draw(n: int, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        pts = np.empty((0, 2))
        while len(pts) < n:
            cand = np.column_stack([rng.uniform(-3, 9, 4 * n), rng.uniform(-5, 5, 4 * n)])
            keep = (np.abs(cand[:, 0]) >= 1.0) | (np.abs(cand[:, 1]) >= 1.2)
            pts = np.vstack([pts, cand[keep]])
        return pts[:n]
    return draw


def pytest_collection_modifyitems(config, items):
    """Modules with slow tests first, each module's tests in their order (some build on the
    state the ones before left): xdist hands tests out in this order, so the long ones
    overlap at the start instead of one of them ending the run alone."""
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow)


def built_once(tmp_path_factory, name: str, build) -> "os.PathLike":
    """The folder ``build(folder)`` fills, built once per test run: the first xdist worker to
    ask builds it under a file lock, the others wait for it and read the same folder. Without
    xdist it is an ordinary session folder. Readers must not change it (copy it first)."""
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base  # the run's root, all workers
    folder, done = shared / name, shared / f"{name}.done"
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, also if build raises
        if not done.exists():
            build(folder)
            done.touch()
    return folder


@pytest.fixture(scope="session")
def smoke_reproduction(tmp_path_factory):
    """`skatesim reproduce --smoke` run once per test run, uninterrupted, in one process, one
    unit after another (both CPU engines): its folder. The tests that read it must not change
    it (copy it first); the reproduction's parts name their runs by absolute path, so a copy's
    finished parts still read the runs here."""
    from skatesim.train.experiments.reproduce import reproduce

    return built_once(tmp_path_factory, "smoke_reproduction", lambda out: reproduce(out, "smoke", jobs=1))


# Figures the physics tests measure (errors against the analytic answers and between
# engines), printed in the terminal summary of every run that recorded any.
_FIGURES = pytest.StashKey[dict]()


@pytest.fixture
def record_figure(request):
    """Records one measured figure, ``record_figure(name, value)``, for the terminal summary."""
    figures = request.config.stash.setdefault(_FIGURES, {})
    return figures.__setitem__


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Print the figures the tests of this run recorded, sorted by name."""
    figures = config.stash.get(_FIGURES, {})
    if figures:
        terminalreporter.section("figures measured by the physics tests")
        for name, value in sorted(figures.items()):
            terminalreporter.write_line(f"{name:60s} {value:.6g}")
