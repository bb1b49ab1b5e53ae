"""What every demo shares: how its main() ends the program."""

from __future__ import annotations

import sys


def run_main(main):
    """Run a demo's main(): bad input (ValueError: ModelError, FrameworkError, ...) is one
    line on stderr and exit code 2, with no traceback and nothing written; a main() that
    returns None exits with 1, anything else with 0."""
    try:
        sys.exit(0 if main() is not None else 1)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
