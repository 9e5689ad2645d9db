"""``python -m autopilot``: the autopilot daemon (same as ``auv-autopilot``)."""

import sys

from autopilot.daemon.cli import main

sys.exit(main())
