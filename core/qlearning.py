"""Sequential Q-learning (paper section 4.1, eq. 1) and the `single` and `team` baselines.

Each learner keeps Q tables that hold only the states visited: one dense block of Q values
per visited state, shaped by what the table is conditioned on. Robot i of `sequential` has
Q_i(s, a1 .. ai), a block of shape (A,) * i; `single` has Q_i(s, a_i); `team` one joint
Q(s, a1 .. an) over the non-conflicting joint actions. Entries start at 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .actions import ActionSet
from .sampling import UniformStream, boltzmann_draw
from .schema import ConfigError, bounded
from .team import RobotSpec, sweep_roles, team_can_sweep

ALGORITHMS = ("sequential", "single", "team")
TAU_ON_LOAD = ("restart", "restore")
SEQUENTIAL_TABLES = ("conditioned", "own")  # the paper's two readings of sequential's tables (docs/paper.md)
SEQUENTIAL_NEXT_MAX = ("joint", "along_sequence")


@dataclass(frozen=True)
class LearningConfig:
    """Q-learning parameters (paper section 6.1)."""

    algorithm: str = bounded(choices=ALGORITHMS, doc="sequential (the paper's), single or team (baselines)")
    epsilon: float = bounded(gt=0, lt=1, doc="learning rate of eq. 1 (paper: 0.9)")
    mu: float = bounded(gt=0, lt=1, doc="discount rate of eq. 1 (paper: 0.8)")
    tau0: float = bounded(gt=0, doc="initial Boltzmann temperature (paper: 0.99)")
    tau_decay: float = bounded(gt=0, le=1, doc="tau <- tau * tau_decay after every step (paper: 0.999)")
    tau_min: float = bounded(gt=0, doc="floor of tau, keeps exp finite (our reading)")
    tau_on_load: str = bounded(
        choices=TAU_ON_LOAD, default="restart",
        doc="a round that starts from a knowledge base starts at tau0 (restart, the paper's listing) or at the saved tau (restore)",
    )  # fmt: skip
    sequential_tables: str = bounded(
        choices=SEQUENTIAL_TABLES, default="conditioned",
        doc="sequential: robot i keeps Q_i(s, a_1 .. a_i), conditioned on its predecessors' actions as eq. 1 writes it "
        "(conditioned), or Q_i(s, a_i) as the paper's listing declares it, the predecessors' choices only taking options away (own)",
    )  # fmt: skip
    sequential_next_max: str = bounded(
        choices=SEQUENTIAL_NEXT_MAX, default="joint",
        doc="sequential: robot i's max over s' in eq. 1 runs over all its entries (joint: every predecessors' action, as eq. 1 "
        "writes it) or along its predecessors' greedy choices in s' (along_sequence)",
    )  # fmt: skip

    def validate(self) -> None:
        if self.tau_min > self.tau0:
            raise ConfigError("tau_min", f"must be <= tau0 ({self.tau0:g}), got {self.tau_min:g}")


@dataclass(frozen=True)
class QBlock:
    """One table's Q values in one state, laid out over the robots' actions: (a1 .. ai) for robot
    i of `sequential`, (ai,) under `single`, (a1 .. an) for the `team` table (-inf where a joint
    action cannot be chosen)."""

    table: str  # whose table: a robot's name, or "team"
    values: np.ndarray


class QTable:
    """Q values of the visited states only: state index -> dense block shaped like ``template``.

    The template is 0 where an entry is a feasible (non-conflicting) action sequence and
    -inf where it can never be chosen, so a plain max over a block is the max over feasible
    actions. Entries whose first index is ``n_without_sweep`` or more involve the sweep,
    which is feasible only while a removable obstacle is in the path.
    """

    def __init__(self, template: np.ndarray, n_without_sweep: int):
        template.setflags(write=False)
        self.template = template
        self.shape = template.shape
        self.n_without_sweep = n_without_sweep
        self.blocks: dict[int, np.ndarray] = {}
        # state -> which entries learning has ever set (coverage). A file holds values only, so
        # after a load the entries that are not 0 count as set: a lower bound, exact unless an
        # update happened to leave an entry at 0.
        self.updated: dict[int, np.ndarray] = {}
        self._feasible_per_block = int(np.isfinite(template).sum())
        # state -> [max without sweep, max with sweep], None once stale: the max over a block
        # is needed every step and changes only when an update lowers the current maximum.
        self._best: dict[int, list[float | None]] = {}
        self.on_set: Callable[[int, tuple[int, ...], float], None] | None = None  # told every write (recordings)

    def __getstate__(self) -> dict:
        """Copies (a knowledge base kept aside, a pickled learner) are not watched by whoever
        watched the original."""
        return {**self.__dict__, "on_set": None}

    def get(self, state: int) -> np.ndarray:
        """The block of ``state``; the (read-only) template if it was never visited."""
        return self.blocks.get(state, self.template)

    def touched(self, state: int, row: tuple[int, ...]) -> bool:
        """Has learning ever set an entry of ``state``'s block under ``row`` (a prefix of an entry; () the whole block)?"""
        marks = self.updated.get(state)
        return marks is not None and bool(marks[row].any())

    def value(self, state: int, entry: tuple[int, ...]) -> float:
        return float(self.blocks.get(state, self.template)[entry])

    def feasible(self, entry: tuple[int, ...]) -> bool:
        """Could ``entry`` ever be chosen (it is not -inf in the template)?"""
        return self.template[entry] == 0.0

    def coverage(self) -> float:
        """Of the feasible entries of the states learning has updated, the share it has ever
        updated; 0 before the first update."""
        if not self.updated:
            return 0.0
        return sum(int(m.sum()) for m in self.updated.values()) / (self._feasible_per_block * len(self.updated))

    def best(self, state: int, sweep_ok: bool) -> float:
        """Max of Q over the feasible entries of ``state``."""
        block = self.blocks.get(state)
        if block is None:
            return 0.0
        cached = self._best[state]
        k = 1 if sweep_ok else 0
        value = cached[k]
        if value is None:
            value = cached[k] = float(block.max() if sweep_ok else block[: self.n_without_sweep].max())
        return value

    def set(self, state: int, entry: tuple[int, ...], value: float) -> None:
        """Q(state, entry) <- value, keeping the cached maxima right."""
        block = self.blocks.get(state)
        if block is None:
            block = self.blocks[state] = self.template.copy()
            self._best[state] = [None, None]
        old = float(block[entry])
        block[entry] = value
        if self.on_set is not None:
            self.on_set(state, entry, value)
        marks = self.updated.get(state)
        if marks is None:
            marks = self.updated[state] = np.zeros(self.shape, dtype=bool)
        marks[entry] = True
        cached = self._best[state]
        # Index 0 (without sweep) covers only entries whose first action is a push.
        for k in (0, 1) if entry[0] < self.n_without_sweep else (1,):
            if cached[k] is None:
                continue
            if value >= cached[k]:
                cached[k] = value
            elif old == cached[k]:
                cached[k] = None

    def __len__(self) -> int:
        return len(self.blocks)

    @property
    def nbytes(self) -> int:
        return sum(b.nbytes for b in self.blocks.values())

    def to_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        states = np.array(sorted(self.blocks), dtype=np.int64)
        values = np.stack([self.blocks[s] for s in states.tolist()]) if len(states) else np.zeros((0, *self.shape))
        return states, values

    def check_arrays(self, states: np.ndarray, values: np.ndarray) -> None:
        """Raise ``ValueError`` unless (states, values) could have come from ``to_arrays``."""
        if states.dtype != np.int64 or states.ndim != 1 or values.dtype != np.float64:
            raise ValueError("wrong data types")
        if values.shape != (len(states), *self.shape):
            raise ValueError(f"shape {values.shape}, expected {(len(states), *self.shape)}")
        if len(np.unique(states)) != len(states) or (len(states) and states.min() < 0):
            raise ValueError("invalid state indices")
        infeasible = np.isneginf(self.template)
        if not (np.isneginf(values) == infeasible).all() or not np.isfinite(values[:, ~infeasible]).all():
            raise ValueError("values must be finite where feasible and -inf elsewhere")

    def load_arrays(self, states: np.ndarray, values: np.ndarray) -> None:
        """Replace every block by those of ``to_arrays``' output."""
        self.check_arrays(states, values)
        self.blocks = {int(s): np.array(v, dtype=np.float64) for s, v in zip(states.tolist(), values)}
        self._best = {s: [None, None] for s in self.blocks}
        self.updated = {s: np.isfinite(b) & (b != 0.0) for s, b in self.blocks.items()}


class QLearner:
    """What the three algorithms share: the tau schedule, the update of eq. 1, the random stream."""

    algorithm = ""

    def __init__(self, config: LearningConfig, actions: ActionSet, robots: tuple[RobotSpec, ...], rng: np.random.Generator):
        if not robots:
            raise ValueError("a team needs at least one robot")
        self.config = config
        self.actions = actions
        self.robots = robots
        self.can_sweep = team_can_sweep(robots)
        self.tau = config.tau0
        self.steps = 0
        self._uniform = UniformStream(rng)
        self.tables: list[QTable] = []

    def continue_from(self, previous: QLearner) -> None:
        """Take over what ``previous`` has learned (tables, tau, step count): continuous learning
        across rounds, each with a random stream of its own."""
        if previous.meaning() != self.meaning():
            raise ValueError("cannot continue from a learner of another setup")
        self.tables, self.tau, self.steps = previous.tables, previous.tau, previous.steps

    def end_step(self) -> None:
        """tau <- tau * decay, with the floor tau_min (paper section 4.1; docs/paper.md)."""
        self.tau = max(self.tau * self.config.tau_decay, self.config.tau_min)
        self.steps += 1

    def credit(self, joint: tuple[int, ...], blocked: tuple[bool, ...]) -> tuple[int, ...]:
        """What the step's update is credited to: the joint action chosen, except that a robot
        that was blocked (another robot had its spot) pushed nothing: it is credited with holding.
        Under a sequence, a sweep is the first robot's choice for the team, as its table holds it."""
        hold = self.actions.hold
        return tuple(hold if stopped else a for a, stopped in zip(joint, blocked))

    def q_update(self, table: QTable, state: int, entry: tuple[int, ...], reward: float, best_next: float) -> None:
        """Eq. 1: Q(s, a) <- (1 - eps) Q(s, a) + eps (r + mu max_a' Q(s', a')).

        An entry the table cannot hold (a robot credited with holding where holding is not an
        action it can choose) is not learned: the robot did nothing it could have chosen."""
        if not table.feasible(entry):
            return
        eps, mu = self.config.epsilon, self.config.mu
        table.set(state, entry, (1.0 - eps) * table.value(state, entry) + eps * (reward + mu * best_next))

    def sweep_ok(self, removable_in_path: bool) -> bool:
        return removable_in_path and self.can_sweep

    def _draw(self, table: QTable, state: int, prefix: tuple[int, ...], sweep_col: int, sweep_ok: bool) -> int:
        """Boltzmann choice from the row of ``table`` after ``prefix``; sweep only when ``sweep_ok``."""
        q = table.get(state)[prefix].tolist()
        if not sweep_ok:
            q[sweep_col] = -math.inf
        return boltzmann_draw(q, self.tau, self._uniform.next())

    def snap(self, moves: tuple[tuple[float, float, float], ...]) -> tuple[int, ...]:
        """The joint discrete action nearest to a continuous push strategy, one robot after another
        and excluding what conflicts with the predecessors (GA feeds RL, paper section 4.3): two robots are
        never credited with one spot, under any algorithm."""
        joint: tuple[int, ...] = ()
        for alpha, beta, force in moves:
            joint += (self.actions.nearest(alpha, beta, force, self.actions.available(joint, False)),)
        return joint

    def sweep_joint(self) -> tuple[int, ...]:
        """The joint action of the sweep individual: the first robot sweeps (for the team, see
        ``sweep_roles``), the others hold."""
        return (self.actions.sweep,) + (self.actions.hold,) * (len(self.robots) - 1)

    def select(self, state: int, removable_in_path: bool) -> tuple[int, ...]:
        raise NotImplementedError

    def blind(self, state: int, joint: tuple[int, ...]) -> tuple[bool, ...]:
        """Per table: had learning never set an entry of the row ``joint`` was drawn from in
        ``state`` (so that the choice was uniform among what was allowed, however greedy)? The row is
        a table's whole block, but under the conditioned reading of sequential: there it is the
        block under the robot's predecessors' actions."""
        return tuple(not table.touched(state, self.row_of(i, joint)) for i, table in enumerate(self.tables))

    def row_of(self, robot: int, joint: tuple[int, ...]) -> tuple[int, ...]:
        """The prefix of an entry of table ``robot`` that its row in a state is under (``blind``)."""
        return ()

    def update(self, state: int, joint: tuple[int, ...], reward: float, next_state: int, next_removable: bool) -> None:
        raise NotImplementedError

    def q_blocks(self, blocks: Sequence[np.ndarray], joint: tuple[int, ...] | None = None) -> tuple[QBlock, ...]:
        """Each table's block in one state (``QTable.get``, or a recording's), as a ``QBlock``;
        ``joint``: the joint action chosen in it, when the blocks are to show what it was drawn from."""
        return tuple(QBlock(robot.name, np.array(block, dtype=float)) for robot, block in zip(self.robots, blocks))

    def q_blocks_at(self, state: int, joint: tuple[int, ...] | None = None) -> tuple[QBlock, ...]:
        """The tables' Q values in ``state`` (copies); ``joint`` as for ``q_blocks``."""
        return self.q_blocks([table.get(state) for table in self.tables], joint)

    def meaning(self) -> dict:
        """What fixes the meaning of this learner's tables, for knowledge-base fingerprints."""
        return {
            "algorithm": self.algorithm,
            "robots": [[r.name, r.kind, r.can_sweep] for r in self.robots],
            "actions": self.actions.meaning(),
            "table_shapes": [list(t.shape) for t in self.tables],
        }


class SequentialQLearner(QLearner):
    """The paper's sequential Q-learning: robot i sees a1 .. a(i-1) and avoids conflicts with them.

    Its tables, in the paper's two readings (``LearningConfig.sequential_tables``, docs/paper.md):
    ``conditioned``, Q_i(s, a1 .. ai) as eq. 1 writes it, a block of shape (A,) * i per state; or
    ``own``, Q_i(s, ai) as the listing declares it, one row per state like `single`'s, the
    predecessors' choices only taking options away (D_i = L_i minus what conflicts with them).
    """

    algorithm = "sequential"

    def __init__(self, config, actions, robots, rng):
        super().__init__(config, actions, robots, rng)
        self.own = config.sequential_tables == "own"
        template = _own_template if self.own else _sequence_template
        self.tables = [QTable(template(actions, i + 1), actions.n_push) for i in range(len(robots))]

    def select(self, state, removable_in_path):
        sweep_ok = self.sweep_ok(removable_in_path)
        chosen: tuple[int, ...] = ()
        for robot in range(len(self.tables)):
            chosen += (self.choose(robot, state, chosen, sweep_ok),)
        return chosen

    def choose(self, robot: int, state: int, predecessors: tuple[int, ...], sweep_ok: bool) -> int:
        """Robot ``robot``'s choice in ``state``, knowing its predecessors' ``predecessors``: one
        turn of ``select`` (or of an environment that asks the robots in turn, ``pushlab.env``)."""
        if self.own:
            return boltzmann_draw(self._row(robot, state, predecessors, sweep_ok).tolist(), self.tau, self._uniform.next())
        return self._draw(self.tables[robot], state, predecessors, self.actions.sweep, sweep_ok)

    def update(self, state, joint, reward, next_state, next_removable):
        best_next = self._next_values(next_state, self.sweep_ok(next_removable))
        for i, table in enumerate(self.tables):
            self.q_update(table, state, (joint[i],) if self.own else joint[: i + 1], reward, best_next[i])

    def row_of(self, robot, joint):
        return () if self.own else joint[:robot]

    def q_blocks(self, blocks, joint=None):
        """Under ``own``, with ``joint``, robot i's row without what its predecessors' choices in
        it took away (-inf there): the row it drew from. (Conditioned blocks show it by their rows.)"""
        views = super().q_blocks(blocks, joint)
        if not self.own or joint is None:
            return views
        allowed = [self.actions.available(tuple(joint[:i]), True) for i in range(len(views))]
        return tuple(QBlock(v.table, np.where(ok, v.values, -np.inf)) for v, ok in zip(views, allowed))

    def meaning(self) -> dict:
        # A knowledge base of the conditioned reading says nothing of it (files from before the choice are that reading).
        return {**super().meaning(), "sequential_tables": "own"} if self.own else super().meaning()

    def _next_values(self, state: int, sweep_ok: bool) -> list[float]:
        """Each robot's max over a' of Q_i(s', a') in eq. 1: over all its entries (``joint``), or
        along its predecessors' greedy choices in s', each robot taking the best of what is left
        to it (``along_sequence``)."""
        if self.config.sequential_next_max == "joint":
            return [table.best(state, sweep_ok) for table in self.tables]
        values, greedy = [], ()
        for robot in range(len(self.tables)):
            row = self._row(robot, state, greedy, sweep_ok)
            best = int(np.argmax(row))
            values.append(float(row[best]))
            greedy += (best,)
        return values

    def _row(self, robot: int, state: int, predecessors: tuple[int, ...], sweep_ok: bool) -> np.ndarray:
        """Robot ``robot``'s Q values in ``state`` after ``predecessors``, -inf where it may not choose (D_i)."""
        block = self.tables[robot].get(state)
        return np.where(self.actions.available(predecessors, sweep_ok), block if self.own else block[predecessors], -np.inf)


class SingleAgentQLearner(QLearner):
    """Conventional single-agent Q-learning per robot: Q_i(s, a_i), no knowledge of the others."""

    algorithm = "single"

    def __init__(self, config, actions, robots, rng):
        super().__init__(config, actions, robots, rng)
        self.tables = []
        for robot in robots:
            template = np.where(actions.unconstrained(robot.can_sweep), 0.0, -np.inf)
            self.tables.append(QTable(template, actions.n_push))

    def select(self, state, removable_in_path):
        return tuple(
            self._draw(table, state, (), self.actions.sweep, removable_in_path and robot.can_sweep)
            for robot, table in zip(self.robots, self.tables)
        )

    def update(self, state, joint, reward, next_state, next_removable):
        for robot, table, a in zip(self.robots, self.tables, joint):
            # (Holding is never a robot's own choice here: a robot credited with it learns nothing.)
            best = table.best(next_state, next_removable and robot.can_sweep)
            self.q_update(table, state, (a,), reward, best)

    def credit(self, joint, blocked):
        """Each table holds its robot's own action: credit each robot with what it executed (the
        sweeper with the sweep, the others with holding; a blocked robot with holding)."""
        acts = self.actions
        return super().credit(sweep_roles(joint, acts.sweep, acts.hold, self.robots), blocked)


class TeamQLearner(QLearner):
    """Littman's team Q-learning: one table over the non-conflicting joint actions."""

    algorithm = "team"

    def __init__(self, config, actions, robots, rng):
        super().__init__(config, actions, robots, rng)
        # Enumeration order puts the one sweep-led joint action last.
        self.joints = list(_sequences(actions, len(robots)))
        self.joint_index = {j: k for k, j in enumerate(self.joints)}
        self.tables = [QTable(np.zeros(len(self.joints)), len(self.joints) - 1)]

    def select(self, state, removable_in_path):
        k = self._draw(self.tables[0], state, (), len(self.joints) - 1, self.sweep_ok(removable_in_path))
        return self.joints[k]

    def update(self, state, joint, reward, next_state, next_removable):
        k = self.joint_index.get(joint)
        if k is None:
            return  # a robot was blocked: the team did not execute any joint action it can choose
        table = self.tables[0]
        self.q_update(table, state, (k,), reward, table.best(next_state, self.sweep_ok(next_removable)))

    def q_blocks(self, blocks, joint=None):
        """The one table's values (one per feasible joint action) as an array over (a1, ..., an)."""
        (values,) = blocks
        full = np.full((self.actions.size,) * len(self.robots), -np.inf)
        for k, joint in enumerate(self.joints):
            full[joint] = values[k]
        return (QBlock("team", full),)


def _sequences(actions: ActionSet, length: int):
    """Every non-conflicting sequence of ``length`` actions (sweep allowed), in index order."""
    def extend(prefix):
        if len(prefix) == length:
            yield prefix
            return
        for a in np.flatnonzero(actions.available(prefix, True)).tolist():
            yield from extend(prefix + (a,))

    return extend(())


def _own_template(actions: ActionSet, length: int) -> np.ndarray:
    """0 at every action the robot at place ``length`` of the sequence may ever choose, -inf elsewhere."""
    feasible = np.zeros(actions.size, dtype=bool)
    for seq in _sequences(actions, length):
        feasible[seq[-1]] = True
    return np.where(feasible, 0.0, -np.inf)


def _sequence_template(actions: ActionSet, length: int) -> np.ndarray:
    """0 at every feasible (a1 .. a_length), -inf elsewhere."""
    template = np.full((actions.size,) * length, -np.inf)
    for seq in _sequences(actions, length):
        template[seq] = 0.0
    return template


LEARNERS = {cls.algorithm: cls for cls in (SequentialQLearner, SingleAgentQLearner, TeamQLearner)}


def make_learner(
    config: LearningConfig, actions: ActionSet, robots: tuple[RobotSpec, ...], rng: np.random.Generator, algorithm: str | None = None
) -> QLearner:
    """The learner of ``algorithm`` (default: the config's)."""
    name = algorithm or config.algorithm
    if name not in LEARNERS:
        raise ValueError(f"unknown algorithm {name!r} (choose from {', '.join(ALGORITHMS)})")
    return LEARNERS[name](config, actions, robots, rng)
