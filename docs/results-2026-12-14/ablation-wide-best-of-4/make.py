"""Builds results.json, results.md and results.png of this directory (python make.py EVAL_DIR) with
../best_of_n.py: session 25's evaluations of the s + 3000 candidates (EVAL_DIR, laid out as best_of_n.py
says) on top of ../ablation-wide-best-of-3/results.json."""
import sys
from pathlib import Path

here = Path(__file__).resolve().parent
sys.path.insert(0, str(here.parent))
from best_of_n import make  # noqa: E402

make(here, here.parent / "ablation-wide-best-of-3", Path(sys.argv[1]), n=4, session="session 25")
