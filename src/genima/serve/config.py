"""Config of ``genima serve``."""

from __future__ import annotations

from dataclasses import dataclass

from genima.agents import AGENTS
from genima.agents.options import AgentOptions
from genima.config import choice, value

#: Agents a server can run: every agent but those that read the simulator's internals.
SERVABLE: tuple[str, ...] = tuple(name for name, spec in AGENTS.items() if not spec.privileged)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


@dataclass
class ServeConfig(AgentOptions):
    """``genima serve``: a trained agent behind a WebSocket policy server (wire format: genima.serve.protocol).

    The agent keys (:class:`~genima.agents.options.AgentOptions`) are ``genima eval``'s. The server has no
    authentication or encryption: it listens on loopback unless ``host`` says otherwise (then it warns); reach it
    from another machine through an SSH tunnel rather than an open port.
    """

    agent: str = choice("genima", *SERVABLE, help="the agent served (genima.agents.AGENTS, privileged ones excluded)")
    host: str = value(DEFAULT_HOST, help="address to listen on; another than loopback is open to anyone who can "
                                         "reach it (no authentication)")
    port: int = value(DEFAULT_PORT, ge=0, le=65535, help="TCP port; 0 = any free port (logged)")
    calibration: str = value("", help="the rig's calibration file: sets the image size clients send and gives the "
                                      "cameras to agents that need them (geometric) when clients send none")
    image_size: int = value(128, ge=16, help="square views clients send, pixels (without a calibration file)")
    max_message_mb: float = value(16.0, gt=0, help="largest message accepted; a larger one closes the connection")
