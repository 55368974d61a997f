"""The policy server: loopback by default, one agent per connection, bad requests answered naming the field while
it goes on serving, nothing left behind by a client that disconnects mid-request. Only 127.0.0.1 listens."""

from __future__ import annotations

import json
import logging
import os
import re
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from websockets.sync.client import connect

from genima.agents.base import Observation
from genima.serve.client import GenimaClient, ServerError
from genima.serve.protocol import VERSION, decode, encode
from genima.serve.server import PolicyServer, ServeError, ServerThread, is_loopback
from serve.helpers import SIZE, EchoAgent, views


@pytest.fixture
def served():
    server = PolicyServer(EchoAgent, SIZE, port=0)
    with ServerThread(server) as url:
        yield server, url


def test_binds_to_loopback_by_default(served):
    server, url = served
    assert server.host == "127.0.0.1" and re.fullmatch(r"ws://127\.0\.0\.1:\d+", url) and server.port > 0
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5") and not is_loopback("robot.lab")


def test_another_address_is_served_with_a_warning(monkeypatch):
    """Any other host must be asked for; the server then says that it has no authentication (tested on
    127.0.0.1 taken for a public address: no test listens beyond loopback)."""
    monkeypatch.setattr("genima.serve.server.is_loopback", lambda host: False)
    records: list[logging.LogRecord] = []
    handler = logging.Handler()
    handler.emit = records.append  # type: ignore[method-assign]
    logging.getLogger("genima.serve").addHandler(handler)
    try:
        with ServerThread(PolicyServer(EchoAgent, SIZE, port=0)):
            pass
    finally:
        logging.getLogger("genima.serve").removeHandler(handler)
    warnings = [r.getMessage() for r in records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "no authentication" in warnings[0]


def test_a_query_gets_the_agents_chunk_and_the_timing(served):
    _, url = served
    with GenimaClient(url) as client:
        assert client.server["agent"] == "echo" and client.server["image_size"] == list(SIZE)
        client.reset("open the drawer", task="open_drawer")
        q = np.linspace(-1, 1, 7)
        reply = client.act(views(), q, 1, want_targets=True)
        np.testing.assert_array_equal(reply.chunk[0], [*q, 1.0])  # float64 end to end, bit for bit
        assert reply.chunk[1, 0] == 1 and reply.chunk[2, 0] == len("open_drawer")
        assert reply.targets.shape == (4, 4, 3) and reply.targets[0, 0, 0] == len("open the drawer")
        t = reply.timing
        assert {"decode", "queue", "inference", "parts", "server"} <= set(t) and "controller" in t["parts"]
        assert 0 < t["inference"] <= t["server"] < reply.round_trip and reply.overhead > 0
        assert client.act(views(), q, 0).targets is None  # only when asked for
        assert client.act(views(), q, 0, goal="open the drawer").chunk[1, 0] == 3  # same goal: same episode
        assert client.act(views(), q, 0, goal="close it").chunk[1, 0] == 1  # another goal: a new episode


GOOD = {"gripper_open": 1, "goal": "g"}


def _act(client: GenimaClient, **over):
    args = {"views": views(), "joint_positions": np.zeros(7), **GOOD, **over}
    return client.act(**args)


@pytest.mark.parametrize(("over", "field"), [
    ({"views": views((4, SIZE[1], SIZE[0], 3))}, "views"),  # height and width swapped
    ({"views": views((3, *SIZE, 3))}, "views"),
    ({"views": views((4, *SIZE))}, "views"),
    ({"views": np.zeros((4, *SIZE, 3), np.float32)}, "views"),
    ({"joint_positions": np.array([0, 0, 0, np.nan, 0, 0, 0])}, "joint_positions"),
    ({"joint_positions": np.array([0, 0, 0, np.inf, 0, 0, 0])}, "joint_positions"),
    ({"joint_positions": np.zeros(6)}, "joint_positions"),
    ({"gripper_open": 2}, "gripper_open"),
    ({"gripper_open": 0.5}, "gripper_open"),
    ({"gripper_open": "open"}, "gripper_open"),
    ({"goal": ""}, "goal"),
    ({"step": -1}, "step"),
    ({"intrinsics": np.eye(3)[None].repeat(4, 0), "extrinsics": np.eye(4)[None].repeat(3, 0)}, "extrinsics"),
])
def test_bad_queries_get_an_error_naming_the_field_and_the_server_goes_on(served, over, field):
    _, url = served
    with GenimaClient(url) as client:
        with pytest.raises(ServerError) as info:
            _act(client, **over)
        assert info.value.field == field and field in str(info.value)
        assert _act(client).chunk.shape == (3, 8)  # the same connection still serves


@pytest.mark.parametrize(("frame", "field"), [
    ("not binary", "frame"),
    (b"\x00\x00\x00\x05{bad}", "header"),
    (struct.pack(">I", 51) + b'{"schema":"genima-serve","version":99,"type":"act"}', "version"),
    (encode("dance", {"id": 1}), "type"),
    (encode("act", {"id": 1, "gripper_open": 1, "goal": "g", "colour": "red"},
            {"views": views(), "joint_positions": np.zeros(7)}), "colour"),
    (encode("act", {"id": 1, "gripper_open": 1, "goal": "g"}, {"joint_positions": np.zeros(7)}), "views"),
    (encode("reset", {"id": 1}), "goal"),
])
def test_malformed_messages_get_an_error_reply_and_the_connection_stays(served, frame, field):
    _, url = served
    with connect(url, compression=None) as ws:
        assert decode(ws.recv(timeout=10)).type == "hello"
        ws.send(frame)
        reply = decode(ws.recv(timeout=10))
        assert reply.type == "error" and reply.fields["field"] == field and reply.fields["message"]
        ws.send(encode("act", {"id": 2, **GOOD}, {"views": views(), "joint_positions": np.zeros(7)}))
        ok = decode(ws.recv(timeout=10))
        assert ok.type == "action" and ok.id == 2


def test_an_agent_that_refuses_the_input_is_an_error_reply(served):
    from genima.agents.base import AgentError

    class Refusing(EchoAgent):
        def _act(self, observation):
            raise AgentError("agent 'echo' needs the observation's cameras")

    server = PolicyServer(Refusing, SIZE, port=0)
    with ServerThread(server) as url, GenimaClient(url) as client:
        with pytest.raises(ServerError, match="cameras") as info:
            _act(client)
        assert info.value.field == "agent"


def test_a_failing_agent_is_an_internal_error_reply_and_the_server_goes_on():
    from genima.agents.base import AgentError

    class Failing(EchoAgent):
        def reset(self, goal):
            if goal == "refused":
                raise AgentError("agent 'echo' cannot do that")
            super().reset(goal)

        def _act(self, observation):
            if observation.step == 13:
                raise RuntimeError("a bug")
            return super()._act(observation)

    with ServerThread(PolicyServer(Failing, SIZE, port=0)) as url, GenimaClient(url) as client:
        with pytest.raises(ServerError, match="internal error: RuntimeError: a bug") as info:
            _act(client, step=13)
        assert info.value.field == "server"
        with pytest.raises(ServerError, match="cannot do that") as info:
            client.reset("refused")
        assert info.value.field == "agent"
        assert _act(client).chunk.shape == (3, 8)


def test_a_message_over_the_servers_limit_is_refused_before_sending():
    from genima.serve.client import ClientError

    with ServerThread(PolicyServer(EchoAgent, SIZE, port=0, max_message_bytes=5_000)) as url, \
            GenimaClient(url) as client, pytest.raises(ClientError, match="over the server's limit of 5000"):
        _act(client)


def test_every_connection_has_its_own_agent_and_episode(served):
    server, url = served
    with GenimaClient(url) as a, GenimaClient(url) as b:
        a.reset("first")
        b.reset("second goal")
        for _ in range(3):
            _act(a, goal="first")
        assert _act(b, goal="second goal").chunk[1, 0] == 1  # b's agent counted only b's query
        assert _act(a, goal="first").chunk[1, 0] == 4
        assert len(server.sessions) == 2 and len({id(s.agent) for s in server.sessions.values()}) == 2


def _wait(predicate, seconds: float = 10.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def test_a_client_that_disconnects_mid_request_leaves_no_state():
    server = PolicyServer(lambda: EchoAgent(delay=0.5), SIZE, port=0)
    with ServerThread(server) as url:
        for _ in range(2):  # the first query runs when the client leaves; the second waits behind it, cancelled
            ws = connect(url, compression=None)
            ws.recv(timeout=10)
            ws.send(encode("act", {"id": 1, **GOOD}, {"views": views(), "joint_positions": np.zeros(7)}))
            assert _wait(lambda: len(server.sessions) > 0)
            ws.close()
        assert _wait(lambda: not server.sessions)
        with GenimaClient(url) as client:  # a new client starts from nothing: no goal, a fresh agent
            with pytest.raises(ServerError, match="goal") as info:
                _act(client, goal=None)
            assert info.value.field == "goal"
            assert _act(client).chunk[1, 0] == 1


def test_concurrent_clients_are_served_one_inference_at_a_time():
    server = PolicyServer(lambda: EchoAgent(delay=0.05), SIZE, port=0)
    results: dict[int, list[float]] = {}

    def robot(i: int, url: str) -> None:
        with GenimaClient(url) as client:
            client.reset(f"goal {i}")
            results[i] = [_act(client, goal=f"goal {i}", joint_positions=np.full(7, float(i))).chunk[0, 0]
                          for _ in range(3)]

    with ServerThread(server) as url:
        threads = [threading.Thread(target=robot, args=(i, url)) for i in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
    assert results == {i: [float(i)] * 3 for i in range(4)}  # nobody got another robot's answer


def test_an_agent_that_needs_the_simulator_is_refused():
    class Privileged(EchoAgent):
        needs_env = True

    with pytest.raises(ServeError, match="cannot be served"):
        PolicyServer(Privileged, SIZE)


def test_a_taken_port_is_a_clear_error(served):
    server, _ = served
    with pytest.raises(ServeError, match=f"cannot listen on 127.0.0.1:{server.port}"), \
            ServerThread(PolicyServer(EchoAgent, SIZE, port=server.port)):
        pass


def test_a_stop_signal_ends_serving_through_the_event_loop_and_the_old_handler_comes_back():
    """SIGTERM stops the server from the event loop (a Python-level handler can land in a finaliser and be
    dropped), serving returns its number, and the process's own handler is in place again afterwards."""
    import asyncio

    from genima.serve.server import _serve_until_signalled

    before = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, mine := lambda *_: None)
    try:
        server, chunks = PolicyServer(EchoAgent, SIZE, port=0), []

        def query_then_signal(url: str) -> None:
            try:
                with GenimaClient(url) as client:
                    chunks.append(client.act(views(), np.zeros(7), 1, goal="open the drawer").chunk)
            finally:
                os.kill(os.getpid(), signal.SIGTERM)

        def ready(url: str) -> None:  # called on the event loop: the client queries from a thread of its own
            threading.Thread(target=query_then_signal, args=(url,), daemon=True).start()

        assert asyncio.run(asyncio.wait_for(_serve_until_signalled(server, ready), 30)) == signal.SIGTERM
        assert len(chunks) == 1 and chunks[0].shape == (3, 8)  # it served until the signal
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, before)


@pytest.mark.slow
def test_genima_serve_serves_a_trained_agent_until_stopped(tmp_path):
    """The command: a tiny trained ACT on 127.0.0.1 at a free port; a client's query; SIGTERM stops it."""
    from control.helpers import train_tiny_controller

    ckpt = train_tiny_controller(tmp_path, "rgb", "controller_rgb")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "genima", "serve", "agent=act", f"controller_checkpoint={ckpt}",
                             "port=0", "image_size=48"], env=env, stderr=subprocess.PIPE, text=True)
    try:
        url = None
        for line in proc.stderr:  # type: ignore[union-attr]
            found = re.search(r"on (ws://127\.0\.0\.1:\d+)", line)
            if found:
                url = found.group(1)
                break
        assert url, "the server never said where it listens"
        with GenimaClient(url) as client:
            assert client.server["agent"] == "act" and client.server["describe"]["controller_inputs"] == "rgb"
            client.reset("open the top drawer")
            reply = client.act(np.zeros((4, 48, 48, 3), np.uint8), np.zeros(7), 1)
            assert reply.chunk.shape == (4, 8) and np.isfinite(reply.chunk).all()
            with pytest.raises(ServerError, match="expects 48x48"):
                client.act(np.zeros((4, 64, 64, 3), np.uint8), np.zeros(7), 1)
        rest: list[str] = []  # read on, so that a full pipe never blocks the server's last lines
        reader = threading.Thread(target=lambda: rest.extend(proc.stderr), daemon=True)  # type: ignore[arg-type]
        reader.start()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 128 + signal.SIGTERM
        reader.join(timeout=10)
        assert any("stopped by signal 15" in line for line in rest), rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_genima_serve_refuses_a_privileged_agent_before_listening():
    from genima.cli import main

    assert main(["serve", "agent=oracle"]) == 2  # not among the config's choices


def test_the_server_says_hello_in_its_schema_version(served):
    _, url = served
    with connect(url, compression=None) as ws:
        frame = ws.recv(timeout=10)
    header = json.loads(frame[4:4 + struct.unpack(">I", frame[:4])[0]])
    assert header["type"] == "hello" and header["version"] == VERSION and header["schema"] == "genima-serve"
    assert header["view_order"] == ["wrist", "front", "right_shoulder", "left_shoulder"]


def test_with_a_rig_the_server_gives_agents_the_cameras_at_the_queried_joints():
    """For agents that need cameras (geometric): the calibration's, the wrist camera placed by the joints."""
    from genima.rig.calibration import parse_calibration
    from rig.helpers import calibration

    seen: list[Observation] = []

    class Looking(EchoAgent):
        def _act(self, observation):
            seen.append(observation)
            return super()._act(observation)

    rig = parse_calibration(calibration(32, 24), "rig")
    q = np.linspace(-0.5, 0.5, 7)
    with ServerThread(PolicyServer(Looking, rig.image_size, port=0, rig=rig)) as url, GenimaClient(url) as client:
        assert client.server["image_size"] == [24, 32] and client.server["cameras_from_rig"] is True
        _act(client, views=np.zeros((4, 24, 32, 3), np.uint8), joint_positions=q)
        sent = np.tile(np.eye(4), (4, 1, 1))
        _act(client, views=np.zeros((4, 24, 32, 3), np.uint8), joint_positions=q,
             intrinsics=rig.intrinsics(), extrinsics=sent)
    np.testing.assert_array_equal(seen[0].intrinsics, rig.intrinsics())
    np.testing.assert_array_equal(seen[0].extrinsics, rig.extrinsics(q))
    np.testing.assert_array_equal(seen[1].extrinsics, sent)  # a client's own cameras win
