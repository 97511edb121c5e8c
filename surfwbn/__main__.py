"""``python -m surfwbn``: the ``surfwbn`` command, for where the script is not on the path."""

import sys

from .cli import main

sys.exit(main())
