"""``python -m stickslip``: the ``stickslip`` command."""

import sys

from stickslip.cli import main

sys.exit(main())
