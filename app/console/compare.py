"""Compare mode: sequential and single Q-learning side by side, on the same scenario and seed.

One runner drives two labs from its thread: every step steps both, and every command an
operator gives is carried out in the first lab and then, if it was accepted there, in the
second, before the next step. So an obstacle dropped in one is dropped in both at the same
step: the same count of steps since the start (their rounds end apart, sequential's being
shorter, so it is not the same step of a round). A command the second lab refuses is told
as such; random blocks, where the scenario has them, are each lab's own.

Knowledge bases: loading a ready-trained demo loads its pair (``paper-8b-sequential`` into
the sequential lab, ``paper-8b-single`` into the single one); a file of one algorithm is
refused by the other lab. Saving writes one file per lab, ``<name>-<algorithm>.npz``, both
checked before either is written (an existing one is replaced only when the operator
confirms it, ``overwrite``), and the reply names both.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from . import commands as cmd
from .live import LiveLab
from .overwrite import FileExists, refuse_existing
from .owner import Reply
from .runner import LabRunner
from .session import start_time
from .snapshot import Snapshot
from ...core.knowledge import SHIPPED, knowledge_path, known_knowledge_bases

COMPARED = ("sequential", "single")


class PairedLabs:
    """The sequential lab, carrying the single lab along as ``partner``: a ``LiveLab`` to the
    runner (``stepping``, ``advance``, ``apply``, ``snapshots``, ...), whose snapshots are both labs'."""

    def __init__(self, config, scenario, *, knowledge: str | Path | None = None, **options):
        first, second = COMPARED
        their = None if knowledge is None else counterpart(knowledge, first, second)
        knowledge_dir = options.get("knowledge_dir", Path("knowledge"))
        session = knowledge_dir / "sessions" / f"{start_time()}-compare"  # one record, with a folder per lab
        records = {name: session / name for name in COMPARED}
        self.partner = LiveLab(config, scenario, algorithm=second, knowledge=their, algorithm_fixed=True, session=records[second], **options)
        self.first = LiveLab(config, scenario, algorithm=first, knowledge=knowledge, algorithm_fixed=True, session=records[first], **options)
        self.replies = self.first.replies  # what the operator hears comes from the first lab

    @property
    def stepping(self) -> bool:
        return self.first.stepping

    @property
    def running(self) -> bool:
        return self.first.running

    @property
    def steps_per_s(self) -> float | None:
        return self.first.steps_per_s

    @property
    def dirty(self) -> bool:
        return self.first.dirty or self.partner.dirty

    def advance(self) -> None:
        self.first.advance()
        self.partner.advance()

    def step(self) -> None:
        self.first.step()
        self.partner.step()

    def close(self) -> None:
        self.first.close()
        self.partner.close()

    def refresh_menu(self) -> None:
        self.first.refresh_menu()
        self.partner.refresh_menu()

    def snapshots(self) -> tuple[Snapshot, Snapshot]:
        return (*self.first.snapshots(), *self.partner.snapshots())

    def apply(self, command: cmd.Command) -> Reply | None:
        """``command`` in the first lab, then, if it was accepted there, in the partner."""
        if isinstance(command, cmd.SetAlgorithm):
            reply = Reply(command.client, False, f"compare mode runs {' and '.join(COMPARED)} side by side; restart without --compare for one lab")
            self.replies.append(reply)
            return reply
        if isinstance(command, cmd.SaveKnowledge):
            return self._save_knowledge(command)
        reply = self.first.apply(self._for(command, self.first.algorithm))
        theirs = self._for(command, self.partner.algorithm)
        if (reply is not None and not reply.ok) or theirs is None:
            return reply
        told = self.partner.apply(theirs)
        self.partner.replies.clear()  # what the operator hears comes from the first lab
        if told is not None and not told.ok:
            self.replies.append(Reply(command.client, False, f"the {self.partner.algorithm} lab refused: {told.text}"))
        return reply

    def _save_knowledge(self, command: cmd.SaveKnowledge) -> Reply:
        """Each lab's tables into a file of its own: neither written when one exists and the
        operator did not confirm replacing it; the reply names both files."""
        labs = (self.first, self.partner)
        saves = [self._for(command, lab.algorithm) for lab in labs]
        if not command.replace:
            try:
                refuse_existing([lab.knowledge_dir / save.name for lab, save in zip(labs, saves)])
            except FileExists as refusal:
                reply = Reply(command.client, False, str(refusal))
                self.replies.append(reply)
                return reply
        first = self.first.apply(dataclasses.replace(saves[0], replace=True))
        if not first.ok:
            return first
        second = self.partner.apply(dataclasses.replace(saves[1], replace=True))
        self.partner.replies.clear()  # what the operator hears comes from the first lab
        self.replies.remove(first)  # told below, with the partner's file
        if not second.ok:
            reply = Reply(command.client, False, f"{first.text}; the {self.partner.algorithm} lab refused: {second.text}")
        else:
            reply = Reply(command.client, True, f"saved {labs[0].knowledge_dir / saves[0].name} and {labs[1].knowledge_dir / saves[1].name}")
        self.replies.append(reply)
        return reply

    @staticmethod
    def _for(command: cmd.Command, algorithm: str) -> cmd.Command | None:
        """``command`` as the lab of ``algorithm`` carries it out (None: it does not)."""
        if isinstance(command, cmd.LoadKnowledge):
            return dataclasses.replace(command, name=counterpart(command.name, COMPARED[0], algorithm))
        if isinstance(command, cmd.SaveKnowledge):
            return dataclasses.replace(command, name=f"{Path(command.name).stem}-{algorithm}.npz")
        if isinstance(command, cmd.SaveFloor) and algorithm != COMPARED[0]:
            return None  # one floor: the operator's obstacles are the same in both
        return command


class PairedRunner(LabRunner):
    """The runner of compare mode: its thread steps both labs of a ``PairedLabs``."""

    runs = PairedLabs


def counterpart(name_or_path: str | Path, algorithm: str, other: str) -> str:
    """The ready-trained demo of ``other`` that pairs with ``name_or_path``, a demo of
    ``algorithm`` (by name or as its shipped file); anything else is itself."""
    path = Path(name_or_path)
    shipped = str(name_or_path) in known_knowledge_bases() or (path.suffix == ".npz" and path.parent == SHIPPED)
    stem = path.stem if path.suffix == ".npz" else str(name_or_path)
    if shipped and stem.endswith(f"-{algorithm}"):
        pair = stem[: -len(algorithm)] + other
        if pair in known_knowledge_bases():
            return str(knowledge_path(pair)) if path.suffix == ".npz" else pair
    return str(name_or_path)
