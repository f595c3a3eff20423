"""A plain (non-editable) install carries every module under the same names."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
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
