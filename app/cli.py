"""The `pushlab` command line.

Every command takes ``--config FILE`` (default: the shipped ``paper.yaml``) and any number of
``--set KEY=VALUE`` overrides of it (e.g. ``--set learning.tau0=0.5``). Bad input of any kind
ends with one line on stderr and exit status 2; no traceback reaches the user.

A command imports what it needs when it runs (the console viser, experiments matplotlib,
vision OpenCV), so that ``--help``, ``--version`` and the light commands start at once.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from .console.access import MIN_TOKEN, needs_token, new_token
from .console.addresses import allowed_host, allowed_origin
from .console.commands import MAX_SEED
from .config import load_app_config
from .jobs import BACKENDS
from .progress import Progress
from .provenance import file_record, provenance, version
from .vision_cli import add_vision_commands
from ..core.errors import InputError
from ..core.files import Content, FileError, open_regular
from ..core.qlearning import ALGORITHMS
from ..robots.config import DEFAULT_CONFIG
from ..robots.experiment import ABLATIONS, Protocol
from ..robots.rounds import RoundResult, write_results
from ..robots.scenario import known_scenarios, load_scenario, scenario_path
from ..robots.signals import raise_held, raise_when_safe

KNOWLEDGE_FILE = "knowledge.npz"
INJECTIONS_FILE = "injections.csv"

EXIT_USAGE = 2


def _check_config(args: argparse.Namespace) -> int:
    load_app_config(args.file, args.overrides)
    print("ok")
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    names = known_scenarios()
    width = max(map(len, names))
    for name in names:
        print(f"{name:{width}s}  {load_scenario(name).description}")
    from ..core.knowledge import known_knowledge_bases

    print("\nready-trained knowledge bases (--kb NAME), trained under the shipped paper.yaml:")
    for name in known_knowledge_bases():
        print(f"  {name}")
    from ..robots.injection import known_schedules, load_schedule

    print("\ninjection schedules (--inject NAME, experiment inject --schedule NAME):")
    for name in known_schedules():
        print(f"  {name}  {load_schedule(name).description}")
    return 0


def _serve(args: argparse.Namespace) -> int:
    config = load_app_config(args.config, args.overrides)
    scenario = load_scenario(args.scenario)
    knowledge = _knowledge_file(args.kb)
    token = _console_token(args)
    if args.compare and args.algorithm is not None:
        raise InputError("--algorithm: compare mode runs sequential and single side by side; leave it out with --compare")
    from .console.compare import PairedRunner
    from .console.runner import LabRunner
    from .vision_loop import world_source

    options = {
        "scenario_name": args.scenario, "scenarios": tuple(dict.fromkeys([*known_scenarios(), args.scenario])), "seed": args.seed,
        "knowledge": knowledge, "knowledge_dir": Path(args.knowledge_dir), "world_source": world_source(config),
    }  # fmt: skip
    runner = PairedRunner(config, scenario, **options) if args.compare else LabRunner(config, scenario, algorithm=args.algorithm, **options)
    labs = "sequential and single side by side" if args.compare else runner.algorithm
    return _run_console(args, runner, token, f"{args.scenario}, {labs}, {runner.mode}, seed {args.seed}")


def _console_token(args: argparse.Namespace) -> str | None:
    """The operator token a console on ``--host`` needs (None on loopback: everyone there operates)."""
    token = None
    if needs_token(args.host):
        token = args.token or new_token()
    elif args.token is not None:
        raise InputError("--token: only needed with a --host other than loopback (on 127.0.0.1 everyone here operates)")
    if token is not None and len(token) < MIN_TOKEN:
        raise InputError(f"--token: must be at least {MIN_TOKEN} characters, got {len(token)} (leave it out for a new random one)")
    return token


def _run_console(args: argparse.Namespace, runner, token: str | None, what: str, **console_options) -> int:
    """Serve ``runner`` in the console until Ctrl-C."""
    from .console.server import Console

    try:
        console = Console(
            runner, host=args.host, port=args.port, token=token, allow_hosts=tuple(args.allow_host), allow_origins=tuple(args.allow_origin),
            **console_options,
        )  # fmt: skip
    except OSError as error:  # the port is taken, or the host cannot be bound
        raise InputError(f"--host {args.host} --port {args.port}: {error}") from None
    try:
        console.start()
        if token is not None:
            print(f"operator token: {token}  (browsers without it can only watch)", flush=True)
        print(f"PushLab console: {console.url}  ({what}; Ctrl-C stops)", flush=True)
        threading.Event().wait()
    except KeyboardInterrupt:
        print("console stopped", file=sys.stderr)
    finally:
        # A second Ctrl-C must not cut the shutdown short: the runner may be inside a physics frame.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        console.stop()
    return 0


def _replay_in_console(args: argparse.Namespace) -> int:
    """``pushlab replay FILE`` without a file to write: the recording in the browser console."""
    from .console.replay import Recording, ReplayRunner, replay_panel

    token = _console_token(args)
    recording = Recording(args.file)
    runner = ReplayRunner(recording)
    what = f"replay of {args.file}: {recording.rows:,} steps in {len(recording.round_first)} rounds on {recording.scenario.name}, {recording.algorithm}"
    return _run_console(args, runner, token, what, make_panel=replay_panel)


def _results_folder(out: str, force: bool, marker: str, what: str) -> Path:
    """The --out folder, refused when it holds ``marker`` (results of ``what``) unless --force."""
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--out {folder}: exists and is not a folder")
    if (folder / marker).exists() and not force:
        raise InputError(f"--out {folder}: already holds {what} ({marker}); use --force to overwrite")
    return folder


def _create(folder: Path) -> None:
    """Create the --out folder once every input has been checked."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"--out {folder}: cannot be created ({err.strerror})") from None


def _knowledge_file(name_or_path: str | None) -> str | None:
    """The file ``--kb`` names, a shipped knowledge base by name or a path, if it is a regular
    file (no folder, pipe or device), else the reason."""
    from ..core.knowledge import knowledge_path, known_knowledge_bases

    if name_or_path is None:
        return None
    path = knowledge_path(name_or_path)
    if not path.exists() and not path.suffix:
        raise InputError(f"--kb {name_or_path}: no such file, nor a shipped knowledge base ({', '.join(known_knowledge_bases())})")
    try:
        open_regular(path).close()
    except FileError as err:
        raise InputError(f"--kb {err}") from None
    return str(path)


def _round_progress(label: str, rounds: int) -> tuple[Progress, Callable[[RoundResult], None]]:
    """A progress line and the callback that advances it by one finished round."""
    progress = Progress(label, rounds)
    done = {"rounds": 0, "steps": 0}

    def on_round(result: RoundResult) -> None:
        done["rounds"] += 1
        done["steps"] += result.steps
        progress.update(done["rounds"], done["steps"])

    return progress, on_round


def _run(args: argparse.Namespace) -> int:
    from .vision_loop import world_source
    from ..robots.injection import InjectionLog
    from ..robots.rounds import run_rounds

    config = load_app_config(args.config, args.overrides)
    scenario = load_scenario(args.scenario)
    out = _results_folder(args.out, args.force, "rounds.csv", "results")
    knowledge = _knowledge_file(args.kb)
    evaluated = _evaluated(config, scenario, knowledge, args.algorithm)
    schedule, injections, recorder = _schedule(args.inject, args.rounds, config, scenario), InjectionLog(), _recorder(args)
    what_ran = _what_ran(args, config, scenario, evaluated)
    _create(out)
    progress, on_round = _round_progress("run", args.rounds)
    results: list[RoundResult] = []
    try:
        run_rounds(
            config, scenario, rounds=args.rounds, seed=args.seed, algorithm=args.algorithm, knowledge=knowledge,
            on_round=lambda r: (results.append(r), on_round(r)), world_source=world_source(config),
            schedule=schedule, injections=injections, recorder=recorder,
        )  # fmt: skip
    finally:
        progress.close()
        _finish(out, results, args.rounds, what_ran, _logs(args, injections, recorder, what_ran, config, scenario))
    return 0


def _train(args: argparse.Namespace) -> int:
    from .vision_loop import world_source
    from ..core.knowledge import knowledge_content
    from ..robots.injection import InjectionLog
    from ..robots.rounds import train_rounds

    config = load_app_config(args.config, args.overrides)
    scenario = load_scenario(args.scenario)
    out = _results_folder(args.out, args.force, KNOWLEDGE_FILE, "a knowledge base")
    schedule, injections, recorder = _schedule(args.inject, args.rounds, config, scenario), InjectionLog(), _recorder(args)
    what_ran = _what_ran(args, config, scenario)
    _create(out)
    progress, on_round = _round_progress("train", args.rounds)
    results: list[RoundResult] = []
    learned = []

    def finished(result: RoundResult, learner) -> None:
        results.append(result)
        learned[:] = [learner]
        on_round(result)

    try:
        train_rounds(
            config, scenario, rounds=args.rounds, seed=args.seed, algorithm=args.algorithm, on_round=finished,
            world_source=world_source(config), schedule=schedule, injections=injections, recorder=recorder,
        )
    finally:
        progress.close()
        # Interrupted, the tables hold the finished rounds and what the last one had learned.
        made = what_ran["provenance"]
        knowledge = {KNOWLEDGE_FILE: knowledge_content(learned[0], config.state, made)} if learned else {}
        knowledge = {**_logs(args, injections, recorder, what_ran, config, scenario), **knowledge}  # the knowledge base last
        _finish(out, results, args.rounds, what_ran, knowledge)
    print(f"knowledge base in {out / KNOWLEDGE_FILE}")
    return 0


def _schedule(name_or_file: str | None, rounds: int, config, scenario):
    """The schedule of ``--inject`` or ``--schedule``, checked against rounds 0 .. ``rounds`` - 1
    before they start (None: no file)."""
    if name_or_file is None:
        return None
    from ..robots.injection import load_schedule, schedule_path

    schedule = load_schedule(name_or_file)
    schedule.check(scenario, first=0, rounds=rounds, step_cap=config.rounds.step_cap, source=str(schedule_path(name_or_file)))
    return schedule


def _evaluated(config, scenario, knowledge: str | None, algorithm: str | None) -> dict | None:
    """The provenance record of the knowledge base rounds start from (None: none), once it is
    known to load into this setup's learner: a bad file, or one learned by another algorithm,
    fails here, before any output."""
    if knowledge is None:
        return None
    from ..core.knowledge import fingerprint, meaning
    from ..robots.rounds import Lab, round_seed

    lab = Lab(config, scenario, round_seed(0, 0), algorithm=algorithm, knowledge=knowledge)
    return {**file_record(knowledge), "fingerprint": fingerprint(meaning(lab.maker.learner, config.state))}


def _recorder(args: argparse.Namespace):
    """A recorder for ``--record FILE`` (None without it), once FILE is known to be writable
    where it is: a long run must not end in an error about its last file."""
    if args.record is None:
        return None
    _output_file("--record", args.record)
    from ..robots.recording import Recorder

    return Recorder()


def _output_file(option: str, value: str, suffix: str | None = None) -> Path:
    """The file ``option`` names, once it can be written where it is (a folder that exists,
    not a folder itself, ending in ``suffix`` if given), checked before the work that fills it."""
    path = Path(value)
    if suffix is not None and path.suffix.lower() != suffix:
        raise InputError(f"{option} {path}: must end in {suffix}")
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder, not a file")
    if not path.resolve().parent.is_dir():
        raise InputError(f"{option} {path}: its folder {path.resolve().parent} does not exist")
    return path


def _logs(args: argparse.Namespace, injections, recorder, what_ran: dict, config, scenario) -> dict:
    """What ``run`` and ``train`` write besides the results, for ``_finish``: the injection
    log and the ``--record`` file (by its absolute path: it may lie outside --out)."""
    files = {INJECTIONS_FILE: injections.csv()}
    if recorder is not None:
        from ..core.schema import to_plain

        header = {"what_ran": what_ran, "config": to_plain(config), "scenario": to_plain(scenario)}
        files[Path(args.record).resolve()] = recorder.content(header, injections)
    return files


def _what_ran(args: argparse.Namespace, config, scenario, knowledge: dict | None = None) -> dict:
    """What summary.json records of a run's inputs; the overrides as given, to rerun it."""
    algorithm = args.algorithm or config.learning.algorithm
    return {
        "scenario": scenario.name, "algorithm": algorithm, "seed": args.seed, "overrides": list(args.overrides),
        "provenance": provenance(args.argv, args.config, scenario_path(args.scenario), knowledge),
    }  # fmt: skip


def _finish(out: Path, results: list[RoundResult], planned: int, extra: dict, files: dict[str, Content] | None = None) -> None:
    """Write what finished (also when interrupted), then ``files`` (name -> content, the
    knowledge base last), and say so."""
    if not results:
        return
    complete = len(results) == planned
    summary = write_results(out, results, {**extra, "complete": complete}, files)
    print(
        f"{summary['rounds']} rounds on {extra['scenario']}{'' if complete else f' (interrupted, of {planned})'}: "
        f"success {summary['success_rate']:.0%}, steps mean {summary['steps']['mean']:.0f} "
        f"(median {summary['steps']['median']:.0f}); results in {out}/rounds.csv and {out}/summary.json"
    )


def _experiment_config(args: argparse.Namespace):
    config = load_app_config(args.config, args.overrides)
    if config.vision.in_loop:
        raise InputError(f"{args.config}: vision.in_loop is for run and train; experiments read the simulator's ground truth")
    return config


def _experiment(args: argparse.Namespace) -> int:
    from .experiment import MARKER, run_experiment

    config = _experiment_config(args)
    scenario = load_scenario(args.scenario)
    out = _results_folder(args.out, args.force, MARKER, "another experiment")
    if args.address and args.backend != "ray":
        raise InputError("--address is for --backend ray")
    algorithms = ("sequential", "single") + (("team",) if args.team else ())
    protocol = Protocol().scaled(args.scale)
    _create(out)
    results = run_experiment(
        config, scenario, out, protocol=protocol, scale=args.scale, algorithms=algorithms, seeds=tuple(range(args.seeds)),
        backend=args.backend, workers=args.workers, address=args.address,
        ablations=(args.ablation,) if args.ablation else (), overrides=tuple(args.overrides),
        provenance=provenance(args.argv, args.config, scenario_path(args.scenario)),
    )  # fmt: skip
    trained, single = (_ratio_text(results["ratios"][key]) for key in ("trained_over_untrained", "single_over_sequential"))
    ablations = "".join(
        f", {name}: single / sequential {_ratio_text(ablation['ratios']['single_over_sequential'])}"
        for name, ablation in results["ablations"].items()
    )
    print(
        f"experiment on {scenario.name}, {args.seeds} seed{'s' if args.seeds > 1 else ''}, scale {args.scale:g}: "
        f"trained / untrained {trained}, single / sequential {single}{ablations}; "
        f"{results['elapsed_s']:.0f} s; results in {out}/results.json, report in {out}/report.md"
    )
    return 0


def _ratio_text(ratio: dict | None) -> str:
    return "n/a" if ratio is None else f"{ratio['value']:.2f}"


def _experiment_inject(args: argparse.Namespace) -> int:
    from .adaptation import run_adaptation
    from .experiment import MARKER
    from .report import extra_steps_text
    from ..robots.injection import schedule_path

    config = _experiment_config(args)
    scenario = load_scenario(args.scenario)
    out = _results_folder(args.out, args.force, MARKER, "another experiment")
    schedule = _schedule(args.schedule, args.rounds, config, scenario)
    knowledge = _knowledge_file(args.kb)
    evaluated = _evaluated(config, scenario, knowledge, args.algorithm)
    settings = {
        "scenario": scenario.name,
        "algorithm": args.algorithm or config.learning.algorithm,
        "schedule": {**file_record(schedule_path(args.schedule)), "description": schedule.description},
        "overrides": list(args.overrides),
        "tau_on_load": config.learning.tau_on_load,
        "provenance": provenance(args.argv, args.config, scenario_path(args.scenario), evaluated),
    }
    _create(out)
    results = run_adaptation(
        config, scenario, out, schedule=schedule, rounds=args.rounds, seeds=tuple(range(args.seeds)), knowledge=knowledge,
        algorithm=args.algorithm, workers=args.workers, settings=settings,
    )  # fmt: skip
    extra = ", ".join(
        f"{name} {extra_steps_text(found['overall']['extra_steps'])} over {_counted(found['overall']['measured'], 'pair')}"
        for name, found in results["conditions"].items()
    )
    print(
        f"inject experiment on {scenario.name}, {_counted(args.seeds, 'seed')} x {_counted(len(results['injected_rounds']), 'round')} "
        f"changed by the schedule: extra steps {extra}; {results['elapsed_s']:.0f} s; "
        f"results in {out}/results.json, report in {out}/report.md"
    )
    return 0


def _counted(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _bench(args: argparse.Namespace) -> int:
    from .bench import run_bench

    config = load_app_config(args.config, args.overrides)
    figures = run_bench(config, load_scenario(args.scenario), seconds=args.seconds, seed=args.seed)
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    for key, value in figures.items():
        if isinstance(value, dict):
            print(key)
            for part, figure in value.items():
                print(f"  {part:26s} {figure:,.4g}")
        else:
            print(f"{key:28s} {value:,.1f}" if isinstance(value, float) else f"{key:28s} {value}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    if args.gif is None and args.mp4 is None:
        given = [option for option, value in (("--from", args.first), ("--to", args.last), ("--fps", args.fps)) if value is not None]
        if given:
            raise InputError(f"{given[0]}: is for --gif and --mp4; the console replays the whole recording")
        return _replay_in_console(args)
    fps = 10.0 if args.fps is None else args.fps
    gif = None if args.gif is None else _output_file("--gif", args.gif, ".gif")
    mp4 = None if args.mp4 is None else _output_file("--mp4", args.mp4, ".mp4")
    from .replay_video import Replay, write_videos

    replay = Replay(args.file)
    last_row = replay.rows - 1
    first, last = args.first or 0, last_row if args.last is None else args.last
    for option, row in (("--from", first), ("--to", last)):
        if row > last_row:
            raise InputError(f"{option} {row}: {args.file} holds {replay.rows} steps, rows 0 to {last_row}")
    if first > last:
        raise InputError(f"--from {first} is after --to {last}")
    frames = write_videos(replay, range(first, last + 1), fps, gif=gif, mp4=mp4)
    files = " and ".join(str(path) for path in (gif, mp4) if path is not None)
    print(f"{frames} frames at {fps:g} fps, rows {first} to {last} ({replay.where(first)} to {replay.where(last)}): {files}")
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
_scale = _number(float, 1e-4, 10.0, "in [0.0001, 10]")
_port = _number(int, 0, 65535, "in [0, 65535] (0: any free port)")
_step_row = _number(int, 0, 2**31 - 1, "at least 0")
_fps = _number(float, 0.1, 50.0, "in [0.1, 50]")  # browsers show GIF delays under 0.02 s as 0.1 s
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


OVERRIDES_AFTER = "overrides_after"  # where --set given after the command is parsed to
OVERRIDES_BETWEEN = "overrides_between"  # ... and --set between `experiment` and its protocol


def _config_options(top_level: bool, after: str = OVERRIDES_AFTER) -> argparse.ArgumentParser:
    """--config and --set, for the top level (before the command) or for a command (after it).

    Only the top level sets defaults, or a command's default would overwrite a value given
    before the command. --set after the command goes to its own list (``after``), which
    ``parse_args`` appends to the one before: all apply, in command-line order.
    """
    config, overrides = (str(DEFAULT_CONFIG), []) if top_level else (argparse.SUPPRESS, argparse.SUPPRESS)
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
    check.set_defaults(run=_check_config)

    scenarios = commands.add_parser(
        "scenarios", parents=[common], help="list the shipped scenarios, one line each, and the ready-trained knowledge bases", epilog=_examples("pushlab scenarios")
    )
    scenarios.set_defaults(run=_scenarios)

    serve = commands.add_parser(
        "serve", parents=[common], help="start the browser lab console",
        epilog=_examples("pushlab serve --kb paper-8b-sequential", "pushlab serve --compare --kb paper-8b-sequential"),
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
    serve.set_defaults(run=_serve)

    # What `run` and `train` share: which rounds, of which algorithm.
    rounds = _Parser(add_help=False)
    rounds.add_argument("--scenario", required=True, metavar="NAME|FILE", help="a shipped scenario (see pushlab scenarios) or a file")
    rounds.add_argument("--rounds", type=_positive_int, default=1, metavar="N", help="how many rounds")
    rounds.add_argument("--seed", type=_seed, default=0, metavar="S", help="seed of the first round; round k uses a seed derived from it")
    rounds.add_argument("--algorithm", choices=ALGORITHMS, help="default: the config's learning.algorithm")
    rounds.add_argument(
        "--record", metavar="FILE", help="also write every decision step to FILE (a recording, docs/injections.md#recordings) "
        "(default: none)",
    )  # fmt: skip
    rounds.add_argument(
        "--inject", metavar="FILE", help="a schedule of obstacle injections (YAML, docs/injections.md) carried out while the rounds run "
        "(default: none; random blocks and injections are logged in injections.csv either way)",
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
    run.set_defaults(run=_run)

    train = commands.add_parser(
        "train", parents=[common, rounds], help="continuous learning over N rounds; saves the knowledge base",
        epilog=_examples(
            "pushlab train --scenario paper-8b --rounds 200 --out runs/trained",
            "pushlab train --scenario paper-8b --rounds 200 --algorithm single --out runs/single",
        ),
    )  # fmt: skip
    train.add_argument("--out", required=True, metavar="DIR", help=f"folder for {KNOWLEDGE_FILE}, rounds.csv, summary.json and injections.csv")
    train.add_argument("--force", action="store_true", help="overwrite a knowledge base already in --out")
    train.set_defaults(run=_train)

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
        help="also run every algorithm again with a part taken out (rl-only: the GA never executes; default: none)",
    )  # fmt: skip
    paper.add_argument("--force", action="store_true", help="overwrite an experiment already in --out")
    paper.set_defaults(run=_experiment)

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
    inject.set_defaults(run=_experiment_inject)

    bench = commands.add_parser(
        "bench", parents=[common], help="measure decision steps and physics frames per second",
        epilog=_examples("pushlab bench", "pushlab bench --json --seconds 4"),
    )  # fmt: skip
    bench.add_argument("--json", action="store_true", help="print the figures as JSON")
    bench.add_argument("--scenario", default="paper-8b", metavar="NAME|FILE", help="a shipped scenario or a file")
    bench.add_argument("--seconds", type=_seconds, default=10.0, help="time spent on each measurement")
    bench.add_argument("--seed", type=_seed, default=0, metavar="S", help="seed of the rounds measured")
    bench.set_defaults(run=_bench)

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
    replay.set_defaults(run=_replay)

    add_vision_commands(commands, _examples)
    return parser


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


def main(argv: list[str] | None = None) -> int:
    # SIGTERM ends the program through the normal exit path, so that files being written
    # (knowledge bases, results) are cleaned up rather than left half-written. Neither it nor
    # Ctrl-C may strike inside a physics callback, where the exception would be lost.
    signal.signal(signal.SIGTERM, lambda signum, frame: raise_when_safe(SystemExit(128 + signum)))
    signal.signal(signal.SIGINT, lambda signum, frame: raise_when_safe(KeyboardInterrupt()))
    try:
        args = parse_args(argv)
        code = args.run(args)
        raise_held()  # a signal that came while pymunk was cleaning up after the last round
        return code
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - the promise is: no traceback reaches a user
        print(f"internal error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
