"""A plain (non-editable) install carries every module under the same names."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = {"skatesim": "skatesim", "backends": "skatesim.backends", "robots": "skatesim.robots",
           "terrain": "skatesim.terrain", "train": "skatesim.train"}


def _modules() -> list[str]:
    mods = []
    for folder, pkg in FOLDERS.items():
        for f in sorted((ROOT / folder).rglob("*.py")):
            rel = f.relative_to(ROOT / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            mods.append(".".join([pkg, *parts]))
    return mods


def test_plain_install_imports_every_module(tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(ROOT)], check=True, capture_output=True, cwd=tmp_path)
    code = "import importlib, sys\n" + "".join(f"importlib.import_module({m!r})\n" for m in _modules()) + \
        "import skatesim; assert skatesim.__file__.startswith(sys.argv[1]), skatesim.__file__\n"
    res = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, cwd=tmp_path,
                         env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin", "MUJOCO_GL": "egl"})
    assert res.returncode == 0, res.stderr[-3000:]


# Folders outside the package map must not import as parts of skatesim, and no module may
# load twice under two names (a second copy's classes are different classes).
NOT_PACKAGES = ["skatesim.tests", "skatesim.benchmarks", "skatesim.docs", "skatesim.skatesim.description",
                "skatesim.skatesim"]


def test_only_mapped_folders_import_as_skatesim():
    code = ("import importlib\n"
            f"for name in {NOT_PACKAGES!r}:\n"
            "    try:\n"
            "        importlib.import_module(name)\n"
            "    except ImportError:\n"
            "        continue\n"
            "    raise SystemExit('imported ' + name)\n")
    # From the checkout root: what `python -m pytest` and the benchmarks see on sys.path.
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr[-2000:]


def test_envs_use_the_one_backend_base_class():
    import skatesim.backends.base as base
    from skatesim.envs.batch import SkateBatchEnv
    from skatesim.envs.config import EnvConfig

    env = SkateBatchEnv(EnvConfig(system="ss", num_envs=1))
    # the identity, not just the name: a second copy of the module would give a second Backend
    assert base.Backend in type(env.sim).__mro__
