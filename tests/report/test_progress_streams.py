"""Long commands report progress on stderr and keep stdout for their result: crosscheck
counts its checks, reproduce's lines go to stderr."""
from skatesim.crosscheck import run_crosscheck


def test_crosscheck_counts_its_checks_on_stderr(capsys):
    res = run_crosscheck(10, engines=("mujoco",))  # one engine: 2 masses, FK, terrain, fall, 2 gaits, slope
    out = capsys.readouterr()
    assert "[crosscheck] 8/8 checks" in out.err and out.out == ""
    assert res["passed"] and res["terrain_height_error_m"]["between_engines_m"] == 0.0  # no pair of engines
    run_crosscheck(10, engines=("mujoco",), quiet=True)
    assert capsys.readouterr().err == ""


def test_reproduce_lines_go_to_stderr(capsys):
    from skatesim.train.experiments.reproduce import _say

    _say("straight: 1 run")
    out = capsys.readouterr()
    assert (out.out, out.err) == ("", "[reproduce] straight: 1 run\n")
