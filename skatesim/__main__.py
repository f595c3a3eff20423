"""``python -m skatesim``: the ``skatesim`` command."""
import sys

from skatesim.cli import main

if __name__ == "__main__":  # importing the module (tools, tests) runs nothing
    sys.exit(main())
