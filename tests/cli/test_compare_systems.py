"""``skatesim compare-systems`` through the CLI's own parser class and error handling."""
from __future__ import annotations

import json

import pytest

from skatesim.cli import compare_systems
from skatesim.cli.common import SkateParser, run_one_line_errors


def _parser():
    p = SkateParser(prog="skatesim")
    compare_systems.register(p.add_subparsers(dest="command", required=True))
    return p


def test_compare_systems_prints_both_reports(capsys):
    p = _parser()
    args = p.parse_args(["compare-systems", "--b", "simple-derived", "--references", "chirp-phi", "--seconds", "0.4",
                         "--json"])
    assert run_one_line_errors(p, args) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["system"] for r in out["reports"]] == ["ss", "simple-derived"]
    assert out["reports"][1]["skates"][0]["axes"]["phi"]["rms_error"] > 0


def test_compare_systems_policy_references_on_fs_cs(capsys):
    p = _parser()
    args = p.parse_args(["compare-systems", "--references", "policy:straight_ss_mujoco_paper", "--seconds", "3",
                         "--json"])
    assert run_one_line_errors(p, args) == 0
    out = json.loads(capsys.readouterr().out)
    ss, fs = out["reports"]
    assert ss["system"] == "ss" and fs["system"] == "fs-cs"
    assert ss["seconds"] == 3.0
    assert ss["mean_body_vx"] > 0.5  # the ss policy's own references skate ss forward


def test_compare_systems_bad_references_is_one_line(capsys):
    p = _parser()
    args = p.parse_args(["compare-systems", "--references", "wobble"])
    with pytest.raises(SystemExit) as e:
        run_one_line_errors(p, args)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--references 'wobble'" in err[0]
