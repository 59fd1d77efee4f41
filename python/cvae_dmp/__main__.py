"""``python -m cvae_dmp`` and the ``cvae-dmp`` script: the command line, with Ctrl-C one line
and exit 130 from the first import on (``cvae_dmp.cli`` imports numpy and torch)."""

import sys


def main() -> int:
    """Import the command line and run it on ``sys.argv[1:]``: its exit status."""
    try:
        from cvae_dmp.cli import main as run
    except KeyboardInterrupt:
        print("cvae-dmp: interrupted", file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":
    sys.exit(main())
