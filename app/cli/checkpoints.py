"""Checkpoints of `pushlab run` and `pushlab train`, and ``--resume``, which continues from one.

A long run writes what it has finished to ``--out`` every ``--checkpoint-every`` rounds or
``--checkpoint-seconds`` seconds: ``rounds.csv``, ``injections.csv``, ``train``'s knowledge
base and ``summary.json`` with ``"complete": false`` and a ``"resume"`` record (the rounds'
unrounded rewards, which ``rounds.csv`` keeps to six decimals). A run killed, interrupted or
stopped by an error keeps those rounds.

``--resume`` continues such a run where its files leave it, as it began: its scenario, config
and ``--set`` overrides, seed, algorithm, planned rounds, knowledge base (``run --kb``) and
schedule (``--inject``) are the ones ``summary.json`` records, the files checked against their
SHA-256. Round r draws from ``round_seed(seed, r)`` and, in ``train``, starts from the tables,
tau and step count the rounds before it left (the knowledge base), all a round carries over,
so the resumed run ends with the rounds.csv of an uninterrupted one.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .outputs import INJECTIONS_FILE, KNOWLEDGE_FILE
from ..provenance import file_record
from ...core.errors import InputError
from ...core.files import FileError, read_limited
from ...robots.results import RoundRow, read_rounds

CHECKPOINT_EVERY = 10  # rounds
CHECKPOINT_SECONDS = 60.0
RESUME_KEY = "resume"  # summary.json's record of what --resume needs, while the run is unfinished
MAX_FILE = 1 << 30  # rounds.csv, summary.json, injections.csv: far above any run's


class CheckpointClock:
    """When a run writes a checkpoint: after the round that makes ``every`` rounds since the
    last one, or that ends ``seconds`` or more after it."""

    def __init__(self, every: int, seconds: float, clock: Callable[[], float] = time.monotonic):
        self.every = every
        self.seconds = seconds
        self.clock = clock
        self._rounds = 0
        self._since = clock()

    def round_finished(self) -> bool:
        """A round has finished: is a checkpoint due now?"""
        self._rounds += 1
        if self._rounds < self.every and self.clock() - self._since < self.seconds:
            return False
        self._rounds, self._since = 0, self.clock()
        return True


def resume_record(rows: list[RoundRow]) -> dict:
    """What summary.json holds for ``--resume`` while the run is unfinished."""
    return {RESUME_KEY: {"total_rewards": [row.total_reward for row in rows]}}


@dataclass(frozen=True)
class ResumePoint:
    """Where a resumed run starts: its settled arguments, the rounds and injections it has
    finished, and what summary.json records of it."""

    args: argparse.Namespace  # the command's, with the run's scenario, config, seed, rounds, ...
    rows: tuple[RoundRow, ...]
    injections: bytes  # the injections.csv of the finished rounds
    what_ran: dict
    resumed: tuple[int, ...]  # the rounds finished at each resume, this one last


def resume_point(args: argparse.Namespace, out: Path, command: str) -> ResumePoint:
    """The unfinished ``command`` run in ``out`` that ``args`` (with ``--resume``) continue, or
    the one-line reason it cannot: no such run, a complete one, another command's, damaged
    files, inputs changed since it began, or options that contradict it."""
    if args.force:
        raise InputError("--resume and --force: --resume continues the run in --out, --force starts it over; give one")
    if args.record is not None:
        raise InputError(f"--record {args.record}: not with --resume (the recording of the rounds before it was not kept); resume without --record")
    summary = _summary(out)
    if summary.get("command") != command:
        other = summary.get("command")
        raise InputError(f"--resume: {out} holds a `pushlab {other}` run; continue it with pushlab {other} --resume" if other in ("run", "train")
                         else f"--resume: {out}/summary.json is not the summary of a run or train that can be resumed")  # fmt: skip
    planned = summary["rounds_planned"]
    if summary.get("complete") is True:
        raise InputError(f"--resume: the run in {out} is complete ({planned} of {planned} rounds); nothing to continue (--force starts it over)")
    if RESUME_KEY not in summary:
        raise InputError(f"--resume: {out} holds no checkpoint to continue from")
    try:
        rows = read_rounds(_read(out / "rounds.csv"), summary[RESUME_KEY]["total_rewards"])
    except (ValueError, TypeError, KeyError) as err:
        raise InputError(f"--resume: {out}/rounds.csv does not match its summary.json ({err}); start over with --force") from None
    if len(rows) >= planned:
        raise InputError(f"--resume: {out}/summary.json says the run is unfinished, but its rounds.csv holds all {planned} rounds; start over with --force")
    if command == "train" and not (out / KNOWLEDGE_FILE).is_file():
        raise InputError(f"--resume: {out} holds no {KNOWLEDGE_FILE} to continue training from; start over with --force")
    settled = _settled(args, summary, out)
    what_ran = {key: summary[key] for key in WHAT_RAN_KEYS}
    return ResumePoint(settled, tuple(rows), _read(out / INJECTIONS_FILE), what_ran, (*summary.get("resumed", ()), len(rows)))


# What summary.json records of a run's inputs (``commands._what_ran``); --resume reads them back.
WHAT_RAN_KEYS = ("command", "scenario", "algorithm", "seed", "rounds_planned", "overrides", "schedule", "provenance")


def _summary(out: Path) -> dict:
    if not (out / "summary.json").exists():
        raise InputError(f"--resume: {out} holds no run to continue (no summary.json); start one without --resume")
    try:
        summary = json.loads(_read(out / "summary.json"))
        missing = [key for key in WHAT_RAN_KEYS if key not in summary]
    except (ValueError, TypeError):
        missing = ["a JSON object"]
    if missing:
        raise InputError(f"--resume: {out}/summary.json is not the summary of a run that can be resumed (no {missing[0]})")
    return summary


def _read(path: Path) -> bytes:
    try:
        return read_limited(path, MAX_FILE, "run's file")
    except FileError as err:
        raise InputError(f"--resume: {err}") from None


def _settled(args: argparse.Namespace, summary: dict, out: Path) -> argparse.Namespace:
    """``args`` with every input of the run as summary.json records it; an option given that
    says otherwise is refused. Files are the same when their bytes are (SHA-256)."""
    made = summary["provenance"]
    given = {
        "--rounds": (args.rounds, summary["rounds_planned"]), "--seed": (args.seed, summary["seed"]),
        "--algorithm": (args.algorithm, summary["algorithm"]),
    }  # fmt: skip
    for option, (value, recorded) in given.items():
        if value is not None and value != recorded:
            raise InputError(f"{option} {value}: the run in {out} has {recorded}; leave it out to continue that run, or start over with --force")
    if args.overrides and args.overrides != summary["overrides"]:
        recorded = " ".join(f"--set {o}" for o in summary["overrides"]) or "no --set"
        raise InputError(f"--set {args.overrides[0]}: the run in {out} was given {recorded}; leave --set out to continue it as it began")
    from ...robots.scenario import scenario_path

    from ...core.knowledge import knowledge_path
    from ...robots.injection import schedule_path

    config = _same_file("--config", args.config if args.config_given else None, str, made["config"], out)
    scenario = _same_file("--scenario", args.scenario, scenario_path, made["scenario"], out)
    knowledge = getattr(args, "kb", None)
    if knowledge is not None or made["knowledge"] is not None:
        knowledge = _same_file("--kb", knowledge, knowledge_path, made["knowledge"], out)
    schedule = args.inject
    if schedule is not None or summary["schedule"] is not None:
        schedule = _same_file("--inject", schedule, schedule_path, summary["schedule"], out)
    settled = {
        "config": config, "overrides": list(summary["overrides"]), "scenario": scenario, "rounds": summary["rounds_planned"],
        "seed": summary["seed"], "algorithm": summary["algorithm"], "inject": schedule,
    }  # fmt: skip
    if hasattr(args, "kb"):
        settled["kb"] = knowledge
    return argparse.Namespace(**{**vars(args), **settled})


def _same_file(option: str, given: str | None, where: Callable[[str], Path | str], recorded: dict | None, out: Path) -> str:
    """The file ``option`` names for the resumed run: ``given`` (None: not given; ``where``
    finds its file, a shipped one by name) or the one recorded, refused unless its bytes are
    those the run began with."""
    if recorded is None:
        raise InputError(f"{option} {given}: the run in {out} began without {option}; leave it out to continue that run")
    path = str(where(given)) if given is not None else recorded["path"]
    try:
        now = file_record(path)["sha256"]
    except FileError as err:
        raise InputError(f"--resume: the run's {option} file {err}; give {option} with where it is now") from None
    if now != recorded["sha256"]:
        if given is not None:
            raise InputError(f"{option} {given}: is not the file the run in {out} began with ({recorded['path']}); leave it out to continue that run")
        raise InputError(f"--resume: {path} has changed since the run in {out} began (its SHA-256 differs); put it back, or start over with --force")
    return path
