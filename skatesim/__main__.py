"""``python -m skatesim``: the ``skatesim`` command."""
import sys

from skatesim.cli import main

sys.exit(main())
