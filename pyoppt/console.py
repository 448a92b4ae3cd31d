"""The ``pyoppt`` command's entry point. It imports the command line itself, so that a Ctrl-C
while the toolkit is still importing ends with a line, not Python's traceback."""

from __future__ import annotations

import sys


def main() -> int:
    try:
        from pyoppt.cli import main as cli_main
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return cli_main()
