"""``python -m robot_tt``: the same as the ``robot-tt`` command."""

import sys

from robot_tt.app.cli import main

sys.exit(main())
