"""The in-process message bus the agents talk through (paper section 3).

Delivery is synchronous and in order: a message sent while another is being handled
waits in a queue, so handlers never nest. A bus made with a log keeps the latest messages
in it, bounded, for the console to show, so a student can watch the architecture work.

The bus carries about ten messages per decision step and nearly none of them is ever read
by a person, so sending is kept cheap: a message's one-line summary can be given as a
function of its payload, called only when someone reads ``summary``, and a bus without a
log (runs, training, experiments, benchmarks: nobody reads it) keeps nothing.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any, Protocol

BROADCAST = "*"

Summary = str | Callable[[Any], str]  # a line for people, or how to write it from the payload


class Message:
    """One message as it was sent. Its fields are not to be changed once it is on the bus."""

    __slots__ = ("seq", "step", "sender", "recipient", "kind", "_summary", "payload")

    def __init__(self, seq: int, step: int, sender: str, recipient: str, kind: str, summary: Summary, payload: Any = None):
        self.seq = seq
        self.step = step
        self.sender = sender
        self.recipient = recipient  # an agent's name, or BROADCAST
        self.kind = kind  # what it is about: any string to the bus (the agents send MessageKind)
        self._summary = summary
        self.payload = payload

    @property
    def summary(self) -> str:
        """One line for people, written the first time it is read (payloads are immutable)."""
        summary = self._summary
        if not isinstance(summary, str):
            summary = self._summary = summary(self.payload)
        return summary

    def __repr__(self) -> str:
        return f"Message({self.seq}, step {self.step}, {self.sender} -> {self.recipient}, {self.kind}: {self.summary})"


class Agent(Protocol):
    name: str

    def receive(self, message: Message) -> None: ...


class MessageBus:
    """The agents' bus; ``log_size``: how many of the latest messages ``log`` keeps (0: none)."""

    def __init__(self, log_size: int = 0):
        self.agents: dict[str, Agent] = {}
        self.log: deque[Message] = deque(maxlen=log_size)
        self._logging = log_size > 0
        self.step = 0
        self._seq = 0
        # Handlers are looked up once, at registration: (name, handler) for broadcasts, and by name.
        self._everyone: list[tuple[str, Callable[[Message], None]]] = []
        self._handler: dict[str, Callable[[Message], None]] = {}
        self._queue: deque[tuple[Message, Callable[[Message], None] | None]] = deque()
        self._delivering = False

    def register(self, agent: Agent) -> None:
        if agent.name in self.agents:
            raise ValueError(f"two agents named {agent.name!r}")
        self.agents[agent.name] = agent
        self._handler[agent.name] = agent.receive
        self._everyone.append((agent.name, agent.receive))

    def send(self, sender: str, recipient: str, kind: str, summary: Summary, payload: Any = None) -> None:
        """Deliver the message (after those already waiting), and log it if the bus keeps a log.
        ``summary``: a line for people, or a function writing it from ``payload``, called only if
        the line is read."""
        if recipient == BROADCAST:
            handler = None
        else:
            handler = self._handler.get(recipient)
            if handler is None:
                raise ValueError(f"no agent named {recipient!r}")
        self._seq += 1
        message = Message(self._seq, self.step, sender, recipient, kind, summary, payload)
        if self._logging:
            self.log.append(message)
        queue = self._queue
        if self._delivering:
            queue.append((message, handler))
            return
        self._delivering = True
        try:
            while True:
                if handler is None:
                    sender = message.sender
                    for name, receive in self._everyone:
                        if name != sender:
                            receive(message)
                else:
                    handler(message)
                if not queue:
                    break
                message, handler = queue.popleft()
        finally:
            self._delivering = False
