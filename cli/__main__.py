"""``python -m stickslip.cli``: the ``stickslip`` command (MPI ranks are started this way)."""

import sys

from stickslip.cli import main

sys.exit(main())
