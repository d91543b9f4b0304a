"""The `pushlab` command line's grammar: its commands and their options, the help they print
(every option's default, examples for every command) and the one-line errors of bad usage.

Every command takes ``--config FILE`` (default: the shipped ``paper.yaml``) and any number of
``--set KEY=VALUE`` overrides of it (e.g. ``--set learning.tau0=0.5``), before or after the
command. What a command does is its function in ``app/cli/commands.py``, imported when it runs.
"""

from __future__ import annotations

import argparse
import math
import sys

from .later import Later
from .checkpoints import CHECKPOINT_EVERY, CHECKPOINT_SECONDS
from .outputs import KNOWLEDGE_FILE
from .robots_parser import add_robot_commands
from .vision_parser import add_vision_commands
from ..console.access import MIN_TOKEN
from ..console.addresses import allowed_host, allowed_origin
from ..console.commands import MAX_SEED
from ..experiments.jobs import BACKENDS
from ..provenance import version
from ...core.errors import InputError
from ...core.qlearning import ALGORITHMS
from ...robots.config import DEFAULT_CONFIG
from ...robots.experiment import ABLATIONS


def _command(function: str) -> Later:
    """What a command does: ``function`` of ``app/cli/commands.py``, imported when the command runs."""
    return Later(f"{__package__}.commands", function)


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
_scale = _number(float, 1e-4, 10.0, "in [0.0001, 10]")
_port = _number(int, 0, 65535, "in [0, 65535] (0: any free port)")
_step_row = _number(int, 0, math.inf, "at least 0")  # a row beyond the recording is the command's to tell, knowing its last
_fps = _number(float, 0.1, 50.0, "in [0.1, 50]")  # browsers show GIF delays under 0.02 s as 0.1 s
_checkpoint_seconds = _number(float, 1.0, 86400.0, "in [1, 86400]")
_console_seed = _number(int, 0, MAX_SEED, "in [0, 2^53)")  # browsers hold numbers as doubles


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Ends each option's help with its default, unless the help says it already; examples
    (the epilog) keep their lines."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        unset = action.default is None or action.default is False or action.default == [] or action.default == argparse.SUPPRESS
        if "default" in text or unset or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, formatter_class=_HelpFormatter, **kwargs)

    def error(self, message: str):  # one line, exit 2, like every other bad input
        raise InputError(f"{self.prog}: {message}")


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


DEFAULT_ROUNDS, DEFAULT_SEED = 1, 0  # of run and train, when neither the command line nor --resume says
OVERRIDES_AFTER = "overrides_after"  # where --set given after the command is parsed to
OVERRIDES_BETWEEN = "overrides_between"  # ... and --set between `experiment` and its protocol


def _config_options(top_level: bool, after: str = OVERRIDES_AFTER) -> argparse.ArgumentParser:
    """--config and --set, for the top level (before the command) or for a command (after it).

    Only the top level sets defaults, or a command's default would overwrite a value given
    before the command. --set after the command goes to its own list (``after``), which
    ``parse_args`` appends to the one before: all apply, in command-line order.
    """
    # The top level's --config is None when not given (``parse_args`` puts in the shipped one), so
    # that `--resume` can tell a config given from the default.
    config, overrides = (None, []) if top_level else (argparse.SUPPRESS, argparse.SUPPRESS)
    holder = _Parser(add_help=False)
    holder.add_argument("--config", default=config, metavar="FILE", help=f"config file (default: the shipped {DEFAULT_CONFIG.name})")
    holder.add_argument(
        "--set", action="append", dest="overrides" if top_level else after, default=overrides, metavar="KEY=VALUE",
        help="override a config value, validated like the file (repeatable; e.g. --set learning.tau0=0.5; default: none)",
    )  # fmt: skip
    return holder


def _add_console_options(parser: argparse.ArgumentParser) -> None:
    """Where a console listens and who may reach and operate it (serve, replay)."""
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on; another than loopback opens the lab network and needs a token")
    parser.add_argument("--port", type=_port, default=8080, help="port to listen on (0: any free one)")
    parser.add_argument(
        "--token", help=f"operator token for --host other than loopback, at least {MIN_TOKEN} characters (default: a new one, printed)"
    )
    parser.add_argument(
        "--allow-host", action="append", default=[], type=allowed_host, metavar="NAME",
        help="another name browsers may reach the console by (repeatable; default: localhost, 127.0.0.1, [::1] and --host)",
    )  # fmt: skip
    parser.add_argument(
        "--allow-origin", action="append", default=[], type=allowed_origin, metavar="ORIGIN",
        help="another site whose pages may use the console, e.g. http://lab-pc:3000 (repeatable; default: the console's own only)",
    )  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    # --config and --set are accepted before and after the command (see _config_options).
    common = _config_options(top_level=False)
    parser = _Parser(
        prog="pushlab",
        description="PushLab: multi-robot cooperative box-pushing lab.",
        parents=[_config_options(top_level=True)],
        epilog=_examples("pushlab serve", "pushlab run --scenario paper-8b --rounds 10 --out runs/first"),
    )
    parser.add_argument("-V", "--version", action="version", version=f"pushlab {version()}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    check = commands.add_parser(
        "check-config", parents=[common], help="validate a config file: prints ok or the error",
        epilog=_examples("pushlab check-config my-lab.yaml", "pushlab check-config my-lab.yaml --set learning.tau0=0.5"),
    )  # fmt: skip
    check.add_argument("file", metavar="FILE")
    check.set_defaults(run=_command("check_config"))

    scenarios = commands.add_parser(
        "scenarios", parents=[common], help="list the shipped scenarios, one line each, and the ready-trained knowledge bases", epilog=_examples("pushlab scenarios")
    )
    scenarios.set_defaults(run=_command("list_scenarios"))

    serve = commands.add_parser(
        "serve", parents=[common], help="start the browser lab console",
        epilog=_examples("pushlab serve --kb paper-8b-sequential", "pushlab serve --compare --kb paper-8b-sequential --run --fast"),
    )  # fmt: skip
    serve.add_argument("--scenario", default="paper-8b", metavar="NAME|FILE", help="scenario to start with")
    serve.add_argument(
        "--kb", metavar="FILE|NAME",
        help="knowledge base to start from, in evaluate mode: a file, or a shipped one by name (pushlab scenarios lists them) "
        "(default: empty tables, in train mode)",
    )  # fmt: skip
    _add_console_options(serve)
    serve.add_argument("--seed", type=_console_seed, default=0, metavar="S", help="seed of the first round")
    serve.add_argument("--algorithm", choices=ALGORITHMS, help="default: the config's learning.algorithm")
    serve.add_argument(
        "--compare", action="store_true",
        help="compare mode: a sequential and a single lab side by side on the same scenario and seed, stepped together",
    )  # fmt: skip
    serve.add_argument("--knowledge-dir", default="knowledge", metavar="DIR", help="where the console saves and loads knowledge bases")
    serve.add_argument("--run", action="store_true", dest="start_running", help="start the lab running at once, for a screen left on (a demo, an open day)")
    serve.add_argument("--fast", action="store_true", help="run as fast as the machine can (default: 10 steps a second, to watch)")
    _add_robots_option(serve)
    serve.set_defaults(run=_command("serve"))

    # What `run` and `train` share: which rounds, of which algorithm.
    rounds = _Parser(add_help=False)
    # --scenario, --rounds and --seed are None when not given: --resume takes them from the run it continues.
    rounds.add_argument(
        "--scenario", metavar="NAME|FILE", help="a shipped scenario (see pushlab scenarios) or a file; required, but with --resume (default: the run's)"
    )
    rounds.add_argument("--rounds", type=_positive_int, metavar="N", help=f"how many rounds (default: {DEFAULT_ROUNDS}; with --resume: the run's)")
    rounds.add_argument(
        "--seed", type=_seed, metavar="S", help=f"seed of the first round; round k uses a seed derived from it (default: {DEFAULT_SEED}; with --resume: the run's)"
    )
    rounds.add_argument("--algorithm", choices=ALGORITHMS, help="default: the config's learning.algorithm")
    rounds.add_argument(
        "--record", metavar="FILE", help="also write every decision step to FILE (a recording, docs/injections.md#recordings) "
        "(default: none)",
    )  # fmt: skip
    rounds.add_argument(
        "--inject", metavar="FILE", help="a schedule of obstacle injections (YAML, docs/injections.md) carried out while the rounds run "
        "(default: none; random blocks and injections are logged in injections.csv either way)",
    )  # fmt: skip
    _add_robots_option(rounds)
    rounds.add_argument(
        "--resume", action="store_true",
        help="continue the unfinished run in --out (killed, interrupted or stopped) from its last checkpoint: the same scenario, "
        "config, seed and rounds; the rounds.csv it ends with is an uninterrupted run's (docs/commands.md#checkpoints-and---resume)",
    )  # fmt: skip
    rounds.add_argument(
        "--checkpoint-every", type=_positive_int, default=CHECKPOINT_EVERY, metavar="N",
        help="write the rounds finished so far to --out (summary.json with complete: false) every N rounds",
    )  # fmt: skip
    rounds.add_argument(
        "--checkpoint-seconds", type=_checkpoint_seconds, default=CHECKPOINT_SECONDS, metavar="S",
        help="also write one after the first round that ends S seconds or more after the last checkpoint",
    )  # fmt: skip

    run = commands.add_parser(
        "run", parents=[common, rounds], help="run independent rounds of box-pushing, headless",
        epilog=_examples(
            "pushlab run --scenario open --rounds 5 --out runs/open",
            "pushlab run --scenario paper-8b --rounds 20 --kb runs/trained/knowledge.npz --out runs/evaluated",
        ),
    )  # fmt: skip
    run.add_argument("--kb", metavar="FILE|NAME", help="knowledge base every round starts from: a file, or a shipped one by name (default: empty tables)")
    run.add_argument("--out", required=True, metavar="DIR", help="folder for rounds.csv, summary.json and injections.csv")
    run.add_argument("--force", action="store_true", help="overwrite results already in --out")
    run.set_defaults(run=_command("run"))

    train = commands.add_parser(
        "train", parents=[common, rounds], help="continuous learning over N rounds; saves the knowledge base",
        epilog=_examples(
            "pushlab train --scenario paper-8b --rounds 200 --out runs/trained",
            "pushlab train --out runs/trained --resume",
        ),
    )  # fmt: skip
    train.add_argument("--out", required=True, metavar="DIR", help=f"folder for {KNOWLEDGE_FILE}, rounds.csv, summary.json and injections.csv")
    train.add_argument("--force", action="store_true", help="overwrite a knowledge base already in --out")
    train.set_defaults(run=_command("train"))

    experiment = commands.add_parser(
        "experiment", parents=[_config_options(top_level=False, after=OVERRIDES_BETWEEN)], help="run an experiment protocol: paper (sequential against single-agent Q-learning) or inject (adaptation to an injection)",
        epilog=_examples("pushlab experiment paper --scale 0.1 --seeds 2 --out runs/quick", "pushlab experiment inject --schedule passage-narrowed --out runs/inject"),
    )  # fmt: skip
    protocols = experiment.add_subparsers(dest="protocol", required=True, metavar="PROTOCOL")
    paper = protocols.add_parser(
        "paper", parents=[common], help="500 untrained, 1000 training, 500 trained rounds per algorithm and seed",
        epilog=_examples(
            "pushlab experiment paper --scale 0.1 --seeds 2 --out runs/quick",
            "pushlab experiment paper --ablation rl-only --workers 2 --out runs/paper",
        ),
    )  # fmt: skip
    paper.add_argument("--out", required=True, metavar="DIR", help="folder for results.json, figures and report.md")
    paper.add_argument("--scenario", default="paper-8b", metavar="NAME|FILE", help="a shipped scenario or a file")
    paper.add_argument("--scale", type=_scale, default=1.0, metavar="F", help="every round count times F (0.1: a quick look)")
    paper.add_argument("--seeds", type=_positive_int, default=5, metavar="N", help="seeds 0 .. N-1")
    paper.add_argument("--workers", type=_positive_int, metavar="W", help="parallel jobs (default: 2; ray: the cluster's CPUs)")
    paper.add_argument("--backend", choices=BACKENDS, default="local", help="local processes or a Ray cluster")
    paper.add_argument("--address", metavar="ADDR", help="Ray cluster to join (default: start a local Ray)")
    paper.add_argument("--team", action="store_true", help="also run team Q-learning")
    paper.add_argument(
        "--ablation", choices=tuple(ABLATIONS),
        help="also run the protocol again with one thing changed (rl-only: every algorithm, the GA never executing; "
        "own-tables: sequential, with tables of each robot's own actions; default: none)",
    )  # fmt: skip
    paper.add_argument("--force", action="store_true", help="overwrite an experiment already in --out")
    paper.set_defaults(run=_command("experiment_paper"))

    inject = protocols.add_parser(
        "inject", parents=[common], help="adaptation: every round without and with a schedule of injections, untrained and (with --kb) trained",
        epilog=_examples(
            "pushlab experiment inject --schedule passage-narrowed --out runs/inject",
            "pushlab experiment inject --schedule passage-narrowed --kb paper-8b-sequential --rounds 10 --seeds 2 --out runs/adapt",
        ),
    )  # fmt: skip
    inject.add_argument("--scenario", default="paper-8b", metavar="NAME|FILE", help="a shipped scenario or a file")
    inject.add_argument(
        "--schedule", required=True, metavar="NAME|FILE",
        help="the injections (YAML, docs/injections.md), a file or a shipped one by name (passage-narrowed, for paper-8b); "
        "a round's injection step is the step of its first event",
    )  # fmt: skip
    inject.add_argument(
        "--kb", metavar="FILE|NAME",
        help="also run trained rounds, each from this knowledge base: a file, or a shipped one by name (default: untrained rounds only)",
    )  # fmt: skip
    inject.add_argument("--algorithm", choices=ALGORITHMS, help="default: the config's learning.algorithm")
    inject.add_argument("--rounds", type=_positive_int, default=20, metavar="N", help="rounds 0 .. N-1 per seed and condition, each run twice")
    inject.add_argument("--seeds", type=_positive_int, default=3, metavar="K", help="seeds 0 .. K-1")
    inject.add_argument("--workers", type=_positive_int, default=2, metavar="W", help="parallel jobs (local processes)")
    inject.add_argument("--out", required=True, metavar="DIR", help="folder for results.json, the figure, report.md and the rounds")
    inject.add_argument("--force", action="store_true", help="overwrite an experiment already in --out")
    inject.set_defaults(run=_command("experiment_inject"))

    bench = commands.add_parser(
        "bench", parents=[common], help="measure decision steps and physics frames per second",
        epilog=_examples("pushlab bench", "pushlab bench --json --seconds 4"),
    )  # fmt: skip
    bench.add_argument("--json", action="store_true", help="print the figures as JSON")
    bench.add_argument("--scenario", default="paper-8b", metavar="NAME|FILE", help="a shipped scenario or a file")
    bench.add_argument("--seconds", type=_seconds, default=10.0, help="time spent on each measurement")
    bench.add_argument("--seed", type=_seed, default=0, metavar="S", help="seed of the rounds measured")
    bench.set_defaults(run=_command("bench"))

    replay = commands.add_parser(
        "replay", help="play a recording back in the browser console, read-only, or render it as a GIF or an MP4",
        epilog=_examples("pushlab replay runs/first/recording.npz", "pushlab replay R.npz --gif first-steps.gif --to 199 --mp4 same.mp4"),
    )  # fmt: skip
    replay.add_argument("file", metavar="FILE", help="a recording: pushlab run/train --record FILE, or the console's Record button")
    replay.add_argument("--gif", metavar="OUT.gif", help="write a looping GIF to OUT.gif instead, one frame per decision step (default: none)")
    replay.add_argument("--mp4", metavar="OUT.mp4", help="write an MP4 video to OUT.mp4 instead (default: none)")
    replay.add_argument("--from", dest="first", type=_step_row, metavar="STEP", help="GIF, MP4: first step, a row of the recording, from 0 across all its rounds (default: 0)")
    replay.add_argument("--to", dest="last", type=_step_row, metavar="STEP", help="GIF, MP4: last step, included (default: the recording's last)")
    replay.add_argument("--fps", type=_fps, metavar="F", help="GIF, MP4: frames (decision steps) per second; a GIF's delays are whole hundredths of a second (default: 10)")
    _add_console_options(replay)
    replay.set_defaults(run=_command("replay"))

    add_vision_commands(commands, _examples)
    add_robot_commands(commands, _examples, common=common, port=_port, seed=_seed)
    return parser


def _add_robots_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robots", metavar="FILE", help="drive the robots of FILE (robots.yaml, docs/robot-protocol.md) over the network, watched by its camera, "
        "instead of simulating them (default: simulated here)",
    )  # fmt: skip


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line, with ``overrides``: the --set given before the command, then after it;
    and ``argv``, as given, for the provenance of what the command writes."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        parser.error(_unrecognized(parser, args, unknown))
    args.overrides = [*args.overrides, *vars(args).pop(OVERRIDES_BETWEEN, []), *vars(args).pop(OVERRIDES_AFTER, [])]
    args.argv = argv
    args.config_given = args.config is not None
    if args.config is None:
        args.config = str(DEFAULT_CONFIG)
    return args


def _unrecognized(parser: argparse.ArgumentParser, args: argparse.Namespace, unknown: list[str]) -> str:
    """What is wrong with the arguments no parser took: an option of another experiment
    protocol is named as such."""
    if args.command == "experiment":
        owners = _protocol_options(parser)
        for option in (u.split("=", 1)[0] for u in unknown):
            if option in owners and args.protocol not in owners[option]:
                return f"experiment {args.protocol}: {option} is an option of experiment {' and '.join(owners[option])} only"
    return f"unrecognized arguments: {' '.join(unknown)}"


def _protocol_options(parser: argparse.ArgumentParser) -> dict[str, list[str]]:
    """Option string -> the experiment protocols that take it."""
    found: dict[str, list[str]] = {}
    experiment = _subcommands(parser)["experiment"]
    for protocol, sub in _subcommands(experiment).items():
        for action in sub._actions:
            for option in action.option_strings:
                found.setdefault(option, []).append(protocol)
    return found


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)
