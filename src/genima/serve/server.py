"""``genima serve``: a trained agent behind a WebSocket policy server, queried by a robot (or the simulator).

Each connection is one robot: it gets its own agent (its own episode state: goal, temporal ensemble, fit
history) over models loaded once, and that agent is dropped when the connection ends, however it ends. Requests
are answered in order per connection; inference runs on one worker thread shared by all connections (one model,
one device: queries from several robots queue rather than contend), so the event loop keeps reading, answering
pings and noticing disconnects while a model runs. A client that disconnects while its query waits for the model
has it cancelled; one that disconnects during inference has the result dropped.

Bad requests (:mod:`genima.serve.protocol`: a malformed frame, a wrong image size or view count, a non-finite
joint state, an agent that refuses the input) get an ``error`` reply naming the field, and the server goes on.
It has no authentication or encryption, so it listens on 127.0.0.1 unless told otherwise, and warns then.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import ipaddress
import signal
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from genima.agents.base import Agent, Observation
from genima.constants import NUM_JOINTS, VIEW_ORDER
from genima.errors import GenimaError
from genima.log import get_logger
from genima.serve.config import DEFAULT_HOST, DEFAULT_PORT, ServeConfig
from genima.serve.protocol import SCHEMA, VERSION, Message, ProtocolError, decode, encode, error_frame, expect_fields
from genima.signals import STOP_SIGNALS, Terminated

log = get_logger("genima.serve")

_ACT_FIELDS = ("goal", "task", "step", "gripper_open", "want_targets")
_ACT_ARRAYS = ("views", "joint_positions", "intrinsics", "extrinsics")


class ServeError(GenimaError):
    """A server that cannot start: an agent that cannot be served, an address that cannot be bound."""


@dataclass(frozen=True)
class Checkpoints:
    """The checkpoints an agent is built from (files or training out_dirs; see :func:`genima.agents.build_agent`)."""

    diffusion: str = ""
    controller: str = ""


@dataclass
class Session:
    """One connection's agent and episode."""

    agent: Agent
    goal: str = ""
    task: str = ""
    queries: int = 0


@dataclass
class _Timing:
    received: float
    decoded: float = 0.0
    submitted: float = 0.0
    started: float = 0.0
    finished: float = 0.0
    parts: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"decode": self.decoded - self.received, "queue": self.started - self.submitted,
                "inference": self.finished - self.started, "parts": self.parts,
                "server": time.perf_counter() - self.received}


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # a host name: it may resolve anywhere
        return False


class PolicyServer:
    """Serves agents made by ``make_agent`` (one per connection) on ``ws://host:port``.

    ``image_size`` (height, width) and the view count are what every ``act`` must send. With a ``rig``
    (:class:`~genima.rig.calibration.Rig`) the cameras of a query that carries none are computed from its joints,
    for agents that need them (geometric).
    """

    def __init__(self, make_agent: Callable[[], Agent], image_size: tuple[int, int], host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT, rig: Any = None, max_message_bytes: int = 16 * 2**20):
        self.make_agent, self.image_size = make_agent, (int(image_size[0]), int(image_size[1]))
        self.host, self.port, self.rig, self.max_message_bytes = host, port, rig, int(max_message_bytes)
        template = make_agent()
        if template.needs_env:
            raise ServeError(f"agent '{template.name}' reads the simulator's internals (the expert's plan); it cannot "
                             "be served")
        self.agent_name, self.describe = template.name, template.describe()
        #: the live connections' sessions (empty again once every client is gone)
        self.sessions: dict[int, Session] = {}
        self._executor = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="genima-infer")
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def hello(self) -> dict[str, Any]:
        from genima import __version__

        return {"server": f"genima {__version__}", "agent": self.agent_name, "describe": self.describe,
                "view_order": list(VIEW_ORDER), "image_size": list(self.image_size),
                "cameras_from_rig": self.rig is not None, "max_message_bytes": self.max_message_bytes}

    # --- running ------------------------------------------------------------------------------------------
    async def serve(self, ready: Callable[[str], None] | None = None) -> None:
        """Listen until :meth:`stop`; ``ready(url)`` is called once the port is bound (port 0: a free one)."""
        from websockets.asyncio.server import serve

        self._loop, self._stop = asyncio.get_running_loop(), asyncio.Event()
        try:
            server = await serve(self._connection, self.host, self.port, max_size=self.max_message_bytes,
                                 compression=None)  # images are raw pixels: deflate costs time, saves little
        except OSError as exc:
            raise ServeError(f"cannot listen on {self.host}:{self.port}: {exc.strerror or exc}") from None
        try:
            self.port = int(next(iter(server.sockets)).getsockname()[1])
            if not is_loopback(self.host):
                log.warning("listening on %s: this server has no authentication or encryption; anyone who can "
                            "reach this address can command the robot (prefer host=127.0.0.1 and an SSH tunnel)",
                            self.url)
            if ready is not None:
                ready(self.url)
            await self._stop.wait()
        finally:
            server.close()
            await server.wait_closed()
            self._executor.shutdown(wait=False, cancel_futures=True)

    def stop(self) -> None:
        """Stop serving (from any thread)."""
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)

    # --- one connection -----------------------------------------------------------------------------------
    async def _connection(self, connection: Any) -> None:
        from websockets.exceptions import ConnectionClosed

        key = id(connection)
        self.sessions[key] = session = Session(self.make_agent())
        peer = connection.remote_address
        log.info("client %s connected (%d connected)", peer, len(self.sessions))
        try:
            await connection.send(encode("hello", self.hello()))
            async for frame in connection:
                reply = await self._reply(session, frame, connection)
                if reply is None:  # the client left while its query ran
                    break
                await connection.send(reply)
        except ConnectionClosed:
            pass
        finally:
            del self.sessions[key]  # the agent and its episode go with the connection
            log.info("client %s gone after %d queries (%d connected)", peer, session.queries, len(self.sessions))

    async def _reply(self, session: Session, frame: bytes | str, connection: Any) -> bytes | None:
        timing = _Timing(received=time.perf_counter())
        request_id = None
        try:
            msg = decode(frame)
            request_id = msg.id
            if msg.type == "reset":
                return self._reset(session, msg)
            if msg.type == "info":
                expect_fields(msg, ())
                return encode("info", {"id": request_id, "episode_info": _jsonable(session.agent.episode_info())})
            if msg.type != "act":
                raise ProtocolError("type", f"unknown message type {msg.type!r} (requests: reset, act, info)")
            obs, want_targets = self._observation(session, msg)
        except ProtocolError as exc:
            return error_frame(exc.field, exc.message, request_id)
        except GenimaError as exc:  # the agent refused the goal (reset)
            return error_frame("agent", str(exc), request_id)
        except Exception as exc:
            return self._internal_error(exc, request_id, connection)
        timing.decoded = timing.submitted = time.perf_counter()
        work = asyncio.get_running_loop().run_in_executor(self._executor, self._act, session, obs, timing)
        closed = asyncio.ensure_future(connection.wait_closed())
        done, _ = await asyncio.wait({work, closed}, return_when=asyncio.FIRST_COMPLETED)
        if work not in done:
            work.cancel()  # never starts if it was still queued
            return None
        closed.cancel()
        try:
            chunk = work.result()
        except GenimaError as exc:  # the agent refused the input
            return error_frame("agent", str(exc), request_id)
        except Exception as exc:
            return self._internal_error(exc, request_id, connection)
        session.queries += 1
        arrays = {"chunk": chunk}
        if want_targets and session.agent.last_targets is not None:
            arrays["targets"] = np.ascontiguousarray(session.agent.last_targets, dtype=np.uint8)
        return encode("action", {"id": request_id, "step": obs.step, "timing": timing.to_dict()}, arrays)

    def _internal_error(self, exc: Exception, request_id: int | None, connection: Any) -> bytes:
        """A bug, not bad input: logged with its traceback, answered, and the server goes on."""
        log.error("request %s of client %s failed:\n%s", request_id, connection.remote_address,
                  "".join(traceback.format_exception(exc)))
        return error_frame("server", f"internal error: {type(exc).__name__}: {exc}", request_id)

    def _act(self, session: Session, obs: Observation, timing: _Timing) -> np.ndarray:
        timing.started = time.perf_counter()
        before = dict(session.agent.timings.seconds)
        try:
            return session.agent.act(obs)
        finally:
            timing.finished = time.perf_counter()
            timing.parts = {k: v - before.get(k, 0.0) for k, v in session.agent.timings.seconds.items()
                            if v != before.get(k, 0.0)}

    def _reset(self, session: Session, msg: Message) -> bytes:
        expect_fields(msg, ("goal", "task"))
        self._start_episode(session, _text(msg, "goal", required=True), _text(msg, "task"))
        return encode("ready", {"id": msg.id, "goal": session.goal})

    def _start_episode(self, session: Session, goal: str, task: str) -> None:
        session.agent.reset(goal)
        session.agent.timings.reset()
        session.agent.last_targets = None
        session.goal, session.task = goal, task

    def _observation(self, session: Session, msg: Message) -> tuple[Observation, bool]:
        """The agent's observation from an ``act`` request; :class:`ProtocolError` names the field at fault."""
        expect_fields(msg, _ACT_FIELDS, _ACT_ARRAYS)
        V, (H, W) = len(VIEW_ORDER), self.image_size
        views = msg.arrays.get("views")
        if views is None:
            raise ProtocolError("views", f"missing: ({V}, {H}, {W}, 3) uint8 images in the order {list(VIEW_ORDER)}")
        if views.dtype != np.uint8 or views.ndim != 4 or views.shape[-1] != 3:
            raise ProtocolError("views", f"must be (views, height, width, 3) uint8 RGB, got {views.dtype} "
                                         f"{list(views.shape)}")
        if views.shape[0] != V:
            raise ProtocolError("views", f"{views.shape[0]} views sent, the agent needs {V}: {list(VIEW_ORDER)}")
        if views.shape[1:3] != (H, W):
            raise ProtocolError("views", f"images are {views.shape[1]}x{views.shape[2]} (height x width), this "
                                         f"server expects {H}x{W}")
        joints = _finite(msg, "joint_positions", (NUM_JOINTS,), required=True)
        gripper = msg.fields.get("gripper_open")
        if not isinstance(gripper, (int, float)) or gripper not in (0, 1):
            raise ProtocolError("gripper_open", f"must be 1 (open) or 0 (closed), got {gripper!r}")
        step = msg.fields.get("step", 0)
        if not isinstance(step, int) or isinstance(step, bool) or step < 0:
            raise ProtocolError("step", f"must be a non-negative integer, got {step!r}")
        want = msg.fields.get("want_targets", False)
        if not isinstance(want, bool):
            raise ProtocolError("want_targets", f"must be true or false, got {want!r}")
        intrinsics = _finite(msg, "intrinsics", (V, 3, 3))
        extrinsics = _finite(msg, "extrinsics", (V, 4, 4))
        if (intrinsics is None) != (extrinsics is None):
            raise ProtocolError("intrinsics" if intrinsics is None else "extrinsics",
                                "intrinsics and extrinsics go together (or neither: the server's rig gives them)")
        if intrinsics is None and self.rig is not None:
            intrinsics, extrinsics = self.rig.intrinsics(), self.rig.extrinsics(joints)
        goal = _text(msg, "goal") or session.goal
        if not goal:
            raise ProtocolError("goal", "no goal: send one with this query or reset first")
        if goal != session.goal:  # another instruction starts another episode
            self._start_episode(session, goal, session.task)
        task = session.task = _text(msg, "task") if "task" in msg.fields else session.task
        obs = Observation(views=views, joint_positions=joints, gripper_open=int(gripper), goal=goal, task=task,
                          step=step, intrinsics=intrinsics, extrinsics=extrinsics)
        return obs, want


def _text(msg: Message, name: str, required: bool = False) -> str:
    value = msg.fields.get(name, "")
    if not isinstance(value, str) or (required and not value.strip()):
        raise ProtocolError(name, f"must be a {'non-empty ' if required else ''}string, got {value!r}")
    return value


def _finite(msg: Message, name: str, shape: tuple[int, ...], required: bool = False) -> np.ndarray | None:
    arr = msg.arrays.get(name)
    if arr is None:
        if required:
            raise ProtocolError(name, f"missing: a float array of shape {list(shape)}")
        return None
    if arr.dtype.kind != "f" or arr.shape != shape:
        raise ProtocolError(name, f"must be a float array of shape {list(shape)}, got {arr.dtype} {list(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ProtocolError(name, f"contains NaN or infinity: {np.round(arr, 4).tolist()}")
    return arr.astype(np.float64, copy=False)


def _jsonable(value: Any) -> Any:
    """Agent diagnostics as JSON values (numpy scalars and arrays to Python, non-finite floats to None)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


class ServerThread:
    """A :class:`PolicyServer` on its own event loop in a daemon thread of this process; ``with`` gives its URL.

    For tests and ``genima eval via_server=true``: the simulator and the served agent in one process, talking over
    loopback exactly as a robot would.
    """

    def __init__(self, server: PolicyServer, start_timeout: float = 60.0):
        self.server, self.start_timeout = server, start_timeout
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def _main(self) -> None:
        try:
            asyncio.run(self.server.serve(ready=lambda url: self._ready.set()))
        except BaseException as exc:  # reported to the starting thread
            self._error = exc
        finally:
            self._ready.set()

    def __enter__(self) -> str:
        self._thread = threading.Thread(target=self._main, name="genima-serve", daemon=True)
        self._thread.start()
        if not self._ready.wait(self.start_timeout):
            raise ServeError(f"the policy server did not start within {self.start_timeout:.0f} s")
        if self._error is not None:
            raise self._error
        return self.server.url

    def __exit__(self, *exc: Any) -> None:
        self.server.stop()
        if self._thread is not None:
            self._thread.join(timeout=30)


def build_server(cfg: ServeConfig, **overrides: Any) -> PolicyServer:
    """The server ``cfg`` describes: the agent loaded (and refused when it does not fit), the rig read."""
    from genima.agents import agent_factory, agent_needs

    needs = agent_needs(cfg.agent)
    checkpoints = Checkpoints(cfg.diffusion_checkpoint if "diffusion" in needs else "",
                              cfg.controller_checkpoint if "controller" in needs else "")
    rig = None
    if cfg.calibration:
        from genima.rig.calibration import load_calibration

        rig = load_calibration(cfg.calibration)
    size = rig.image_size if rig is not None else (cfg.image_size, cfg.image_size)
    options = {"host": cfg.host, "port": cfg.port, "rig": rig, "max_message_bytes": int(cfg.max_message_mb * 2**20),
               **overrides}
    return PolicyServer(agent_factory(cfg, checkpoints, cfg.trust_checkpoint), size, **options)


def run(cfg: ServeConfig) -> int:
    server = build_server(cfg)
    h, w = server.image_size

    def ready(url: str) -> None:
        log.info("serving agent '%s' on %s (schema %s v%d; %d views of %dx%d px); Ctrl-C stops", server.agent_name,
                 url, SCHEMA, VERSION, len(VIEW_ORDER), w, h)

    with contextlib.suppress(KeyboardInterrupt):
        signum = asyncio.run(_serve_until_signalled(server, ready))
        if signum is not None:
            raise Terminated(signum)
    log.info("stopped")
    return 0


async def _serve_until_signalled(server: PolicyServer, ready: Callable[[str], None]) -> int | None:
    """Serve until SIGTERM or SIGHUP (the signal's number) or :meth:`PolicyServer.stop` (None).

    The event loop's own handler catches the signal: a Python-level one raises wherever the main thread happens to
    be, and inside a finaliser run by the garbage collector that exception is printed and dropped, leaving the
    server listening. The handlers the process had before are put back afterwards."""
    loop = asyncio.get_running_loop()
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    received: list[int] = []

    def on_signal(sig: int) -> None:
        received.append(sig)
        server.stop()

    for sig in STOP_SIGNALS:
        loop.add_signal_handler(sig, on_signal, sig)
    try:
        await server.serve(ready)
    finally:
        for sig, handler in previous.items():
            loop.remove_signal_handler(sig)
            signal.signal(sig, handler)
    return received[0] if received else None
