"""The issue-18 summary (docs/results-2026-12-14/ablation-summary/) is generated from the results JSON, not typed:
regenerating it gives the committed files, every ablation row is in it with its counts, and the report quotes it."""
import importlib.util
import json
from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results-2026-12-14"
SUMMARY = RESULTS / "ablation-summary"


@pytest.fixture(scope="module")
def make():
    spec = importlib.util.spec_from_file_location("ablation_summary_make", SUMMARY / "make.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def regenerated(make, tmp_path_factory):
    out = tmp_path_factory.mktemp("summary")
    make.main(out)
    return out


@pytest.mark.parametrize("name", ["summary.json", "summary.md"])
def test_the_committed_summary_is_what_make_py_writes_from_the_results(regenerated, name):
    assert (regenerated / name).read_text() == (SUMMARY / name).read_text()


def test_every_ablation_row_is_in_the_summary_with_its_counts(make):
    rows = json.loads((SUMMARY / "summary.json").read_text())["recipes"]
    for rel in make.ABLATION_DIRS:
        d = json.loads((RESULTS / rel / "ablation.json").read_text())
        trained_in = d["config"]["backends"][0]
        for r in d["rows"]:
            matches = [s for s in rows if s["recipe"].split(" (trained in")[0] == r["variant"]
                       and s["trained_in"] == trained_in and s["seeds"] == r["seeds"]
                       and s["successes"][trained_in] == r["stochastic"]["per_seed"]
                       and s["successes"]["deterministic"] == r["deterministic"]["per_seed"]]
            assert len(matches) == 1, (rel, r["variant"])
            for engine, cell in (r.get("other_engines") or {}).items():
                assert matches[0]["successes"][engine] == cell["per_seed"], (rel, r["variant"], engine)


def test_the_best_by_the_criterion_has_the_most_seeds_at_the_bar_in_every_engine(make):
    rows = json.loads((SUMMARY / "summary.json").read_text())["recipes"]
    full = [r for r in rows if r["seeds_at_bar_in_every_engine"] is not None]
    for r in full:  # the flag is recomputed from the counts, not trusted
        s = r["successes"]
        assert r["seeds_at_bar_in_every_engine"] == sum(all(s[e][i] >= make.BAR for e in make.ENGINES)
                                                        for i in range(len(r["seeds"])))
    most = max(r["seeds_at_bar_in_every_engine"] for r in full)
    line = next(x for x in (SUMMARY / "summary.md").read_text().splitlines() if x.startswith("Best by"))
    named = line.split("`")[1]
    assert any(r["recipe"] == named and r["seeds_at_bar_in_every_engine"] == most for r in full)


def test_the_report_quotes_the_summary_table_verbatim():
    blocks = (SUMMARY / "summary.md").read_text().split("\n\n")
    tables = [b.strip() for b in blocks if b.startswith("| ")]
    assert len(tables) == 2  # every recipe, then the best recipe's seed 1 trained again
    best = next(b for b in blocks if b.startswith("Best by"))
    report = (RESULTS / "report.md").read_text()
    for t in tables + [best]:
        assert t in report


def test_a_missing_results_directory_is_named_not_a_traceback(make):
    with pytest.raises(SystemExit, match="ablation-not-made"):
        make._load("ablation-not-made", "ablation.json")
