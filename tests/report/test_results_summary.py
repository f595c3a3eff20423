"""The results folders' tables and figures are generated from their committed JSON, not typed:
`skatesim report` on a copy of docs/results-2026-12-14 rewrites the summary (ablation-summary/), a
best-of-n folder and an ablation folder byte for byte, every ablation row is in the summary with its counts, and the report
quotes it."""
import json
import shutil
from pathlib import Path

import pytest
from skatesim.train.experiments.results_folders import DERIVED, FOLDERS, rebuild
from skatesim.train.experiments.results_summary import ABLATION_DIRS, BAR, ENGINES

from skatesim.cli import main

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results-2026-12-14"
SUMMARY = RESULTS / "ablation-summary"
# the summary, one best-of-n folder and one `skatesim ablation` folder (their md and png)
CHECKED = ("ablation-summary", "ablation-wide-best-of-4", "ablation-tight")


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    """A copy of the results directory after `skatesim report COPY --only ...`, and the files it wrote."""
    copy = tmp_path_factory.mktemp("results") / "results"
    shutil.copytree(RESULTS, copy, ignore=shutil.ignore_patterns("__pycache__"))
    for name in CHECKED:  # the generator must make them, not leave the copied ones in place
        for f in (copy / name).iterdir():
            if f.suffix in (".md", ".png") or f.name == "summary.json":
                f.unlink()
    assert main(["report", str(copy), "--only", *CHECKED]) == 0
    return copy


@pytest.mark.parametrize("name", ["ablation-summary/summary.json", "ablation-summary/summary.md",
                                  "ablation-summary/summary.png", "ablation-wide-best-of-4/results.md",
                                  "ablation-wide-best-of-4/results.png", "ablation-tight/ablation.md",
                                  "ablation-tight/ablation.png"])
def test_skatesim_report_rewrites_the_committed_files_byte_for_byte(regenerated, name):
    assert (regenerated / name).read_bytes() == (RESULTS / name).read_bytes()


def test_the_generator_leaves_the_data_it_reads_untouched(regenerated):
    for name in ("ablation-wide-best-of-4/results.json", *(f"{d}/ablation.json" for d in ABLATION_DIRS)):
        assert (regenerated / name).read_bytes() == (RESULTS / name).read_bytes(), name


def test_every_generated_folder_and_kept_data_file_is_in_the_results_directory():
    assert all((RESULTS / f.name).is_dir() for f in FOLDERS)
    assert all((RESULTS / name).is_file() for name in DERIVED)


def test_every_ablation_row_is_in_the_summary_with_its_counts():
    rows = json.loads((SUMMARY / "summary.json").read_text())["recipes"]
    for rel in ABLATION_DIRS:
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


def test_the_best_by_the_criterion_has_the_most_seeds_at_the_bar_in_every_engine():
    rows = json.loads((SUMMARY / "summary.json").read_text())["recipes"]
    full = [r for r in rows if r["seeds_at_bar_in_every_engine"] is not None]
    for r in full:  # the flag is recomputed from the counts, not trusted
        s = r["successes"]
        assert r["seeds_at_bar_in_every_engine"] == sum(all(s[e][i] >= BAR for e in ENGINES)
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


def test_a_missing_results_folder_is_named_in_one_line_and_nothing_is_written(tmp_path, capsys):
    (tmp_path / "ablation-wide-best-of-2").mkdir()
    with pytest.raises(FileNotFoundError, match="ablation-wide-best-of-2/results.json"):
        rebuild(tmp_path, ("ablation-wide-best-of-2",))
    with pytest.raises(SystemExit) as end:
        main(["report", str(tmp_path), "--only", "heldout-400"])
    assert end.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "heldout-400" in err[0] and err[0].startswith("skatesim report: error:")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ablation-wide-best-of-2"]


def test_a_folder_without_a_generator_is_refused_with_the_known_names(tmp_path, capsys):
    with pytest.raises(SystemExit) as end:
        main(["report", str(tmp_path), "--only", "ablation-nope"])
    assert end.value.code == 2
    err = capsys.readouterr().err
    assert "no generator for ablation-nope" in err and "ablation-summary" in err
