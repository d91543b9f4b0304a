"""The console's runner: one thread owns the lab (world, agents, learners), and applies the
browsers' commands between steps (``owner.OwnerThread``).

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
import math
import time
from collections import deque
from pathlib import Path

import cv2
import numpy as np

from . import commands as cmd
from .export import ROUND_COLUMNS, round_row
from .floor import Floor
from .owner import OwnerThread, Reply
from .session import MAX_RECORDED_STEPS, SessionRecord, SessionRecording, start_time
from .snapshot import GAView, MessageLine, QView, RobotState, Snapshot
from ..vision_loop import camera_frame
from ...core.files import write_atomically
from ...core.knowledge import KnowledgeError, knowledge_path, known_knowledge_bases, load_knowledge, save_knowledge
from ...core.qlearning import ALGORITHMS, QLearner
from ...core.sampling import boltzmann_probabilities
from ...core.schema import ConfigError, to_plain
from ...core.world import FIXED, Shape
from ...robots.injection import ADD, COLUMNS, CONSOLE, MOVE, REMOVE, InjectionLog, Injector, change_floor
from ...robots.rounds import Lab, WorldSource, round_seed
from ...robots.scenario import Scenario, load_scenario
from ...robots.world import Refused

TRAIL_POINTS = 600
MESSAGES_SHOWN = 14
SNAPSHOT_INTERVAL = 1 / 30  # s: no view is refreshed more often than this
MENU_CHECK_INTERVAL = 1.0  # s: how often the runner looks for knowledge bases copied into its folder
RANDOM_BLOCK_RATE = 2.0  # per 1000 steps, when an operator turns random blocks on in a scenario without them

log = logging.getLogger("pushlab.console")


class LabRunner(OwnerThread):
    """Runs rounds in its own thread; ``submit`` commands, read ``snapshot()``."""

    thread_name = "pushlab-runner"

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
    ):
        """``knowledge``: a knowledge base to start from (the console then starts in evaluate
        mode, under the algorithm whose tables it holds unless ``algorithm_fixed``);
        ``knowledge_dir``: where operators save and load knowledge bases by name, and where
        ``sessions/<start time>/`` records this session (``session``: another folder for it):
        its rounds and injections, appended as they happen;
        ``world_source``: where the vision agent reads the world state (default: the simulator's
        ground truth; ``app.vision_loop.world_source`` puts the camera in the loop)."""
        super().__init__()
        self.world_source = world_source
        self.config = config
        self.scenario = scenario
        self.scenario_name = scenario_name
        self.scenarios = scenarios
        self.seed = seed
        self.algorithm = algorithm or config.learning.algorithm
        self.algorithm_fixed = algorithm_fixed
        self.knowledge_dir = knowledge_dir
        self.record = SessionRecord(knowledge_dir, session)
        self.recording: SessionRecording | None = None  # the operator's, while Record is on
        self.recording_saved: str | None = None  # what the last one was saved as
        self.injections = InjectionLog(lambda row: self.record.append("injections.csv", COLUMNS, row))
        self.mode = cmd.TRAIN
        self.knowledge: QLearner | None = None  # what evaluate mode starts every round from
        self.running = False
        self.steps_per_s: float | None = 10.0
        self._pending_steps = 0
        self._version = 0
        self._snapshot_at = 0.0
        self._menu_checked_at = 0.0
        self.knowledge_bases: tuple[str, ...] = ()
        self._refresh_menu()
        self._dirty = True
        self._step_times: deque[float] = deque(maxlen=50)
        self.round = 0
        self.round_steps: list[int] = []
        self.round_rewards: list[float] = []
        self.round_untrained: list[bool] = []  # per finished round: did it start from empty tables
        self.visited: set[int] = set()
        self._visited_grid = np.zeros((config.state.n_theta, config.state.n_sectors + 1), dtype=int)
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self._last_ga: GAView | None = None
        self.random_blocks = scenario.dynamic.removable_rate_per_1000_steps > 0
        self.floor = Floor(scenario)
        self.keep_obstacles = True  # the next rounds keep the obstacles as the operator left them
        if knowledge is not None:
            self.knowledge, _ = self._load_learner(knowledge)
            self.algorithm = self.knowledge.algorithm
            self.mode = cmd.EVALUATE
        self._start_round(self._next_learner(None))
        self._publish(force=True)

    # -- the thread -------------------------------------------------------------------------

    def stop(self) -> None:
        super().stop()
        if self.recording is not None and (self._thread is None or not self._thread.is_alive()):
            log.warning("console: %s", self._end_recording())

    def _loop(self) -> None:
        next_due = time.perf_counter()
        while not self._stop.is_set():
            stepping = self.running or self._pending_steps > 0
            timeout = 0.05 if not stepping else max(0.0, next_due - time.perf_counter())
            self._apply_commands(timeout)
            stepping = self.running or self._pending_steps > 0
            now = time.perf_counter()
            if stepping and now >= next_due:
                self._pending_steps = max(0, self._pending_steps - 1)
                self.step()
                interval = 0.0 if self.steps_per_s is None else 1.0 / self.steps_per_s
                next_due = max(next_due + interval, now) if self.running else now
            self._publish()

    # -- stepping -------------------------------------------------------------------------------

    def step(self) -> None:
        """One decision step of the current round; a finished round is recorded and the next begins."""
        started = time.perf_counter()
        lab = self.lab
        lab.step()
        if lab.learning.decision is not None:
            self._visit(lab.learning.decision.observation)
            ga = lab.learning.decision.ga
            if ga is not None:
                winner = int(np.argmax(ga.history[-1]))
                self._last_ga = GAView(self.round, len(lab.learning.records), ga.history, winner, ga.sweep)
        self._trail.append(lab.sim.world.box_pose()[:2])
        if lab.done:
            records = lab.learning.records
            self.round_steps.append(len(records))
            self.round_rewards.append(float(sum(r.reward for r in records)))
            self.round_untrained.append(self._starts_untrained)
            self.record.append("rounds.csv", ROUND_COLUMNS, round_row(len(self.round_steps), len(records), self.round_rewards[-1], self._starts_untrained))
            self._carry_floor()
            self.round += 1
            self._start_round(self._next_learner(lab.maker.learner))
        if self.recording is not None and self.recording.steps >= MAX_RECORDED_STEPS:
            self.replies.append(Reply(None, True, f"{MAX_RECORDED_STEPS:,} steps recorded, the most a recording holds: {self._end_recording()}"))
        self._step_times.append(time.perf_counter() - started)
        self._dirty = True

    def _next_learner(self, finished: QLearner | None) -> QLearner | None:
        if self.mode == cmd.EVALUATE and self.knowledge is not None:
            return copy.deepcopy(self.knowledge)
        return finished

    def _visit(self, observation) -> None:
        """Count a state the first time it is seen, in the map of visited states (goal bin by
        number of occupied sectors)."""
        if observation.index not in self.visited:
            self.visited.add(observation.index)
            self._visited_grid[observation.theta_bin, bin(observation.code).count("1")] += 1

    def _carry_floor(self) -> None:
        """What the next round is built from: the floor as the operator left it, or the scenario."""
        self.floor.scenario = self.floor.now() if self.keep_obstacles else self.scenario

    def _start_round(self, learned: QLearner | None) -> None:
        self.lab = Lab(
            self.config, self._live_scenario(self.floor.scenario), round_seed(self.seed, self.round), algorithm=self.algorithm,
            learned=learned, world_source=self.world_source, injector=Injector(None, self.round, self.injections),
        )  # fmt: skip
        if self.recording is not None:
            self.recording.lab_replaced(self.lab, self.round)
        self.floor.round_started(self.lab.sim.world.scenario_obstacle_ids)
        self._action_names = self.lab.maker.actions.names()
        self._starts_untrained = learned is None
        self._trail.clear()
        self._trail.append(self.lab.sim.world.box_pose()[:2])
        self._dirty = True

    def _live_scenario(self, scenario: Scenario) -> Scenario:
        rate = scenario.dynamic.removable_rate_per_1000_steps
        if self.random_blocks and rate == 0:
            rate = RANDOM_BLOCK_RATE
        elif not self.random_blocks:
            rate = 0.0
        return dataclasses.replace(scenario, dynamic=dataclasses.replace(scenario.dynamic, removable_rate_per_1000_steps=rate))

    def _restart(self) -> str:
        """A new run from round 0 with empty tables (new seed, algorithm or scenario); a
        recording running ends there, saved: what to tell of it."""
        saved = f"; {self._end_recording()}" if self.recording is not None else ""
        self._clear_history()
        self.knowledge = None
        self.mode = cmd.TRAIN
        self._start_round(None)
        return saved

    def _clear_history(self) -> None:
        self.round = 0
        self.round_steps.clear()
        self.round_rewards.clear()
        self.round_untrained.clear()
        self.visited.clear()
        self._visited_grid[:] = 0
        self._last_ga = None

    # -- commands ----------------------------------------------------------------------------

    def apply(self, command: cmd.Command) -> Reply | None:
        """Carry out one command now (the runner's thread, or a test's), and queue what to tell
        who asked (also returned; None: nothing to tell). Whatever goes wrong is a reply, and
        the run goes on: the runner's thread must outlive any command (a Load of a huge file
        can raise MemoryError), or the simulation would end while the page stays up."""
        reply = None
        try:
            text = self._apply(command)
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
        self._dirty = True
        return reply

    def _apply(self, c: cmd.Command) -> str | None:
        """Carry out ``c`` by its handler; what to tell the browser, or None."""
        handler = getattr(self, f"_on_{type(c).__name__}", None)
        if handler is None:
            raise ValueError(f"unknown command {type(c).__name__}")
        return handler(c)

    # One handler per command, named _on_<command class>: a new control is a command class in
    # commands.py and a handler here.

    def _on_Run(self, c: cmd.Run) -> None:
        self.running = True

    def _on_Pause(self, c: cmd.Pause) -> None:
        self.running = False

    def _on_SingleStep(self, c: cmd.SingleStep) -> None:
        self.running = False
        self._pending_steps += 1

    def _on_ResetRound(self, c: cmd.ResetRound) -> str:
        self._carry_floor()
        self._start_round(self._next_learner(self.lab.maker.learner))
        return f"round {self.round} restarted"

    def _on_SetSpeed(self, c: cmd.SetSpeed) -> None:
        self.steps_per_s = c.steps_per_s

    def _on_SetMode(self, c: cmd.SetMode) -> str:
        if c.mode == cmd.EVALUATE and self.knowledge is None:
            self.knowledge = copy.deepcopy(self.lab.maker.learner)
        self.mode = c.mode
        return "evaluate: every round starts from the knowledge base" if c.mode == cmd.EVALUATE else "train: learning goes on across rounds"

    def _on_SetAlgorithm(self, c: cmd.SetAlgorithm) -> str:
        self.algorithm = c.algorithm
        self._carry_floor()
        return f"{c.algorithm}: empty tables, round 0{self._restart()}"

    def _on_SetScenario(self, c: cmd.SetScenario) -> str:
        self.scenario = load_scenario(c.scenario)
        self.floor.scenario = self.scenario
        self.scenario_name = c.scenario
        self.random_blocks = self.scenario.dynamic.removable_rate_per_1000_steps > 0
        return f"scenario {c.scenario}: empty tables, round 0{self._restart()}"

    def _on_SetSeed(self, c: cmd.SetSeed) -> str:
        self.seed = c.seed
        self._carry_floor()
        return f"seed {c.seed}: empty tables, round 0{self._restart()}"

    def _on_SetParameters(self, c: cmd.SetParameters) -> None:
        learning, arbitration = self.config.learning, self.config.arbitration
        if c.epsilon is not None or c.mu is not None:
            learning = dataclasses.replace(
                learning, epsilon=c.epsilon if c.epsilon is not None else learning.epsilon, mu=c.mu if c.mu is not None else learning.mu
            )
        if c.rl_probability is not None:
            arbitration = dataclasses.replace(arbitration, rl_probability=c.rl_probability)
        self.config = dataclasses.replace(self.config, learning=learning, arbitration=arbitration)
        maker = self.lab.maker
        maker.learner.config = learning
        maker.arbitrator.rl_probability = arbitration.rl_probability
        if c.tau is not None:
            maker.learner.tau = c.tau

    def _on_SaveKnowledge(self, c: cmd.SaveKnowledge) -> str:
        path = self.knowledge_dir / c.name
        self.knowledge_dir.mkdir(parents=True, exist_ok=True)
        save_knowledge(path, self.lab.maker.learner, self.config.state)
        self._refresh_menu()
        return f"saved {path}"

    def _on_LoadKnowledge(self, c: cmd.LoadKnowledge) -> str:
        shipped = c.name in known_knowledge_bases()
        path = knowledge_path(c.name) if shipped else self.knowledge_dir / c.name
        if not path.is_file():
            raise KnowledgeError(f"no knowledge base {path}")
        self.knowledge, made = self._load_learner(path)
        saved = ""
        if self.knowledge.algorithm != self.algorithm:  # another algorithm's tables: a history (and recording) of their own
            saved = f"; {self._end_recording()}" if self.recording is not None else ""
            self.algorithm = self.knowledge.algorithm
            self._clear_history()
        self.mode = cmd.EVALUATE
        self._start_round(self._next_learner(None))
        by = f", trained by `{made['command']}`" if made and isinstance(made.get("command"), str) else ""
        return f"loaded {c.name if shipped else path} ({self.algorithm}{by}); evaluate mode{saved}"

    def _on_AddObstacle(self, c: cmd.AddObstacle) -> str:
        shape = Shape.CIRCLE if c.kind == FIXED else Shape.SQUARE
        oid = self._change_floor(ADD, kind=c.kind, shape=shape, x=c.x, y=c.y, size=c.size)
        self.floor.added(oid, c.kind, shape, c.x, c.y, c.size)
        return f"{c.kind} obstacle {oid} at ({c.x:.0f}, {c.y:.0f})"

    def _on_RemoveObstacle(self, c: cmd.RemoveObstacle) -> str:
        self._change_floor(REMOVE, oid=c.obstacle_id)
        self.floor.removed(c.obstacle_id)
        return f"obstacle {c.obstacle_id} removed"

    def _on_MoveObstacle(self, c: cmd.MoveObstacle) -> str:
        self._change_floor(MOVE, oid=c.obstacle_id, x=c.x, y=c.y)
        self.floor.moved(c.obstacle_id, c.x, c.y)
        return f"obstacle {c.obstacle_id} moved to ({c.x:.0f}, {c.y:.0f})"

    def _change_floor(self, action: str, **obstacle) -> int | None:
        """An operator's change to the floor, logged as an injection whether the world carries
        it out or refuses it (``Refused`` then goes on to the operator)."""
        where = (self.round, self.lab.learning.upcoming_step)
        return change_floor(self.lab.sim.world, self.injections, where, CONSOLE, action, **obstacle)

    def _on_SetRandomBlocks(self, c: cmd.SetRandomBlocks) -> str:
        self.random_blocks = c.on
        world = self.lab.sim.world
        world.scenario = self._live_scenario(world.scenario)
        return "random blocks " + ("on" if c.on else "off")

    def _on_SetKeepObstacles(self, c: cmd.SetKeepObstacles) -> str:
        self.keep_obstacles = c.on
        return "the next rounds keep the obstacles as they are" if c.on else "the next rounds start from the scenario's obstacles"

    def _on_SaveFloor(self, c: cmd.SaveFloor) -> str:
        """The floor as a scenario file in the knowledge folder, checked by reading it back, and
        offered in the scenario menu from then on."""
        path = self.knowledge_dir / c.name
        self.knowledge_dir.mkdir(parents=True, exist_ok=True)
        write_atomically({path: self.floor.yaml_text(path.stem, self.scenario_name).encode()})
        load_scenario(str(path))
        self.scenarios = tuple(dict.fromkeys([*self.scenarios, str(path)]))
        return f"saved {path}: a scenario for the menu here and for every command (--scenario {path})"

    def _on_SetRecording(self, c: cmd.SetRecording) -> str:
        if not c.on:
            if self.recording is None:
                return "not recording"
            return self._save_recording()
        if self.recording is not None:
            return f"already recording ({self.recording.steps:,} steps so far)"
        what_ran = {"source": "console", "started": start_time(), "scenario": self.scenario_name, "algorithm": self.algorithm, "seed": self.seed}
        header = {"what_ran": what_ran, "config": to_plain(self.config), "scenario": to_plain(self.lab.scenario)}
        self.recording = SessionRecording(self.lab, self.round, header, len(self.injections.rows))
        return "recording from the next step on; Stop recording saves it in this session's folder"

    def _save_recording(self) -> str:
        """End the recording and write it into the session's folder; what to tell of it.
        A folder that cannot take it is an ``OSError`` for the operator, and the recording is lost."""
        recording, self.recording = self.recording, None
        content = recording.content(self.injections)
        if recording.steps == 0:
            return "the recording ended before a step was learned from: no file written"
        path = self.record.new_file("recording", ".npz")
        write_atomically({path: content})
        self.recording_saved = f"{path} ({recording.steps:,} steps)"
        return f"recording saved: {self.recording_saved}; pushlab replay {path} shows it"

    def _end_recording(self) -> str:
        """``_save_recording``, or what kept it from being saved."""
        try:
            return self._save_recording()
        except OSError as err:
            return f"the recording could not be saved ({err.strerror or err}) and is lost"

    def _load_learner(self, path: str | Path) -> tuple[QLearner, dict | None]:
        """A learner holding the knowledge base at ``path``, checked against this lab's setup,
        under the algorithm whose tables the file holds (tried from the one running now), and
        the file's provenance; refused with the reason it does not fit the running algorithm."""
        refusals = []
        for algorithm in [self.algorithm] if self.algorithm_fixed else dict.fromkeys([self.algorithm, *ALGORITHMS]):
            lab = Lab(self.config, self.scenario, round_seed(self.seed, self.round), algorithm=algorithm)
            try:
                return lab.maker.learner, load_knowledge(path, lab.maker.learner, self.config.state)
            except KnowledgeError as refusal:
                refusals.append(refusal)
        raise refusals[0]

    def _refresh_menu(self) -> None:
        """What the console offers to load: the ready-trained demos, then the files in the
        knowledge folder, those saved here and those copied in by hand."""
        saved = sorted(p.name for p in self.knowledge_dir.glob("*.npz")) if self.knowledge_dir.is_dir() else []
        menu = (*known_knowledge_bases(), *saved)
        if menu != self.knowledge_bases:
            self.knowledge_bases, self._dirty = menu, True

    # -- snapshots ---------------------------------------------------------------------------------

    def _publish(self, force: bool = False) -> None:
        now = time.perf_counter()
        if now - self._menu_checked_at >= MENU_CHECK_INTERVAL:
            self._menu_checked_at = now  # a file saved or copied into the knowledge folder, also while paused
            self._refresh_menu()
        if not (self._dirty and (force or now - self._snapshot_at >= SNAPSHOT_INTERVAL)):
            return
        self._show(self.build_snapshot())
        self._snapshot_at = now
        self._dirty = False

    def build_snapshot(self) -> Snapshot:
        lab, world = self.lab, self.lab.sim.world
        maker, learner = lab.maker, lab.maker.learner
        decision = lab.learning.decision
        records = lab.learning.records
        self._version += 1
        robots = []
        for body, driver in zip(world.robots, lab.sim.drivers):
            fb = driver.feedback()
            robots.append(RobotState(body.name, body.kind, *body.position, body.body.angle, body.base, fb.mean_force_on_box, fb.phase))
        state_cfg = self.config.state
        obs = decision.observation if decision is not None else maker.observe(world.view())
        times = list(self._step_times)
        return Snapshot(
            version=self._version,
            scenario=self.scenario_name,
            algorithm=self.algorithm,
            mode=self.mode,
            seed=self.seed,
            running=self.running,
            steps_per_s=self.steps_per_s,
            measured_steps_per_s=len(times) / sum(times) if times and sum(times) > 0 else 0.0,
            random_blocks=self.random_blocks,
            rl_probability=maker.arbitrator.rl_probability,
            epsilon=learner.config.epsilon,
            mu=learner.config.mu,
            tau=learner.tau,
            round=self.round,
            step=len(records),
            last_reward=records[-1].reward if records else 0.0,
            round_reward=float(sum(r.reward for r in records)),
            arena=(world.width, world.height),
            box=world.box_pose(),
            box_size=world.box_size,
            goal=world.goal,
            goal_tolerance=world.scenario.goal.tolerance,
            detection_radius=detection_radius(world.box_size, state_cfg),
            robots=tuple(robots),
            obstacles=world.obstacles(),
            trail=np.array(self._trail, dtype=float).reshape(-1, 2),
            sectors=obs.sectors(state_cfg.n_sectors),
            state=obs.index,
            mechanism=decision.mechanism if decision is not None else None,
            actions=self._action_names,
            q=q_views(
                learner, [t.get(obs.index) for t in learner.tables], learner.tau, decision.joint if decision is not None else None,
                learner.sweep_ok(obs.removable_in_path),
            ),
            visited=self._visited_grid.copy(),
            current_cell=(obs.theta_bin, bin(obs.code).count("1")),
            ga=self._last_ga,
            counts=dict(maker.counts),
            round_steps=tuple(self.round_steps),
            round_rewards=tuple(self.round_rewards),
            round_untrained=tuple(self.round_untrained),
            keep_obstacles=self.keep_obstacles,
            recording=None if self.recording is None else self.recording.steps,
            recording_saved=self.recording_saved,
            scenarios=self.scenarios,
            knowledge_bases=self.knowledge_bases,
            agents=tuple(lab.bus.agents),
            messages=tuple(
                MessageLine(m.seq, m.step, m.sender, m.recipient, m.kind, m.summary) for m in list(lab.bus.log)[-MESSAGES_SHOWN:]
            ),
            camera=_camera_image(lab),
            vision=_vision_status(lab),
        )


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
    source = lab.vision.source
    status = getattr(source, "status", None)
    if status is None:
        return None
    reason = getattr(source, "reason", "")
    return f"{status}: {reason}" if reason else status


def detection_radius(box_size: tuple[float, float], state_cfg) -> float:
    """The detection circle drawn around the box: the range is counted from the outline (our
    reading) or from the centre (the literal one); drawn from the half-diagonal out."""
    half_diagonal = 0.5 * math.hypot(*box_size)
    if state_cfg.measured_from == "outline":
        return half_diagonal + state_cfg.detection_range
    return max(state_cfg.detection_range, half_diagonal)


def q_views(learner: QLearner, blocks: list[np.ndarray], tau: float, joint: tuple[int, ...] | None, sweep_ok: bool) -> tuple[QView, ...]:
    """Each table's Q values in a state, from its ``blocks`` there (``QTable.get``): robot 1
    over a1; under `sequential` robot i over (a(i-1), ai) given the actions before; a team
    table over its last two robots' actions. With the cell of the actions chosen and, row by
    row, the Boltzmann distribution at ``tau`` the last choice is drawn from given the row's action."""
    views = []
    for i, block in enumerate(blocks):
        block = np.array(block, dtype=float)
        if learner.algorithm == "team":
            block = _joint_array(learner, block)
        if block.ndim == 1:
            values = block
            chosen = (joint[i],) if joint is not None else ()
        else:
            d = block.ndim
            before = joint[: d - 2] if joint is not None else (0,) * (d - 2)
            values = block[before]
            chosen = (joint[d - 2], joint[d - 1]) if joint is not None else ()
        rows = values.copy() if values.ndim == 2 else values[None, :].copy()
        if not sweep_ok:
            rows[:, learner.actions.sweep] = -np.inf
        probabilities = np.zeros_like(rows)
        for k, row in enumerate(rows):
            if np.isfinite(row).any():
                probabilities[k] = boltzmann_probabilities(row.tolist(), tau)
        probabilities = probabilities.reshape(values.shape)
        label = "team" if learner.algorithm == "team" else learner.robots[i].name
        views.append(QView(label, values, chosen, probabilities))
    return tuple(views)


def _joint_array(learner, values: np.ndarray) -> np.ndarray:
    """A team table (one value per feasible joint action) as an array over (a1, ..., an)."""
    full = np.full((learner.actions.size,) * len(learner.robots), -np.inf)
    for k, joint in enumerate(learner.joints):
        full[joint] = values[k]
    return full
