"""``python -m spacemod_mjx ...`` is the ``spacemod`` command, for where the
package is importable but its console script is not on PATH."""

import sys

from spacemod_mjx.cli import main

sys.exit(main())
