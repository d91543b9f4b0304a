"""How the environments render: ``rgb_array`` through the virtual camera, ``ansi`` as a line of
text, ``human`` as the lab console on the running environment (with ``human_port``) or nothing.

``human`` never needs a display: PettingZoo's render test builds every environment with it.
Given ``human_port``, the console (``pushlab serve``'s, read-only here: the environment's agents
drive the lab) serves on 127.0.0.1 at that port and shows each world step as it happens.
"""

from __future__ import annotations

from .episode import Episode

RENDER_MODES = ("human", "rgb_array", "ansi")
METADATA = {"name": "pushlab_boxpush_v0", "render_modes": list(RENDER_MODES), "render_fps": 10}


class Renderer:
    def __init__(self, episode: Episode, mode: str | None, human_port: int | None):
        if mode is not None and mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {', '.join(RENDER_MODES)} or None, got {mode!r}")
        if human_port is not None and mode != "human":
            raise ValueError("human_port serves the console for render_mode='human' only")
        self.episode = episode
        self.mode = mode
        self.console = None
        if human_port is not None:
            from ..app.console.watched import WatchedConsole  # the console's server and threads, only when asked for

            try:
                self.console = WatchedConsole(episode.lab, episode.scenario.name, human_port)
            except OSError as error:  # taken, or not a port
                raise ValueError(f"human_port={human_port}: the console cannot serve there ({error})") from None

    def shown(self, last: tuple[int, ...]) -> None:
        """A world step has happened (or a round begun): the console shows it."""
        if self.console is not None:
            self.console.show(self.episode.lab)

    def render(self, last: tuple[int, ...]):
        if self.mode == "rgb_array":
            return self.episode.rgb()
        if self.mode == "ansi":
            return self.episode.text(last)
        return None

    def close(self) -> None:
        if self.console is not None:
            self.console.close()
            self.console = None
