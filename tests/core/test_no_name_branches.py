"""No code branches on a system, task or backend name outside the registries and the CLI's
argument parsing: what differs between systems, tasks and engines is asked of the object
(``System``, ``Task``, the engine's registry entry and options), so adding one is a new
module and a registry line. The names come from the registries themselves."""
from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

from skatesim.backends.engines import ENGINES
from skatesim.systems import REGISTRY as SYSTEM_REGISTRY
from skatesim.tasks import TASKS

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("skatesim", "backends", "robots", "terrain", "train")
NAMES = frozenset(SYSTEM_REGISTRY) | frozenset(TASKS) | frozenset(ENGINES)
# where the names are defined: the registries (the CLI's parsers take their choices from them)
ALLOWED = ("skatesim/systems/", "skatesim/tasks/", "backends/engines.py", "backends/options.py")
# Temporary allow-list: comparisons still to be replaced, by file and the comparison as written,
# each with the replacement that removes it (empty: every comparison is asked of its owner).
TEMPORARY: dict[str, tuple[str, ...]] = {}


def _string(tok) -> str | None:
    if tok.type != tokenize.STRING:
        return None
    try:
        value = ast.literal_eval(tok.string)
    except (ValueError, SyntaxError):
        return None
    return value if isinstance(value, str) else None


def _iterates(toks, k: int) -> bool:
    """Whether the ``in`` at ``toks[k]`` is a for loop's (``for a, (b, c) in ...``), not a test."""
    j = k - 1
    while j >= 0 and (toks[j].type == tokenize.NAME or toks[j].string in (",", "(", ")", "[", "]")):
        if toks[j].string == "for":
            return True
        j -= 1
    return False


def _hits(source: str) -> list[int]:
    """Line numbers where a registry name is compared (==, !=), tested for membership in a
    literal collection (in, not in) or matched (case)."""
    toks = [t for t in tokenize.generate_tokens(io.StringIO(source).readline)
            if t.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.COMMENT, tokenize.INDENT, tokenize.DEDENT)]
    lines = set()
    for i, t in enumerate(toks):
        if _string(t) not in NAMES:
            continue
        before = toks[i - 1] if i else None
        after = toks[i + 1] if i + 1 < len(toks) else None
        if (before and before.string in ("==", "!=", "case")) or (after and after.string in ("==", "!=")):
            lines.add(t.start[0])
            continue
        depth, j = 0, i - 1  # inside a literal collection right after ``in``?
        while j >= 0:
            s = toks[j].string
            if s in (")", "]", "}"):
                depth += 1
            elif s in ("(", "[", "{"):
                if depth == 0:
                    if j and (toks[j - 1].string in ("==", "!=")
                              or toks[j - 1].string == "in" and not _iterates(toks, j - 1)):
                        lines.add(t.start[0])
                    break
                depth -= 1
            elif toks[j].type == tokenize.OP and s not in (",",) and depth == 0:
                break
            j -= 1
    return sorted(lines)


def test_the_scan_finds_the_comparisons_it_is_named_after():
    src = ('if cfg.system == "fs-js":\n    pass\nx = "warp" != b\ny = s in ("a", "ss")\n'
           'z = s not in ["mujoco"]\nmatch s:\n    case "skate-to-goal":\n        pass\n'
           'ok = {"ss": 1}["ss"]\nalso_ok = f(system="ss")\n# cfg.backend == "warp" in a comment\n'
           'for s in ("ss", "fs-cs"):\n    pass\nrows = [f(b) for b, c in ("mujoco", "warp")]\n'
           'w = 1 if b in ("warp",) else 2\nt = e[:1] != ("mujoco",)\n')
    assert _hits(src) == [1, 3, 4, 5, 7, 15, 16]


def test_no_system_task_or_backend_name_is_compared_outside_the_registries():
    found, seen = [], set()
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith(ALLOWED):
                continue
            source = path.read_text()
            text = source.splitlines()
            for line in _hits(source):
                allowed = [c for c in TEMPORARY.get(rel, ()) if c in text[line - 1]]
                seen.update((rel, c) for c in allowed)
                if not allowed:
                    found.append(f"{rel}:{line}: {text[line - 1].strip()}")
    assert not found, "name comparisons outside the registries (ask the System, Task or engine instead):\n" + \
        "\n".join(found)
    stale = sorted({(f, c) for f, cs in TEMPORARY.items() for c in cs} - seen)
    assert not stale, f"allow-list entries whose comparison is gone (remove them): {stale}"
