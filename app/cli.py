"""The `pushlab` command line.

Every command takes ``--config FILE`` (default ``assets/configs/paper.yaml``). Bad input
of any kind ends with one line on stderr and exit status 2; no traceback reaches the user.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from app.bench import run_bench
from core.knowledge import KnowledgeError
from core.qlearning import ALGORITHMS
from core.schema import ConfigError
from robots.config import DEFAULT_CONFIG, load_lab_config
from robots.rounds import RoundResult, run_rounds, write_results
from robots.scenario import load_scenario

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


def _check_config(args: argparse.Namespace) -> int:
    load_lab_config(args.file)
    print("ok")
    return 0


def _serve(args: argparse.Namespace) -> int:
    load_lab_config(args.config)
    print("pushlab serve: the browser console is not built yet; rounds run headless with `pushlab run` (see README).")
    return 0


def _run(args: argparse.Namespace) -> int:
    config = load_lab_config(args.config)
    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if (out / "rounds.csv").exists() and not args.force:
        raise UsageError(f"--out {out}: already holds results (rounds.csv); use --force to overwrite")
    if args.kb is not None and not Path(args.kb).is_file():
        raise UsageError(f"--kb {args.kb}: no such file")
    started = time.perf_counter()

    def progress(result: RoundResult) -> None:
        elapsed = time.perf_counter() - started
        done = result.round + 1
        eta = elapsed / done * (args.rounds - done)
        outcome = "goal" if result.success else "step cap"
        print(
            f"round {done}/{args.rounds}: {result.steps} steps ({outcome}), reward {result.total_reward:.1f}, "
            f"{elapsed:.0f} s elapsed, ETA {eta:.0f} s",
            file=sys.stderr,
        )

    results = run_rounds(
        config, scenario, rounds=args.rounds, seed=args.seed, algorithm=args.algorithm, knowledge=args.kb, on_round=progress
    )
    write_results(out, results, {"scenario": scenario.name, "algorithm": args.algorithm or config.learning.algorithm, "seed": args.seed})
    summary = json.loads((out / "summary.json").read_text())
    print(
        f"{summary['rounds']} rounds on {scenario.name}: success {summary['success_rate']:.0%}, "
        f"steps mean {summary['steps']['mean']:.0f} (median {summary['steps']['median']:.0f}); "
        f"results in {out}/rounds.csv and {out}/summary.json"
    )
    return 0


def _bench(args: argparse.Namespace) -> int:
    config = load_lab_config(args.config)
    figures = run_bench(config, load_scenario(args.scenario), seconds=args.seconds, seed=args.seed)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        for key, value in figures.items():
            print(f"{key:28s} {value:,.1f}" if isinstance(value, float) else f"{key:28s} {value}")
    return 0


def _number(kind: type, low: float, high: float, rule: str):
    """An argparse type: a number of ``kind`` within [low, high], or a one-line error."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {'a whole number' if kind is int else 'a number'}, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be {rule}, got {value:g}")
        return value

    return parse


_positive_int = _number(int, 1, 10**9, "at least 1")
_seed = _number(int, 0, 2**63 - 1, "in [0, 2^63)")
_seconds = _number(float, 0.1, 3600, "in [0.1, 3600]")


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

    run = commands.add_parser("run", parents=[common], help="run independent rounds of box-pushing, headless")
    run.add_argument("--scenario", required=True, metavar="NAME|FILE", help="a shipped scenario (e.g. paper-8b) or a file")
    run.add_argument("--rounds", type=_positive_int, default=1, metavar="N")
    run.add_argument("--seed", type=_seed, default=0, metavar="S")
    run.add_argument("--algorithm", choices=ALGORITHMS, help="default: the config's learning.algorithm")
    run.add_argument("--kb", metavar="FILE", help="knowledge base every round starts from (default: empty tables)")
    run.add_argument("--out", required=True, metavar="DIR", help="folder for rounds.csv and summary.json")
    run.add_argument("--force", action="store_true", help="overwrite results already in --out")
    run.set_defaults(run=_run)

    bench = commands.add_parser("bench", parents=[common], help="measure decision steps and physics frames per second")
    bench.add_argument("--json", action="store_true", help="print the figures as JSON")
    bench.add_argument("--scenario", default="paper-8b", metavar="NAME|FILE")
    bench.add_argument("--seconds", type=_seconds, default=10.0, help="time spent on each measurement (default: 10)")
    bench.add_argument("--seed", type=_seed, default=0, metavar="S")
    bench.set_defaults(run=_bench)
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
