"""The ``fissure`` console script: the same command line as the Rust binary."""

from __future__ import annotations

import signal
import sys
from collections.abc import Sequence

from . import _core


def main(argv: Sequence[str] | None = None) -> int:
    """Runs ``fissure run|check|info ...`` (``argv`` without the program name; default ``sys.argv[1:]``) and
    returns its exit code: 0 success, 1 the run failed, 2 bad input."""
    args = list(sys.argv[1:] if argv is None else argv)
    sys.stdout.flush()
    sys.stderr.flush()
    return _core.cli(["fissure", *args])


def run() -> None:
    """Entry point of the ``fissure`` console script and of ``python -m fissure``."""
    # Ctrl-C ends the program as it ends the Rust binary: Python's own handler would only set a flag that
    # the compiled run loop never looks at.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.exit(main())
