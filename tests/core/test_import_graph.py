"""The import graph of the installed package: no module imports itself through others.

Built with grimp (import-linter's graph) on a plain install made from a copy of the
checkout, as `scripts/lint_imports.sh` builds it for the layer contracts: the editable
install's folder mapping is invisible to grimp."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

# One xdist worker runs these tests, so their module fixtures (a plain install of the package) are built once.
pytestmark = pytest.mark.xdist_group("import_graph")

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("plain")
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, check=True).stdout.split(b"\0")
    src = tmp / "src"
    for f in filter(None, files):
        p = ROOT / f.decode()
        if p.is_file():
            (src / f.decode()).parent.mkdir(parents=True, exist_ok=True)
            (src / f.decode()).write_bytes(p.read_bytes())
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target",
                    str(tmp / "site"), str(src)], check=True, capture_output=True, cwd=tmp)
    code = ("import grimp, json\n"
            "g = grimp.build_graph('skatesim')\n"
            "print(json.dumps({m: sorted(g.find_modules_directly_imported_by(m)) for m in g.modules}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp,
                         env={**os.environ, "PYTHONPATH": str(tmp / "site")}).stdout
    import json

    return json.loads(out)


def strongly_connected(graph: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's components of more than one module (each is an import cycle)."""
    index, low, stack, on, comps = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph) + 100))
    for v in graph:
        if v not in index:
            visit(v)
    return comps


def test_the_cycle_finder_finds_a_cycle():
    assert strongly_connected({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == [["a", "b", "c"]]


def test_the_graph_holds_every_folder_of_the_package(graph):
    for pkg in ("skatesim.backends", "skatesim.robots", "skatesim.terrain", "skatesim.train.ppo", "skatesim.envs"):
        assert any(m == pkg or m.startswith(pkg + ".") for m in graph), pkg


def test_no_module_imports_itself_through_others(graph):
    assert strongly_connected(graph) == []
