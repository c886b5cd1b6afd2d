"""``python -m ecu_emulator.cli`` runs the ``aseha`` command."""

import sys

from ecu_emulator.cli import main

sys.exit(main())
