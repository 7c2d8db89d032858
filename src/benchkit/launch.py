"""The ``benchkit`` console script: the command line (``benchkit.cli``), which first says so on
stderr where the command will compile the simulator (``benchkit.jit_cache.announce``).

Python takes one to three seconds to load the command line's libraries (pandas, numba); the
notice comes before them, within a fraction of a second, so a first run never looks hung.
"""

from __future__ import annotations

import sys


def main() -> None:
    """Run the ``benchkit`` command line with ``sys.argv``, first saying on stderr when it will compile."""
    from benchkit.jit_cache import announce

    announce(sys.argv[1:])
    from benchkit.cli import app

    app(prog_name="benchkit")
