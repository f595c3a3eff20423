"""A run's ``progress.csv``: one row per iteration; a row a kill cut short is dropped on
read, and a resume truncates the file to the checkpoint it continues from."""
from __future__ import annotations

import csv
import io
from pathlib import Path

from skatesim.train.runs.rundir import atomic_write_bytes

CSV_FIELDS = ("iteration", "env_steps", "wall_clock_s", "mean_return", "mean_length", "success_rate",
              "fell_rate", "diverged_resets", "steps_per_s")


def read_csv_rows(path: Path) -> list[dict]:
    """Complete rows only: a line a kill cut short (no newline, or fields missing) is dropped."""
    if not path.is_file():
        return []
    lines = path.read_text().split("\n")
    complete = lines[:-1]  # the text after the last newline is a partial row (or empty)
    rows = []
    for r in csv.DictReader(complete):
        if None in r or any(r.get(f) is None for f in CSV_FIELDS):
            continue
        try:
            int(r["iteration"])
        except ValueError:
            continue
        rows.append(r)
    return rows


def truncate_csv(path: Path, last_iteration: int) -> None:
    rows = [r for r in read_csv_rows(path) if int(r["iteration"]) <= last_iteration]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write_bytes(path, buf.getvalue().encode())


def last_row(csv_path: Path) -> dict:
    rows = read_csv_rows(csv_path)
    if not rows:
        return {}

    def num(v):
        try:
            return int(v) if v.lstrip("-").isdigit() else float(v)
        except ValueError:
            return v
    return {k: num(v) for k, v in rows[-1].items()}
