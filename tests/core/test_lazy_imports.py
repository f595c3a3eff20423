"""Internal imports sit at module top; the few made inside a function are on a short list, each
with its reason, so a new one (often a dodge around an import circle) cannot creep in unseen.

Scans every installed source folder (pyproject's package-dir) except skatesim/cli/, whose
subcommands import their library inside run() on purpose so that `skatesim --help` stays fast.
"""
import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

TORCH = "torch-backed module: importing this module (sweep's workers, the gait's evaluation) needs no torch"

# (file, enclosing function, imported module) -> why the import is made there
ALLOWED = {
    ("skatesim/__init__.py", "register_envs", "skatesim.envs.registration"):
        "Gymnasium is optional: registration is skipped when it cannot be imported",
    ("skatesim/envs/gym_env.py", "SkateEnv.render", "skatesim.backends.mujoco_render"):
        "pulls mujoco: importing or stepping the env loads no simulator, only rendering does",
    ("train/deploy/view.py", "view", "skatesim.backends.mujoco_compile"):
        "pulls mujoco, whose MUJOCO_GL view sets to glfw just before mujoco's first import",
    ("train/deploy/view.py", "view", "skatesim.backends.mujoco_render"):
        "pulls mujoco, whose MUJOCO_GL view sets to glfw just before mujoco's first import",
    ("train/evaluation/evaluate.py", "evaluate", "skatesim.envs.vec_env"): TORCH,
    ("train/evaluation/evaluate.py", "evaluate", "skatesim.train.ppo.policy"): TORCH,
    ("train/evaluation/evaluate.py", "evaluate", "skatesim.train.ppo.runner"): TORCH,
    ("train/evaluation/evaluate.py", "evaluate", "skatesim.train.runs.checkpoints"): TORCH,
    ("train/evaluation/evaluate.py", "_configs_for", "skatesim.train.runs.checkpoints"): TORCH,
    ("train/evaluation/sweep.py", "_read_bytes", "skatesim.train.runs.checkpoints"): TORCH,
    ("train/evaluation/sweep.py", "resolve_checkpoints", "skatesim.train.runs.checkpoints"): TORCH,
}


def source_files() -> list[Path]:
    folders = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"].values()
    return sorted({p for d in folders for p in (ROOT / d).rglob("*.py")
                   if not p.relative_to(ROOT).as_posix().startswith("skatesim/cli/")})


def function_level_imports(path: Path) -> list[tuple[str, str, int]]:
    """(enclosing function's qualified name, internal module, line) of each internal import made in a function."""
    found = []

    def walk(node, scope: list[str], in_function: bool):
        for child in ast.iter_child_nodes(node):
            if in_function and isinstance(child, ast.ImportFrom) and (
                    child.level > 0 or (child.module or "").split(".")[0] == "skatesim"):
                found.append((".".join(scope), "." * child.level + (child.module or ""), child.lineno))
            elif in_function and isinstance(child, ast.Import):
                found.extend((".".join(scope), a.name, child.lineno) for a in child.names
                             if a.name.split(".")[0] == "skatesim")
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                walk(child, scope + [child.name], in_function or not isinstance(child, ast.ClassDef))
            else:
                walk(child, scope, in_function or isinstance(child, ast.Lambda))

    walk(ast.parse(path.read_text(), str(path)), [], False)
    return found


def all_lazy_imports() -> list[tuple[str, str, str, int]]:
    return [(p.relative_to(ROOT).as_posix(), fn, mod, line)
            for p in source_files() for fn, mod, line in function_level_imports(p)]


def allowed(rel: str, fn: str, mod: str) -> bool:
    return (rel, fn, mod) in ALLOWED or (rel, "*", "*") in ALLOWED


def test_every_function_level_internal_import_is_on_the_documented_list():
    unlisted = [f"{rel}:{line} in {fn}(): {mod}" for rel, fn, mod, line in all_lazy_imports()
                if not allowed(rel, fn, mod)]
    assert not unlisted, ("internal imports inside functions: move them to the module's top, or (an optional "
                          "or heavy dependency loaded on purpose) add them to ALLOWED with the reason:\n  "
                          + "\n  ".join(unlisted))


def test_the_list_names_only_imports_that_are_still_there():
    seen = {(rel, fn, mod) for rel, fn, mod, _ in all_lazy_imports()}
    files = {rel for rel, _, _ in seen}
    stale = [key for key in ALLOWED if (key not in seen if key[1] != "*" else key[0] not in files)]
    assert not stale, f"ALLOWED entries for imports that are gone (remove them): {stale}"


def test_the_scan_sees_a_function_level_import_and_skips_a_module_level_one(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("from skatesim import arrays\n\nclass C:\n    def f(self):\n        from skatesim.rotations import rotate\n"
                 "        import numpy\n\ndef g():\n    h = lambda: 0\n    from . import x\n")
    assert function_level_imports(f) == [("C.f", "skatesim.rotations", 5), ("g", ".", 10)]
