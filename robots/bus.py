"""The in-process message bus the agents talk through (SPEC 7).

Delivery is synchronous and in order: a message sent while another is being handled
waits in a queue, so handlers never nest. Every message is kept in a bounded log that
the console shows, so a student can watch the architecture work.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, Protocol

BROADCAST = "*"


@dataclass(frozen=True)
class Message:
    seq: int
    step: int
    sender: str
    recipient: str  # an agent's name, or BROADCAST
    kind: str
    summary: str  # one line for people
    payload: Any = None


class Agent(Protocol):
    name: str

    def receive(self, message: Message) -> None: ...


class MessageBus:
    def __init__(self, log_size: int = 500):
        self.agents: dict[str, Agent] = {}
        self.log: deque[Message] = deque(maxlen=log_size)
        self.step = 0
        self._seq = 0
        self._queue: deque[Message] = deque()
        self._delivering = False

    def register(self, agent: Agent) -> None:
        if agent.name in self.agents:
            raise ValueError(f"two agents named {agent.name!r}")
        self.agents[agent.name] = agent

    def send(self, sender: str, recipient: str, kind: str, summary: str, payload: Any = None) -> None:
        if recipient != BROADCAST and recipient not in self.agents:
            raise ValueError(f"no agent named {recipient!r}")
        self._seq += 1
        message = Message(self._seq, self.step, sender, recipient, kind, summary, payload)
        self.log.append(message)
        self._queue.append(message)
        if self._delivering:
            return
        self._delivering = True
        try:
            while self._queue:
                self._deliver(self._queue.popleft())
        finally:
            self._delivering = False

    def _deliver(self, message: Message) -> None:
        if message.recipient == BROADCAST:
            for name, agent in self.agents.items():
                if name != message.sender:
                    agent.receive(message)
        else:
            self.agents[message.recipient].receive(message)
