"""What each `pushlab` command does (the options: ``app/cli/parser.py``), and ``main``.

Bad input of any kind ends with one line on stderr and exit status 2; no traceback reaches
the user. A command imports what it needs when it runs (the console viser, experiments
matplotlib, vision OpenCV), so that ``--help``, ``--version`` and the light commands start at once.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

from .checkpoints import CheckpointClock, ResumePoint, resume_point, resume_record
from .outputs import INJECTIONS_FILE, KNOWLEDGE_FILE, create_folder, output_file, results_folder
from .parser import DEFAULT_ROUNDS, DEFAULT_SEED, parse_args
from ..config import load_app_config
from ..console.access import MIN_TOKEN, needs_token, new_token
from ..progress import Progress
from ..provenance import file_record, provenance
from ...core.errors import InputError
from ...core.files import Content, FileError, open_regular, write_atomically
from ...robots.experiment import Protocol
from ...robots.results import RoundRow, write_results
from ...robots.rounds import RoundsPlan
from ...robots.scenario import known_scenarios, load_scenario, scenario_path
from ...robots.signals import raise_held, raise_when_safe

EXIT_USAGE = 2


def check_config(args: argparse.Namespace) -> int:
    """`pushlab check-config FILE`: ok, or the error."""
    load_app_config(args.file, args.overrides)
    print("ok")
    return 0


def list_scenarios(args: argparse.Namespace) -> int:
    """`pushlab scenarios`: the shipped scenarios, knowledge bases and injection schedules."""
    names = known_scenarios()
    width = max(map(len, names))
    for name in names:
        print(f"{name:{width}s}  {load_scenario(name).description}")
    from ...core.knowledge import known_knowledge_bases

    print("\nready-trained knowledge bases (--kb NAME), trained under the shipped paper.yaml:")
    for name in known_knowledge_bases():
        print(f"  {name}")
    from ...robots.injection import known_schedules, load_schedule

    print("\ninjection schedules (--inject NAME, experiment inject --schedule NAME):")
    for name in known_schedules():
        print(f"  {name}  {load_schedule(name).description}")
    return 0


def serve(args: argparse.Namespace) -> int:
    """`pushlab serve`: the browser console on a running lab (or two, side by side)."""
    config = load_app_config(args.config, args.overrides)
    scenario = load_scenario(args.scenario)
    knowledge = _knowledge_file(args.kb)
    token = _console_token(args)
    if args.compare and args.algorithm is not None:
        raise InputError("--algorithm: compare mode runs sequential and single side by side; leave it out with --compare")
    if args.compare and args.robots is not None:
        raise InputError("--robots: compare mode runs two simulated labs side by side; a lab has one set of robots")
    from ..console.compare import PairedRunner
    from ..console.runner import LabRunner
    from ..vision_loop import world_source

    options = {
        "scenario_name": args.scenario, "scenarios": tuple(dict.fromkeys([*known_scenarios(), args.scenario])), "seed": args.seed,
        "knowledge": knowledge, "knowledge_dir": Path(args.knowledge_dir), "world_source": world_source(config),
    }  # fmt: skip
    if args.compare:
        runner = _started(args, PairedRunner(config, scenario, **options))
        return _run_console(args, runner, token, f"{args.scenario}, sequential and single side by side, {runner.snapshot().mode}, seed {args.seed}{_pace(args)}")
    robots = _robots(args, scenario)
    try:
        if robots is not None:
            options.update(world_source=None, robots=robots)
        runner = _started(args, LabRunner(config, scenario, algorithm=args.algorithm, **options))
        where = f", {len(robots.drivers)} robots over the network" if robots is not None else ""
        return _run_console(args, runner, token, f"{args.scenario}, {runner.snapshot().algorithm}, {runner.snapshot().mode}, seed {args.seed}{where}{_pace(args)}")
    finally:
        if robots is not None:
            robots.close()


def _started(args: argparse.Namespace, runner):
    """``runner`` as ``--fast`` and ``--run`` ask: as fast as possible, running from the start.
    Its thread applies them before its first step, as it would a browser's presses."""
    from ..console import commands as cmd

    if args.fast:
        runner.submit(cmd.SetSpeed(None, None))
    if args.start_running:
        runner.submit(cmd.Run(None))
    return runner


def _pace(args: argparse.Namespace) -> str:
    """How the lab starts, for the console's address line."""
    from ..console.live import WATCHING_PACE

    speed = "as fast as possible" if args.fast else f"at {WATCHING_PACE:g} steps a second"
    return f", running {speed}" if args.start_running else (f", runs {speed}" if args.fast else "")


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
    from ..console.server import Console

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
        until_ctrl_c()
    except KeyboardInterrupt:
        print("console stopped", file=sys.stderr)
    finally:
        # A second Ctrl-C must not cut the shutdown short: the runner may be inside a physics frame.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        console.stop()
    return 0


def until_ctrl_c() -> None:
    """Sleep until Ctrl-C (KeyboardInterrupt), waking now and then: the kernel may hand SIGINT to
    a server thread, and a main thread asleep on a lock without a timeout would never raise it."""
    while True:
        time.sleep(0.25)


def _replay_in_console(args: argparse.Namespace) -> int:
    """``pushlab replay FILE`` without a file to write: the recording in the browser console."""
    from ..console.replay import Recording, ReplayRunner, replay_panel

    token = _console_token(args)
    recording = Recording(args.file)
    runner = ReplayRunner(recording)
    what = f"replay of {args.file}: {recording.rows:,} steps in {recording.rounds_in_words()} on {recording.scenario.name}, {recording.algorithm}"
    return _run_console(args, runner, token, what, make_panel=replay_panel)


def _knowledge_file(name_or_path: str | None) -> str | None:
    """The file ``--kb`` names, a shipped knowledge base by name or a path, if it is a regular
    file (no folder, pipe or device), else the reason."""
    from ...core.knowledge import knowledge_path, known_knowledge_bases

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


def run(args: argparse.Namespace) -> int:
    """`pushlab run`: independent rounds, each from ``--kb`` (or empty tables)."""
    return _play(args, continuous=False)


def train(args: argparse.Namespace) -> int:
    """`pushlab train`: continuous learning, ending in a knowledge base."""
    return _play(args, continuous=True)


def _play(args: argparse.Namespace, *, continuous: bool) -> int:
    """The rounds of ``run`` or, ``continuous``, of ``train``, played by one loop, with a
    checkpoint now and then, and written as results (also when interrupted); ``train`` writes
    the knowledge base too. With ``--resume``, the rest of the run in --out."""
    from ..vision_loop import world_source
    from ...core.knowledge import knowledge_content
    from ...robots.experiment import continuing
    from ...robots.injection import InjectionLog
    from ...robots.rounds import play_rounds
    from ...robots.simulation import Simulation

    command = "train" if continuous else "run"
    out = results_folder(args.out, args.force, resume=args.resume)
    point = resume_point(args, out, command) if args.resume else None
    args = point.args if point is not None else _with_defaults(args)
    config = load_app_config(args.config, args.overrides)
    scenario = load_scenario(args.scenario)
    knowledge = None if continuous else _knowledge_file(args.kb)
    algorithm, evaluated = _evaluated(config, scenario, knowledge, args.algorithm)
    schedule, recorder = _schedule(args.inject, args.rounds, config, scenario), _recorder(args)
    injections = InjectionLog() if point is None else _injections_so_far(point.injections, out)
    what_ran = _what_ran(args, command, scenario, algorithm, evaluated) if point is None else point.what_ran
    done = [] if point is None else list(point.rows)
    plan_config = config
    if point is not None and continuous:
        # The first resumed round takes up the tables, tau and step count the finished rounds left.
        plan_config, knowledge = continuing(config), out / KNOWLEDGE_FILE
    create_folder(out)
    robots = _robots(args, scenario)
    progress = Progress(command, args.rounds)
    progress.update(len(done), 0)
    rows, steps, learned = list(done), 0, None
    clock = CheckpointClock(args.checkpoint_every, args.checkpoint_seconds)
    written = False
    try:
        plan = RoundsPlan(
            plan_config, scenario, rounds=args.rounds - len(done), first=len(done), seed=args.seed, algorithm=algorithm, knowledge=knowledge,
            world_source=None if robots else world_source(config), schedule=schedule, injections=injections, recorder=recorder,
            plant=robots or Simulation.of_round,
        )  # fmt: skip
        for result, learner in play_rounds(plan, continuous=continuous):
            rows.append(RoundRow.of(result))
            steps += result.steps
            if continuous:  # the tables as this round left them: the next one goes on changing them
                learned = knowledge_content(learner, config.state, what_ran["provenance"])
            progress.update(len(rows), steps)
            if len(rows) < args.rounds and clock.round_finished():
                _checkpoint(out, rows, args.rounds, what_ran, _outputs(injections, learned), point)
    finally:
        progress.close()
        if robots is not None:
            robots.close()
        if len(rows) > len(done):
            written = _finish(
                out, rows, args.rounds, what_ran, _outputs(injections, learned), point, _recording(args, recorder, injections, what_ran, config, scenario),
                inferred=algorithm != (args.algorithm or config.learning.algorithm),
            )  # fmt: skip
    return 0 if written or len(rows) == len(done) else EXIT_USAGE


def _with_defaults(args: argparse.Namespace) -> argparse.Namespace:
    """``run``'s or ``train``'s arguments with the defaults of those left out (``--resume`` takes them from the run)."""
    if args.scenario is None:
        raise InputError(f"pushlab {args.command}: --scenario is required (unless --resume continues the run in --out)")
    rounds = DEFAULT_ROUNDS if args.rounds is None else args.rounds
    return argparse.Namespace(**{**vars(args), "rounds": rounds, "seed": DEFAULT_SEED if args.seed is None else args.seed})


def _injections_so_far(data: bytes, out: Path):
    """The injection log of the rounds a resumed run has finished, to go on from."""
    from ...robots.injection import InjectionLog

    try:
        return InjectionLog.of_csv(data)
    except (ValueError, UnicodeDecodeError) as err:
        raise InputError(f"--resume: {out / INJECTIONS_FILE} is not an injection log ({err}); start over with --force") from None


def _outputs(injections, learned: Content | None) -> dict[str, Content]:
    """What ``run`` and ``train`` write into --out beside rounds.csv and summary.json: the
    injection log and ``train``'s knowledge base (``learned``; last: it marks a folder as trained)."""
    return {INJECTIONS_FILE: injections.csv(), **({} if learned is None else {KNOWLEDGE_FILE: learned})}


def _checkpoint(out: Path, rows: list[RoundRow], planned: int, what_ran: dict, files: dict[str, Content], point: ResumePoint | None) -> None:
    """The rounds finished so far written to --out, to be resumed from; a checkpoint that
    cannot be written is said in a line and the run goes on (the next one may succeed)."""
    try:
        write_results(out, rows, _summary_extra(what_ran, rows, planned, point), files)
    except FileError as err:
        print(f"checkpoint not written, the run goes on: {err}", file=sys.stderr, flush=True)


def _summary_extra(what_ran: dict, rows: list[RoundRow], planned: int, point: ResumePoint | None) -> dict:
    """What summary.json holds besides the summary: what ran, whether it is complete, where it
    was resumed, and, while it is not complete, what ``--resume`` needs."""
    complete = len(rows) == planned
    resumed = {} if point is None else {"resumed": list(point.resumed)}
    return {**what_ran, "complete": complete, **resumed, **({} if complete else resume_record(rows))}


def _robots(args: argparse.Namespace, scenario):
    """The robots of ``--robots FILE``, connected (None without it: simulated here)."""
    if args.robots is None:
        return None
    from ..networked import connect_robots

    return connect_robots(args.robots, scenario)


def _schedule(name_or_file: str | None, rounds: int, config, scenario):
    """The schedule of ``--inject`` or ``--schedule``, checked against rounds 0 .. ``rounds`` - 1
    before they start (None: no file)."""
    if name_or_file is None:
        return None
    from ...robots.injection import load_schedule, schedule_path

    schedule = load_schedule(name_or_file)
    schedule.check(scenario, first=0, rounds=rounds, step_cap=config.rounds.step_cap, source=str(schedule_path(name_or_file)))
    return schedule


def _evaluated(config, scenario, knowledge: str | None, algorithm: str | None) -> tuple[str, dict | None]:
    """The algorithm the rounds run and the provenance record of the knowledge base they start
    from (None: none), once it is known to load into that algorithm's learner: a bad file fails
    here, before any output.

    Without ``algorithm`` (--algorithm) a knowledge base brings its own: the first of the
    config's and the others whose tables it holds, as ``serve`` finds it. One that holds
    another algorithm's tables than ``algorithm`` names is refused naming both."""
    chosen = algorithm or config.learning.algorithm
    if knowledge is None:
        return chosen, None
    from ...core.knowledge import KnowledgeError, fingerprint, meaning
    from ...core.qlearning import ALGORITHMS
    from ...robots.lab import Lab, round_seed

    refusals = {}
    for candidate in dict.fromkeys([chosen, *ALGORITHMS]):
        try:
            lab = Lab(config, scenario, round_seed(0, 0), algorithm=candidate, knowledge=knowledge)
        except KnowledgeError as refusal:
            refusals[candidate] = refusal
            continue
        if algorithm is not None and candidate != algorithm:
            raise InputError(f"--algorithm {algorithm}: {knowledge} holds {candidate}'s tables; give --algorithm {candidate}, or leave it out")
        return candidate, {**file_record(knowledge), "fingerprint": fingerprint(meaning(lab.learner, config.state))}
    raise refusals[chosen]  # it fits no algorithm: why it does not fit the one asked for


def _recorder(args: argparse.Namespace):
    """A recorder for ``--record FILE`` (None without it), once FILE is known to be writable
    where it is: a long run must not end in an error about its last file."""
    if args.record is None:
        return None
    output_file("--record", args.record)
    from ...robots.recording import Recorder

    return Recorder()


def _recording(args: argparse.Namespace, recorder, injections, what_ran: dict, config, scenario) -> tuple[Path, Content] | None:
    """The ``--record`` file (by its absolute path: it may lie outside --out) and what writes it; None without it."""
    if recorder is None:
        return None
    from ...core.schema import to_plain

    header = {"what_ran": what_ran, "config": to_plain(config), "scenario": to_plain(scenario)}
    return Path(args.record).resolve(), recorder.content(header, injections)


def _what_ran(args: argparse.Namespace, command: str, scenario, algorithm: str, knowledge: dict | None = None) -> dict:
    """What summary.json records of a run's inputs (``checkpoints.WHAT_RAN_KEYS``), enough to
    rerun it or to resume it; the overrides as given."""
    from ...robots.injection import schedule_path

    return {
        "command": command, "scenario": scenario.name, "algorithm": algorithm, "seed": args.seed, "rounds_planned": args.rounds,
        "overrides": list(args.overrides), "schedule": None if args.inject is None else file_record(schedule_path(args.inject)),
        "provenance": provenance(args.argv, args.config, scenario_path(args.scenario), knowledge),
    }  # fmt: skip


def _finish(out: Path, rows: list[RoundRow], planned: int, what_ran: dict, files: dict[str, Content], point: ResumePoint | None,
            recording: tuple[Path, Content] | None, *, inferred: bool) -> bool:  # fmt: skip
    """Write what finished (also when interrupted), each output on its own: the results with
    ``files`` (together, so that --out holds one run whole), then the ``--record`` file; one
    that cannot be written is said in a line and does not keep the other from being written.
    Says where the results (and knowledge base) are; True when all were written; ``inferred``:
    the algorithm is the knowledge base's."""
    written = True
    summary = None
    try:
        summary = write_results(out, rows, _summary_extra(what_ran, rows, planned, point), files)
    except FileError as err:
        print(f"error: {err}", file=sys.stderr)
        written = False
    if recording is not None:
        try:
            write_atomically(dict([recording]))
        except FileError as err:
            print(f"error: --record {err}", file=sys.stderr)
            written = False
    if summary is not None:
        complete = summary["complete"]
        algorithm = what_ran["algorithm"] + (" (the knowledge base's)" if inferred else "")
        print(
            f"{_counted(summary['rounds'], 'round')} on {what_ran['scenario']}, {algorithm}{'' if complete else f' (interrupted, of {planned})'}: "
            f"success {summary['success_rate']:.0%}, steps mean {summary['steps']['mean']:.0f} "
            f"(median {summary['steps']['median']:.0f}); results in {out}/rounds.csv and {out}/summary.json"
        )
        if KNOWLEDGE_FILE in files:
            print(f"knowledge base in {out / KNOWLEDGE_FILE}")
    return written


def _experiment_config(args: argparse.Namespace):
    config = load_app_config(args.config, args.overrides)
    if config.vision.in_loop:
        raise InputError(f"{args.config}: vision.in_loop is for run and train; experiments read the simulator's ground truth")
    return config


def experiment_paper(args: argparse.Namespace) -> int:
    """`pushlab experiment paper`: the paper's protocol, sequential against single."""
    from ..experiments.paper import run_experiment

    config = _experiment_config(args)
    scenario = load_scenario(args.scenario)
    out = results_folder(args.out, args.force)
    if args.address and args.backend != "ray":
        raise InputError("--address is for --backend ray")
    algorithms = ("sequential", "single") + (("team",) if args.team else ())
    protocol = Protocol().scaled(args.scale)
    create_folder(out)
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


def experiment_inject(args: argparse.Namespace) -> int:
    """`pushlab experiment inject`: adaptation to a schedule of injections."""
    from ..experiments.inject import run_adaptation
    from ..experiments.report import extra_steps_text
    from ...robots.injection import schedule_path

    config = _experiment_config(args)
    scenario = load_scenario(args.scenario)
    out = results_folder(args.out, args.force)
    schedule = _schedule(args.schedule, args.rounds, config, scenario)
    knowledge = _knowledge_file(args.kb)
    algorithm, evaluated = _evaluated(config, scenario, knowledge, args.algorithm)
    settings = {
        "scenario": scenario.name,
        "algorithm": algorithm,
        "schedule": {**file_record(schedule_path(args.schedule)), "description": schedule.description},
        "overrides": list(args.overrides),
        "tau_on_load": config.learning.tau_on_load,
        "provenance": provenance(args.argv, args.config, scenario_path(args.scenario), evaluated),
    }
    create_folder(out)
    results = run_adaptation(
        config, scenario, out, schedule=schedule, rounds=args.rounds, seeds=tuple(range(args.seeds)), knowledge=knowledge,
        algorithm=algorithm, workers=args.workers, settings=settings,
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


def bench(args: argparse.Namespace) -> int:
    """`pushlab bench`: decision steps and physics frames per second."""
    from ..bench import run_bench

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


def replay(args: argparse.Namespace) -> int:
    """`pushlab replay FILE`: in the console, or rendered as a GIF or an MP4."""
    if args.gif is None and args.mp4 is None:
        given = [option for option, value in (("--from", args.first), ("--to", args.last), ("--fps", args.fps)) if value is not None]
        if given:
            raise InputError(f"{given[0]}: is for --gif and --mp4; the console replays the whole recording")
        return _replay_in_console(args)
    fps = 10.0 if args.fps is None else args.fps
    gif = None if args.gif is None else output_file("--gif", args.gif, ".gif")
    mp4 = None if args.mp4 is None else output_file("--mp4", args.mp4, ".mp4")
    from ..replay_video import Replay, write_videos

    replay = Replay(args.file)
    last_row = replay.rows - 1
    first, last = args.first or 0, last_row if args.last is None else args.last
    for option, row in (("--from", first), ("--to", last)):
        if row > last_row:
            holds = f"{args.file} holds {replay.rows:,} steps, from row 0"
            raise InputError(f"{option} {row}: beyond the recording, whose last step is row {last_row:,} ({holds})")
    if first > last:
        raise InputError(f"--from {first} is after --to {last}")
    frames = write_videos(replay, range(first, last + 1), fps, gif=gif, mp4=mp4)
    files = " and ".join(str(path) for path in (gif, mp4) if path is not None)
    print(f"{frames} frames at {fps:g} fps, rows {first} to {last} ({replay.where(first)} to {replay.where(last)}): {files}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the command ``argv`` (default: the process's arguments) names; returns the exit status."""
    # SIGTERM ends the program through the normal exit path, so that files being written
    # (knowledge bases, results) are cleaned up rather than left half-written. Neither it nor
    # Ctrl-C may strike inside a physics callback, where the exception would be lost.
    signal.signal(signal.SIGTERM, lambda signum, frame: raise_when_safe(SystemExit(128 + signum)))
    signal.signal(signal.SIGINT, lambda signum, frame: raise_when_safe(KeyboardInterrupt()))
    try:
        try:
            args = parse_args(argv)
        except SystemExit:  # --help and --version print, then exit
            sys.stdout.flush()
            raise
        code = args.run(args)
        raise_held()  # a signal that came while pymunk was cleaning up after the last round
        sys.stdout.flush()  # a reader gone shows here, where it can be handled, not at the interpreter's exit
        return code
    except BrokenPipeError:
        # stdout's reader has gone (`pushlab scenarios | head -3`): it took what it wanted.
        # stdout is pointed at devnull, so that the interpreter's own flush at exit finds no
        # pipe to fail on. The commands' sockets handle their own broken pipes.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        # Interrupted once is enough: the exit status stays 130 even if the interrupt is run
        # again on the way out (a second Ctrl-C, or a library's signal handler chained in
        # front of Python's that passes one SIGINT on twice).
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - the promise is: no traceback reaches a user
        print(f"internal error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
