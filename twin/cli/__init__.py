"""The ``twin`` command line: one module per subcommand.

Each module in ``SUBCOMMANDS`` exposes ``register(subparsers)``, which adds
its parser and sets ``func`` (a callable ``args -> int`` exit code) as the
parser default. Only this layer prints errors and picks exit codes:
bad input (``InputError``) → 2, a failed run (other ``TwinError``) → 1,
Ctrl-C → 130.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from twin.errors import InputError, TwinError

# A subcommand is listed here once its module exists.
SUBCOMMANDS = [
    "crosscheck",
    "diagnose",
    "thruster_curve",
    "dataset",
    "run",
    "tune",
    "compare",
    "sweep",
    "scenarios",
    "view",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twin",
        description="MuJoCo digital twin of a six-thruster AUV with thruster faults.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"twin.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except InputError as exc:
        print(f"twin {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except TwinError as exc:
        print(f"twin {args.command}: failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"twin {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
