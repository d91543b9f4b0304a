"""The live console's lab: the rounds one after another, and what an operator changes in them.

``LiveLab`` holds no thread (``runner.LabRunner`` steps it in one): it keeps the mode,
the knowledge base, the history of the rounds and the states visited, the floor and the
recording, carries out each command through a handler found by the command's type
(``commands.CommandTable``), and builds the snapshots the browsers show.

Rounds follow each other as in the experiments: in ``train`` mode each round starts from the
tables the last one ended with (continuous learning, as `pushlab train`); in ``evaluate``
mode each starts from the knowledge base (loaded, or the tables as they were when the mode
was chosen), reloaded every round (as `pushlab run --kb`). Round r draws from
``round_seed(seed, r)``: left alone, the console's rounds are `pushlab train`'s rounds.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time
from collections import deque
from pathlib import Path

import cv2
import numpy as np

from . import commands as cmd
from .export import ROUND_COLUMNS, round_row
from .floor import Floor
from .overwrite import refuse_existing
from .owner import Reply
from .rounds import RoundLog
from .session import MAX_RECORDED_STEPS, EndedRecording, RecordingSaver, SessionRecord, SessionRecording, start_time
from .snapshot import GAView, RunStatus, Snapshot
from .snapshot_builder import History, build_snapshot
from ..vision_loop import camera_frame
from ...core.files import write_atomically
from ...core.knowledge import KnowledgeError, knowledge_path, known_knowledge_bases, load_knowledge, save_knowledge
from ...core.qlearning import ALGORITHMS, QLearner
from ...core.schema import ConfigError, to_plain
from ...core.state import StateEncoder
from ...core.world import FIXED, Shape
from ...robots.injection import ADD, COLUMNS, CONSOLE, MOVE, REMOVE, InjectionLog, Injector
from ...robots.lab import Lab, WorldSource, round_seed
from ...robots.network_driver import RobotLinkError
from ...robots.network_plant import NetworkRobots
from ...robots.scenario import Scenario, load_scenario
from ...robots.simulation import Simulation
from ...robots.world import Refused

TRAIL_POINTS = 600
MESSAGES_SHOWN = 14
RANDOM_BLOCK_RATE = 2.0  # per 1000 steps, when an operator turns random blocks on in a scenario without them

log = logging.getLogger("pushlab.console")

WATCHING_PACE = 10.0  # steps a second a lab starts at: slow enough to watch each push

class LiveLab:
    """The console's rounds and their operator's commands, without a thread: ``step``,
    ``apply`` commands, take ``snapshots``."""

    commands = cmd.CommandTable()

    def __init__(
        self,
        config,
        scenario: Scenario,
        *,
        scenario_name: str,
        scenarios: tuple[str, ...],
        seed: int = 0,
        algorithm: str | None = None,
        knowledge: str | Path | None = None,
        knowledge_dir: Path = Path("knowledge"),
        world_source: WorldSource | None = None,
        algorithm_fixed: bool = False,
        session: Path | None = None,
        robots: NetworkRobots | None = None,
    ):
        """``knowledge``: a knowledge base to start from (the console then starts in evaluate
        mode, under the algorithm whose tables it holds unless ``algorithm_fixed``);
        ``knowledge_dir``: where operators save and load knowledge bases by name, and where
        ``sessions/<start time>/`` records this session (``session``: another folder for it):
        its rounds and injections, appended as they happen;
        ``world_source``: where the vision agent reads the world state (default: the simulator's
        ground truth; ``app.vision_loop.world_source`` puts the camera in the loop);
        ``robots``: robots over the network to run the rounds on, watched by their camera
        (default: simulated here)."""
        self.world_source = world_source
        self.robots = robots
        self.config = config
        self.encoder = StateEncoder(config.state)
        self.scenario = scenario
        self.scenario_name = scenario_name
        self.scenarios = scenarios
        self.seed = seed
        self.algorithm = algorithm or config.learning.algorithm
        self.algorithm_fixed = algorithm_fixed
        self.knowledge_dir = knowledge_dir
        self.replies: deque[Reply] = deque(maxlen=100)  # what to tell the browsers (``OwnerThread.replies``)
        self.record = SessionRecord(knowledge_dir, session)
        self.recording: SessionRecording | None = None  # the operator's, while Record is on
        self.recordings = RecordingSaver(self.record)  # where the ended ones go
        self.injections = InjectionLog(lambda row: self.record.append("injections.csv", COLUMNS, row))
        self.mode = cmd.TRAIN
        self.knowledge: QLearner | None = None  # what evaluate mode starts every round from
        self.running = False
        self.steps_per_s: float | None = WATCHING_PACE
        self.pending_steps = 0  # single steps asked for and not yet made
        self._version = 0
        self.knowledge_bases: tuple[str, ...] = ()
        self.dirty = True  # changed since the last snapshot
        self.refresh_menu()
        self._step_times: deque[float] = deque(maxlen=50)
        self.round = 0
        self.rounds = RoundLog()
        self.visited: set[int] = set()
        self._visited_grid = np.zeros((config.state.n_theta, config.state.n_sectors + 1), dtype=int)
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self._last_ga: GAView | None = None
        self.random_blocks = scenario.dynamic.removable_rate_per_1000_steps > 0
        self.floor = Floor(scenario)
        self.keep_obstacles = True  # the next rounds keep the obstacles as the operator left them
        if knowledge is not None:
            self.knowledge, self.algorithm, _ = self._load_learner(knowledge)
            self.mode = cmd.EVALUATE
        self._start_round(self._next_learner(None))

    @property
    def stepping(self) -> bool:
        """Steps are due: the lab runs, or a single step is waiting."""
        return self.running or self.pending_steps > 0

    def close(self) -> None:
        """The console stops: a recording running is saved, and those kept in memory are tried again."""
        if self.recording is not None:
            log.warning("console: %s", self._save_recording(stopping=True))
        elif self.recordings.unsaved:
            log.warning("console: %s", self.recordings.retry(stopping=True))

    # -- stepping -------------------------------------------------------------------------------

    def advance(self) -> None:
        """``step``, using up a single step asked for, if one is waiting. A robot gone from the
        network pauses the lab and says so: the round goes on when the operator runs it again."""
        self.pending_steps = max(0, self.pending_steps - 1)
        try:
            self.step()
        except RobotLinkError as error:
            self.running, self.pending_steps = False, 0
            self.replies.append(Reply(None, False, f"{error}: paused"))
            self.dirty = True

    def step(self) -> None:
        """One decision step of the current round; a finished round is recorded and the next begins."""
        started = time.perf_counter()
        lab = self.lab
        lab.step()
        decision = lab.decision
        if decision is not None:
            self._visit(decision.observation.index)
            ga = decision.ga
            if ga is not None:
                winner = int(np.argmax(ga.history[-1]))
                self._last_ga = GAView(self.round, lab.learned_steps, ga.history, winner, ga.sweep)
        self._trail.append(lab.box_pose()[:2])
        if lab.done:
            records = lab.records
            reward = float(sum(r.reward for r in records))
            self.rounds.add(len(records), reward, self._starts_untrained)
            self.record.append("rounds.csv", ROUND_COLUMNS, round_row(self.rounds.finished, len(records), reward, self._starts_untrained))
            self._carry_floor()
            self.round += 1
            self._start_round(self._next_learner(lab.learner))
        if self.recording is not None and self.recording.steps >= MAX_RECORDED_STEPS:
            self.replies.append(Reply(None, True, f"{MAX_RECORDED_STEPS:,} steps recorded, the most a recording holds: {self._save_recording()}"))
        self._step_times.append(time.perf_counter() - started)
        self.dirty = True

    def _next_learner(self, finished: QLearner | None) -> QLearner | None:
        if self.mode == cmd.EVALUATE and self.knowledge is not None:
            return copy.deepcopy(self.knowledge)
        return finished

    def _visit(self, state: int) -> None:
        """Count a state the first time it is seen, in the map of visited states (goal bin by
        number of occupied sectors)."""
        if state not in self.visited:
            self.visited.add(state)
            cell = self.encoder.cell(state)
            self._visited_grid[cell.theta_bin, cell.occupied] += 1

    def _carry_floor(self) -> None:
        """What the next round is built from: the floor as the operator left it, or the scenario."""
        self.floor.scenario = self.floor.now() if self.keep_obstacles else self.scenario

    def _start_round(self, learned: QLearner | None) -> None:
        self.lab = Lab(
            self.config, self._live_scenario(self.floor.scenario), round_seed(self.seed, self.round), algorithm=self.algorithm,
            learned=learned, world_source=self.world_source, injector=Injector(None, self.round, self.injections), round_index=self.round,
            plant=self.robots or Simulation.of_round, log_messages=True,
        )  # fmt: skip
        if self.recording is not None:
            self.recording.lab_replaced(self.lab, self.round)
        self.floor.round_started(self.lab.scenario_obstacle_ids)
        self._starts_untrained = learned is None
        self._trail.clear()
        self._trail.append(self.lab.box_pose()[:2])
        self.dirty = True

    def _live_scenario(self, scenario: Scenario) -> Scenario:
        """``scenario`` with random blocks as the operator's switch has them."""
        rate = self._block_rate(scenario.dynamic.removable_rate_per_1000_steps)
        return dataclasses.replace(scenario, dynamic=dataclasses.replace(scenario.dynamic, removable_rate_per_1000_steps=rate))

    def _block_rate(self, rate: float) -> float:
        """The random blocks' rate the operator's switch makes of a scenario's ``rate``."""
        if self.random_blocks and rate == 0:
            return RANDOM_BLOCK_RATE
        return rate if self.random_blocks else 0.0

    def _restart(self) -> str:
        """A new run from round 0 with empty tables (new seed, algorithm or scenario); a
        recording running ends there, saved: what to tell of it."""
        saved = f"; {self._save_recording()}" if self.recording is not None else ""
        self._clear_history()
        self.knowledge = None
        self.mode = cmd.TRAIN
        self._start_round(None)
        return saved

    def _clear_history(self) -> None:
        self.round = 0
        self.rounds.clear()
        self.visited.clear()
        self._visited_grid[:] = 0
        self._last_ga = None

    # -- commands ----------------------------------------------------------------------------

    def apply(self, command: cmd.Command) -> Reply | None:
        """Carry out one command now, by its handler, and queue what to tell who asked (also
        returned; None: nothing to tell). Whatever goes wrong is a reply, and the run goes on:
        the runner's thread must outlive any command (a Load of a huge file can raise
        MemoryError), or the simulation would end while the page stays up."""
        reply = None
        try:
            handler = self.commands.find(command)
            if handler is None:
                raise ValueError(f"unknown command {type(command).__name__}")
            text = handler(self, command)
        except (Refused, KnowledgeError, ConfigError, OSError, ValueError) as error:
            reply = Reply(command.client, False, str(error))
        except Exception as error:  # noqa: BLE001 - see above
            failure = f"{type(command).__name__} failed ({_error_text(error)}); the run goes on"
            log.warning("console: browser %s: %s", command.client, failure)
            reply = Reply(command.client, False, failure)
        else:
            if text:
                reply = Reply(command.client, True, text)
        if reply is not None:
            self.replies.append(reply)
        self.dirty = True
        return reply

    # One handler per command: a new control is a command class in commands.py and a handler here.

    @commands.handles(cmd.Run)
    def _run(self, c: cmd.Run) -> None:
        self.running = True

    @commands.handles(cmd.Pause)
    def _pause(self, c: cmd.Pause) -> None:
        self.running = False

    @commands.handles(cmd.SingleStep)
    def _single_step(self, c: cmd.SingleStep) -> None:
        self.running = False
        self.pending_steps += 1

    @commands.handles(cmd.ResetRound)
    def _reset_round(self, c: cmd.ResetRound) -> str:
        self._carry_floor()
        self._start_round(self._next_learner(self.lab.learner))
        return f"round {self.round} restarted"

    @commands.handles(cmd.SetSpeed)
    def _set_speed(self, c: cmd.SetSpeed) -> None:
        self.steps_per_s = c.steps_per_s

    @commands.handles(cmd.SetMode)
    def _set_mode(self, c: cmd.SetMode) -> str:
        if c.mode == cmd.EVALUATE and self.knowledge is None:
            self.knowledge = copy.deepcopy(self.lab.learner)
        self.mode = c.mode
        return "evaluate: every round starts from the knowledge base" if c.mode == cmd.EVALUATE else "train: learning goes on across rounds"

    @commands.handles(cmd.SetAlgorithm)
    def _set_algorithm(self, c: cmd.SetAlgorithm) -> str:
        self.algorithm = c.algorithm
        self._carry_floor()
        return f"{c.algorithm}: empty tables, round 0{self._restart()}"

    @commands.handles(cmd.SetScenario)
    def _set_scenario(self, c: cmd.SetScenario) -> str:
        self.scenario = load_scenario(c.scenario)
        self.floor.scenario = self.scenario
        self.scenario_name = c.scenario
        self.random_blocks = self.scenario.dynamic.removable_rate_per_1000_steps > 0
        return f"scenario {c.scenario}: empty tables, round 0{self._restart()}"

    @commands.handles(cmd.SetSeed)
    def _set_seed(self, c: cmd.SetSeed) -> str:
        self.seed = c.seed
        self._carry_floor()
        return f"seed {c.seed}: empty tables, round 0{self._restart()}"

    @commands.handles(cmd.SetParameters)
    def _set_parameters(self, c: cmd.SetParameters) -> None:
        """The parameters given, in the running lab now and in every round built from here on."""
        learning, arbitration = self.config.learning, self.config.arbitration
        if c.epsilon is not None or c.mu is not None:
            learning = dataclasses.replace(
                learning, epsilon=c.epsilon if c.epsilon is not None else learning.epsilon, mu=c.mu if c.mu is not None else learning.mu
            )
        if c.rl_probability is not None:
            arbitration = dataclasses.replace(arbitration, rl_probability=c.rl_probability)
        self.config = dataclasses.replace(self.config, learning=learning, arbitration=arbitration)
        self.lab.retune(epsilon=learning.epsilon, mu=learning.mu, tau=c.tau, rl_probability=arbitration.rl_probability)

    @commands.handles(cmd.SaveKnowledge)
    def _save_knowledge(self, c: cmd.SaveKnowledge) -> str:
        """The tables into the knowledge folder, over a file there only when the operator confirmed it."""
        path = self.knowledge_dir / c.name
        if not c.replace:
            refuse_existing([path])
        self.knowledge_dir.mkdir(parents=True, exist_ok=True)
        save_knowledge(path, self.lab.learner, self.config.state)
        self.refresh_menu()
        return f"saved {path}"

    @commands.handles(cmd.LoadKnowledge)
    def _load_knowledge(self, c: cmd.LoadKnowledge) -> str:
        shipped = c.name in known_knowledge_bases()
        path = knowledge_path(c.name) if shipped else self.knowledge_dir / c.name
        if not path.is_file():
            raise KnowledgeError(f"no knowledge base {path}")
        self.knowledge, algorithm, made = self._load_learner(path)
        saved = ""
        if algorithm != self.algorithm:  # another algorithm's tables: a history (and recording) of their own
            saved = f"; {self._save_recording()}" if self.recording is not None else ""
            self.algorithm = algorithm
            self._clear_history()
        self.mode = cmd.EVALUATE
        self._start_round(self._next_learner(None))
        by = f", trained by `{made['command']}`" if made and isinstance(made.get("command"), str) else ""
        return f"loaded {c.name if shipped else path} ({self.algorithm}{by}); evaluate mode{saved}"

    @commands.handles(cmd.AddObstacle)
    def _add_obstacle(self, c: cmd.AddObstacle) -> str:
        shape = Shape.CIRCLE if c.kind == FIXED else Shape.SQUARE
        oid = self._change_floor(ADD, kind=c.kind, shape=shape, x=c.x, y=c.y, size=c.size)
        self.floor.added(oid, c.kind, shape, c.x, c.y, c.size)
        return f"{c.kind} obstacle {oid} at ({c.x:.0f}, {c.y:.0f})"

    @commands.handles(cmd.RemoveObstacle)
    def _remove_obstacle(self, c: cmd.RemoveObstacle) -> str:
        self._change_floor(REMOVE, oid=c.obstacle_id)
        self.floor.removed(c.obstacle_id)
        return f"obstacle {c.obstacle_id} removed"

    @commands.handles(cmd.MoveObstacle)
    def _move_obstacle(self, c: cmd.MoveObstacle) -> str:
        self._change_floor(MOVE, oid=c.obstacle_id, x=c.x, y=c.y)
        self.floor.moved(c.obstacle_id, c.x, c.y)
        return f"obstacle {c.obstacle_id} moved to ({c.x:.0f}, {c.y:.0f})"

    def _change_floor(self, action: str, **obstacle) -> int | None:
        """An operator's change to the floor, logged as an injection whether the world carries
        it out or refuses it (``Refused`` then goes on to the operator)."""
        return self.lab.change_floor(self.injections, CONSOLE, action, **obstacle)

    @commands.handles(cmd.SetRandomBlocks)
    def _set_random_blocks(self, c: cmd.SetRandomBlocks) -> str:
        self.random_blocks = c.on
        self.lab.set_random_block_rate(self._block_rate(self.lab.random_block_rate))
        return "random blocks " + ("on" if c.on else "off")

    @commands.handles(cmd.SetKeepObstacles)
    def _set_keep_obstacles(self, c: cmd.SetKeepObstacles) -> str:
        self.keep_obstacles = c.on
        return "the next rounds keep the obstacles as they are" if c.on else "the next rounds start from the scenario's obstacles"

    @commands.handles(cmd.SaveFloor)
    def _save_floor(self, c: cmd.SaveFloor) -> str:
        """The floor as a scenario file in the knowledge folder, checked by reading it back, and
        offered in the scenario menu from then on; over a file there only when the operator
        confirmed it."""
        path = self.knowledge_dir / c.name
        if not c.replace:
            refuse_existing([path])
        self.knowledge_dir.mkdir(parents=True, exist_ok=True)
        write_atomically({path: self.floor.yaml_text(path.stem, self.scenario_name).encode()})
        load_scenario(str(path))
        self.scenarios = tuple(dict.fromkeys([*self.scenarios, str(path)]))
        return f"saved {path}: a scenario for the menu here and for every command (--scenario {path})"

    @commands.handles(cmd.SetRecording)
    def _set_recording(self, c: cmd.SetRecording) -> str:
        if not c.on:
            if self.recording is None:
                return self.recordings.retry(stopping=False) if self.recordings.unsaved else "not recording"
            return self._save_recording()
        if self.recording is not None:
            return f"already recording ({self.recording.steps:,} steps so far)"
        what_ran = {"source": "console", "started": start_time(), "scenario": self.scenario_name, "algorithm": self.algorithm, "seed": self.seed}
        header = {"what_ran": what_ran, "config": to_plain(self.config), "scenario": to_plain(self.lab.scenario)}
        self.recording = SessionRecording(self.lab, self.round, header, len(self.injections.rows))
        return "recording from the next step on; Stop recording saves it in this session's folder"

    def _save_recording(self, *, stopping: bool = False) -> str:
        """End the recording and write it (``RecordingSaver``: into the session's folder, or
        where it can); what to tell of it. ``stopping``: the console stops."""
        recording, self.recording = self.recording, None
        content = recording.content(self.injections)
        if recording.steps == 0:
            return "the recording ended before a step was learned from: no file written"
        return self.recordings.save(EndedRecording(content, recording.steps), stopping=stopping)

    def _load_learner(self, path: str | Path) -> tuple[QLearner, str, dict | None]:
        """A learner holding the knowledge base at ``path``, checked against this lab's setup,
        the algorithm whose tables the file holds (tried from the one running now), and the
        file's provenance; refused with the reason it does not fit the running algorithm."""
        refusals = []
        for algorithm in [self.algorithm] if self.algorithm_fixed else dict.fromkeys([self.algorithm, *ALGORITHMS]):
            learner = Lab(self.config, self.scenario, round_seed(self.seed, self.round), algorithm=algorithm).learner
            try:
                return learner, algorithm, load_knowledge(path, learner, self.config.state)
            except KnowledgeError as refusal:
                refusals.append(refusal)
        raise refusals[0]

    def refresh_menu(self) -> None:
        """What the console offers to load: the ready-trained demos, then the files in the
        knowledge folder, those saved here and those copied in by hand."""
        saved = sorted(p.name for p in self.knowledge_dir.glob("*.npz")) if self.knowledge_dir.is_dir() else []
        menu = (*known_knowledge_bases(), *saved)
        if menu != self.knowledge_bases:
            self.knowledge_bases, self.dirty = menu, True

    # -- snapshots ---------------------------------------------------------------------------------

    def snapshots(self) -> tuple[Snapshot, ...]:
        """What the browsers show now (one lab: one snapshot); the lab is clean again."""
        self.dirty = False
        return (self.build_snapshot(),)

    def build_snapshot(self) -> Snapshot:
        lab = self.lab
        self._version += 1
        times = list(self._step_times)
        run = RunStatus(
            self.scenario_name, self.algorithm, self.mode, self.seed, self.running, self.steps_per_s,
            len(times) / sum(times) if times and sum(times) > 0 else 0.0, self.random_blocks,
        )  # fmt: skip
        history = History(self.rounds.so_far, self._visited_grid.copy())
        return build_snapshot(
            self._version, lab.reading(messages=MESSAGES_SHOWN), self.config, run, history,
            trail=np.array(self._trail, dtype=float).reshape(-1, 2), ga=self._last_ga, keep_obstacles=self.keep_obstacles,
            recording=None if self.recording is None else self.recording.steps, recording_saved=self.recordings.last,
            scenarios=self.scenarios, knowledge_bases=self.knowledge_bases, camera=_camera_image(lab), vision=_vision_status(lab),
        )  # fmt: skip


def _error_text(error: Exception) -> str:
    """An unexpected error in one line: its type, and its message if it has one."""
    message = " ".join(str(error).split())[:200]
    return f"{type(error).__name__}: {message}" if message else type(error).__name__


def _camera_image(lab: Lab) -> np.ndarray | None:
    """The camera's last frame with its detections drawn, half size, RGB; None without vision."""
    frame = camera_frame(lab)
    if frame is None:
        return None
    half = cv2.resize(frame, (frame.shape[1] // 2, frame.shape[0] // 2), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(half[..., ::-1])


def _vision_status(lab: Lab) -> str | None:
    source = lab.view_source
    status = getattr(source, "status", None)
    if status is None:
        return None
    reason = getattr(source, "reason", "")
    return f"{status}: {reason}" if reason else status
