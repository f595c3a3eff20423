"""``skatesim sweep --jobs 1`` evaluates its cells in this process, without starting Ray."""
import json
import sys

from skatesim.cli import main


def test_sweep_with_one_job_runs_its_cells_here_without_ray(tmp_path, capsys):
    assert main(["sweep", "--checkpoints", "pretrained:straight_ss_mujoco_paper", "--engines", "mujoco",
                 "--friction", "1.0", "--episodes", "1", "--jobs", "1", "--out", str(tmp_path)]) == 0
    ray = sys.modules.get("ray")
    assert ray is None or not ray.is_initialized()
    [cell] = json.loads((tmp_path / "sweep.json").read_text())
    assert (cell["knob"], cell["value"], cell["evaluated_on"]) == ("friction", 1.0, "mujoco")
    assert cell["metrics"]["episodes"] == 1 and cell["metrics"]["mean_forward_speed_mps"] > 1.0
    assert capsys.readouterr().out.startswith("1 cells (0 failed")
