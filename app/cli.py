"""The `pushlab` command line.

Every command takes ``--config FILE`` (default ``assets/configs/paper.yaml``). Bad input
of any kind ends with one line on stderr and exit status 2; no traceback reaches the user.
"""

from __future__ import annotations

import argparse
import signal
import sys

from core.knowledge import KnowledgeError
from core.schema import ConfigError
from robots.config import DEFAULT_CONFIG, load_lab_config

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


def _check_config(args: argparse.Namespace) -> int:
    load_lab_config(args.file)
    print("ok")
    return 0


def _serve(args: argparse.Namespace) -> int:
    load_lab_config(args.config)
    print("pushlab serve: the browser console is not built yet; the learning core is ready (see README).")
    return 0


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, like every other bad input
        raise UsageError(f"{self.prog}: {message}")


def _config_option(default) -> argparse.ArgumentParser:
    holder = _Parser(add_help=False)
    holder.add_argument("--config", default=default, metavar="FILE", help=f"config file (default: {DEFAULT_CONFIG.name})")
    return holder


def build_parser() -> argparse.ArgumentParser:
    # --config is accepted before and after the command; only the top level sets the default,
    # or a subcommand's default would overwrite a value given before the command.
    common = _config_option(argparse.SUPPRESS)
    parser = _Parser(
        prog="pushlab",
        description="PushLab: multi-robot cooperative box-pushing lab.",
        parents=[_config_option(str(DEFAULT_CONFIG))],
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    check = commands.add_parser("check-config", parents=[common], help="validate a config file: prints ok or the error")
    check.add_argument("file", metavar="FILE")
    check.set_defaults(run=_check_config)

    serve = commands.add_parser("serve", parents=[common], help="start the browser lab console")
    serve.set_defaults(run=_serve)
    return parser


def main(argv: list[str] | None = None) -> int:
    # SIGTERM ends the program through the normal exit path, so that files being written
    # (knowledge bases, results) are cleaned up rather than left half-written.
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    try:
        args = build_parser().parse_args(argv)
        return args.run(args)
    except (UsageError, ConfigError, KnowledgeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - the promise is: no traceback reaches a user
        print(f"internal error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
