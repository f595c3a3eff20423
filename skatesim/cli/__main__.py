"""``python -m skatesim.cli``: the ``skatesim`` command, as ``python -m skatesim`` runs it."""
import sys

from skatesim.cli import main

if __name__ == "__main__":  # importing the module (tools, tests) runs nothing
    sys.exit(main())
