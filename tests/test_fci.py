"""FCI (issue 26 item 3, 5): the codec byte for byte, and Franka's own library (pylibfranka 0.21.3) driving the
emulated FR3 over it: its torque and joint-velocity loops, the communication and torque-rate reflexes, recovery."""

import importlib.util
import json
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from gac_runtime.apps.procs import free_loopback_host
from gac_runtime.transport import fci as F

from conftest import ENV, gac_here

PEER = Path(__file__).with_name("fci_peer.py")
needs_pylibfranka = pytest.mark.skipif(importlib.util.find_spec("pylibfranka") is None,
                                       reason="Franka's pylibfranka: the 'franka' extra (pip install -e .[franka])")


def free_host() -> str:
    """A loopback address whose TCP 1337 is free (libfranka always connects to 1337: one emulator per address)."""
    return free_loopback_host(F.COMMAND_PORT)


def peer(host: str, what: str, seconds: float = 2.0, timeout: float = 60) -> dict:
    r = subprocess.run([sys.executable, str(PEER), host, what, str(seconds)], capture_output=True, text=True,
                       timeout=timeout, env=ENV)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------ the codec
def test_the_layouts_have_libfrankas_sizes_and_offsets():
    """rbk_types.h v10: RobotState 1377 B (u64 + 320 f32, the modes at 1288/1289, errors at 1290, reflex_reason at
    1331, robot_mode at 1372, the success rate at 1373); RobotCommand 371 B; service_types.h: header 12 B, Connect
    16/15 B, Move 125 B."""
    assert (F.STATE_SIZE, F.COMMAND_SIZE, F.HEADER_SIZE, F.N_FLOATS) == (1377, 371, 12, 320)
    assert F.OFFSETS["motion_generator_mode"] == 1288 and F.OFFSETS["controller_mode"] == 1289
    assert F.OFFSETS["errors"] == 1290 and F.OFFSETS["reflex_reason"] == 1331
    assert F.OFFSETS["robot_mode"] == 1372 and F.OFFSETS["control_command_success_rate"] == 1373
    assert F.OFFSETS["O_T_EE"] == 8 and F.OFFSETS["q"] == 8 + 4 * (6 * 16 + 26 + 4 + 3 * 7)
    assert len(F.encode_request(7, F.ConnectRequest(10, 40000))) == 16
    assert len(F.encode_connect_response(7, F.ConnectStatus.SUCCESS)) == 15
    move = F.MoveRequest(F.MoveControllerMode.EXTERNAL_CONTROLLER, F.MoveMotionGeneratorMode.NONE, (10, 3.12, 6.28), (10, 3.12, 6.28))
    assert len(F.encode_request(1, move)) == 125
    assert F.ERRORS[25] == "communication_constraints_violation" and F.ERRORS[32] == "controller_torque_discontinuity"


def test_every_message_round_trips_field_for_field(rng):
    s = F.RobotState(123456789, rng.normal(size=F.N_FLOATS).astype(np.float32).astype(float), 5, 2,
                     tuple(bool(b) for b in rng.integers(0, 2, 41)), tuple(bool(b) for b in rng.integers(0, 2, 41)), 2, 0.97)
    data = F.encode_state(s)
    back = F.decode_state(data)
    assert back.message_id == s.message_id and back.errors == s.errors and back.reflex_reason == s.reflex_reason
    np.testing.assert_array_equal(back.floats, s.floats)
    assert (back.motion_generator_mode, back.controller_mode, back.robot_mode) == (5, 2, 2)
    assert back.control_command_success_rate == pytest.approx(0.97, abs=1e-7)
    assert data[F.OFFSETS["robot_mode"]] == 2 and struct.unpack_from("<7f", data, F.OFFSETS["q"]) == tuple(
        np.float32(s.get("q")).tolist())
    c = F.RobotCommand(99, dq_c=tuple(rng.normal(size=7)), tau_J_d=tuple(rng.normal(size=7)), torque_command_finished=True)
    assert F.decode_command(F.encode_command(c)) == c
    for req in (F.ConnectRequest(10, 51000),
                F.MoveRequest(F.MoveControllerMode.JOINT_IMPEDANCE, F.MoveMotionGeneratorMode.JOINT_VELOCITY, (1, 2, 3), (4, 5, 6)),
                F.Request(F.Command.SET_JOINT_IMPEDANCE, tuple(range(7))), F.Request(F.Command.STOP_MOVE),
                F.Request(F.Command.SET_COLLISION_BEHAVIOR, tuple(float(i) for i in range(52)))):
        raw = F.encode_request(3, req)
        h = F.decode_header(raw[:12])
        got = F.decode_request(h, raw[12:])
        assert got == (req if not isinstance(req, F.Request) else F.Request(req.command, tuple(float(v) for v in req.values)))


def test_hostile_bytes_give_typed_errors_only(rng):
    from gac_runtime.common.errors import ProtocolError

    good = F.encode_command(F.RobotCommand(5))
    cases = [b"", good[:-1], good + b"\0", bytes(rng.integers(0, 256, F.COMMAND_SIZE, dtype=np.uint8)),
             good[:8] + struct.pack("<d", float("nan")) + good[16:]]
    for _ in range(300):
        b = bytearray(good)
        for i in rng.integers(0, len(b), 4):
            b[i] = int(rng.integers(0, 256))
        cases.append(bytes(b))
    for data in cases:
        out = F.try_decode_command(data)
        assert isinstance(out, (F.RobotCommand, ProtocolError))
    assert isinstance(F.try_decode_command(cases[4]), F.NonFiniteValueError)
    assert isinstance(F.try_decode_command(cases[1]), F.PacketLengthError)
    with pytest.raises(F.UnknownPacketTypeError, match="FCI command 12"):
        F.decode_request(F.Header(12, 0, 12), b"")
    with pytest.raises(F.PacketLengthError, match="SET_JOINT_IMPEDANCE: payload of 48 B, expected 56"):
        F.decode_request(F.Header(4, 0, 60), b"\0" * 48)
    with pytest.raises(F.FieldValueError, match="controller mode 7"):
        F.decode_request(F.Header(1, 0, 125), struct.pack("<II3d3dB7d", 7, 0, *[0.0] * 6, 0, *[0.0] * 7))


@needs_pylibfranka
def test_each_error_index_is_the_flag_libfranka_names(tmp_path):
    """A server of this test's own (the codec, real sockets) sets one error flag at a time, its index in m_load;
    pylibfranka's RobotState.current_errors names it: the codec's ERRORS table, read back through Franka's library."""
    host = free_host()
    urdf = (Path(F.__file__).resolve().parents[1] / "model" / "fr3" / "fr3.urdf").read_bytes()
    srv = socket.socket()
    srv.bind((host, F.COMMAND_PORT))
    srv.listen(1)
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind((host, 0))
    done = threading.Event()

    def serve():
        conn, addr = srv.accept()
        target = None
        state = F.RobotState(0)
        while not done.is_set():
            conn.settimeout(0.001)
            try:
                head = conn.recv(12)
                h = F.decode_header(head)
                body = conn.recv(h.size - 12) if h.size > 12 else b""
                if h.command == F.Command.CONNECT:
                    target = (addr[0], F.decode_request(h, body).udp_port)
                    conn.sendall(F.encode_connect_response(h.command_id, F.ConnectStatus.SUCCESS))
                else:
                    conn.sendall(F.encode_status_response(F.Command(h.command), h.command_id, 0, urdf))
            except (socket.timeout, F.PacketLengthError):
                pass
            except OSError:
                return
            if target is not None:
                state.message_id += 1
                i = (state.message_id // 5) % 41
                state.errors = tuple(k == i for k in range(41))
                state.set("m_load", [i])
                udp.sendto(F.encode_state(state), target)
        conn.close()

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        seen = peer(host, "errors", 10.0)["seen"]
    finally:
        done.set()
        t.join(5)
        srv.close()
        udp.close()
    assert len(seen) == 41
    for i, name in enumerate(F.ERRORS):
        assert seen[str(i)] == f'["{name}"]'


# ------------------------------------------------------------------ Franka's library against the emulated FR3
# a test not about the communication reflex lets the robot wait 200 missed commands for it instead of 20: a loaded host
# pauses a process for 10-20 ms now and then, and the robot's own rule would end the motion for it
PATIENT = ("--set", "fci.missed_for_reflex=200")

@pytest.fixture
def fci_emulator(arm_emulator):
    """``fci_emulator(*args, mode=...)``: an emulated FR3 serving FCI on an address of its own (host, process)."""
    return lambda *args, mode="realtime": arm_emulator("fr3", "fci", F.COMMAND_PORT, "--mode", mode, *args)


@needs_pylibfranka
def test_pylibfrankas_torque_loop_holds_the_arm_for_seconds_and_ends_cleanly(fci_emulator):
    """start_torque_control, readOnce / writeOnce a PD for 2 s at 1 kHz, motion_finished: no reflex, the robot back
    to Idle, the arm within 1 mrad of where it was (the robot compensates gravity and the configured tool). (The share
    of commands in time depends on the host's load: the 1 kHz benchmark measures it.)"""
    host, emu = fci_emulator(*PATIENT)
    out = peer(host, "torque", 2.0)
    assert "error" not in out, out
    assert out["mode"] == "RobotMode.Idle" and out["errors"] == "[]" and out["last_motion_errors"] == "[]"
    assert out["cycles"] >= 1000 and out["drift"] < 1e-3


@needs_pylibfranka
def test_pylibfrankas_joint_velocity_loop_moves_the_joints_by_its_integral(fci_emulator):
    host, emu = fci_emulator(*PATIENT)
    out = peer(host, "velocity", 1.0)
    assert "error" not in out and out["mode"] == "RobotMode.Idle", out
    moved = np.array(out["moved"])
    np.testing.assert_allclose(moved[3:6], 0.1, atol=0.005)  # 0.2 rad/s x 0.5 (the pulse's mean) x 1 s
    assert np.abs(moved[[0, 1, 2, 6]]).max() < 0.005


@needs_pylibfranka
def test_a_stalled_loop_raises_the_communication_reflex_and_recovery_clears_it(fci_emulator):
    """50 ms without a command: after 20 missed in a row the robot's reflex, libfranka's ControlException naming
    communication_constraints_violation, robot mode Reflex; AutomaticErrorRecovery back to Idle."""
    host, emu = fci_emulator()
    out = peer(host, "stall")
    assert out["cycles"] <= 302, out  # the reflex no later than the stall's 20th missed command (a host's pause may come first)
    assert "motion aborted by reflex" in out["exception"] and "communication_constraints_violation" in out["exception"]
    assert out["mode"] == "RobotMode.Reflex" and "communication_constraints_violation" in out["errors"]
    assert out["recovered_mode"] == "RobotMode.Idle" and out["recovered_errors"] == "[]"


@needs_pylibfranka
def test_a_torque_step_beyond_the_rate_limit_is_the_torque_discontinuity_reflex(fci_emulator):
    host, emu = fci_emulator(*PATIENT)
    out = peer(host, "step")
    # the step was command 100; its reflex shows in the state after the next (the state leaves before the command acts)
    assert 100 <= out["cycles"] <= 102 and "controller_torque_discontinuity" in out["exception"], out
    assert out["mode"] == "RobotMode.Reflex"


def test_a_client_of_another_version_is_told_so_and_let_go(fci_emulator):
    host, emu = fci_emulator()
    s = socket.create_connection((host, F.COMMAND_PORT), timeout=5)
    s.sendall(F.encode_request(0, F.ConnectRequest(9, 40000)))
    reply = b""
    while len(reply) < 15:
        chunk = s.recv(64)
        if not chunk:
            break
        reply += chunk
    h = F.decode_header(reply[:12])
    assert F.decode_response(h, reply[12:15]) == (F.ConnectStatus.INCOMPATIBLE_LIBRARY_VERSION, 10)
    s.settimeout(2)
    assert s.recv(64) == b""  # the robot closed the connection
    s.close()


def raw_client(host: str) -> tuple[socket.socket, socket.socket]:
    """A raw FCI client's sockets (the codec, no libfranka): UDP for the states, TCP 1337 from the same host (the
    robot sends the states to the address the connection came from)."""
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind((host, 0))
    return udp, socket.create_connection((host, F.COMMAND_PORT), timeout=5, source_address=(host, 0))


def start_torque_motion(tcp: socket.socket, udp: socket.socket) -> None:
    """libfranka's handshake for a torque loop: Connect (this version, the UDP port), then Move (external controller),
    each reply checked."""

    def reply(n: int) -> bytes:
        data = b""
        while len(data) < n:
            data += tcp.recv(n - len(data))
        return data

    tcp.sendall(F.encode_request(0, F.ConnectRequest(F.VERSION, udp.getsockname()[1])))
    h = F.decode_header(reply(12))
    assert F.decode_response(h, reply(h.size - 12))[0] == F.ConnectStatus.SUCCESS
    tcp.sendall(F.encode_request(1, F.MoveRequest(F.MoveControllerMode.EXTERNAL_CONTROLLER,
                                                  F.MoveMotionGeneratorMode.NONE, (10, 3.12, 6.28), (10, 3.12, 6.28))))
    h = F.decode_header(reply(12))
    assert F.decode_response(h, reply(h.size - 12))[0] == F.MoveStatus.MOTION_STARTED


def test_in_lockstep_the_robot_keeps_its_clock_until_a_motions_first_command(fci_emulator):
    """A raw FCI client (the codec, real sockets) starts a torque motion against the lockstep emulator and reads, as
    libfranka does, without answering until a state shows the motion running: till then states come every
    millisecond (the robot's clock). Once a command has answered a state, the lockstep robot waits for the next."""
    host, emu = fci_emulator(mode="lockstep")
    udp, tcp = raw_client(host)
    robot = []  # where the states come from: commands go there

    def states(window_s: float, one: bool = False) -> list:
        got, end = [], time.monotonic() + window_s
        while (left := end - time.monotonic()) > 0:
            udp.settimeout(left)
            try:
                data, addr = udp.recvfrom(2048)
            except socket.timeout:
                break
            robot[:] = [addr]
            got.append(F.decode_state(data))
            if one:
                break
        return got

    def next_state() -> list:
        return states(0.5, one=True)

    try:
        start_torque_motion(tcp, udp)
        seen = []  # libfranka's way: states read until one shows the motion running, none answered before
        while not (seen and seen[-1].robot_mode == F.RobotMode.MOVE) and len(seen) < 500:
            got = next_state()
            assert got, f"no state within 0.5 s after {len(seen)}"
            seen += got
        assert seen[-1].robot_mode == F.RobotMode.MOVE and seen[-1].controller_mode == F.ControllerMode.EXTERNAL_CONTROLLER
        last = seen[-1].message_id
        udp.sendto(F.encode_command(F.RobotCommand(last)), robot[0])
        after = states(0.3)
        assert after and after[0].message_id == last + 1 and after[0].robot_mode == F.RobotMode.MOVE
        assert len(after) <= 3, len(after)  # answered: one state, then the robot waits for the next command
    finally:
        tcp.close()
        udp.close()


def test_fci_carries_seven_joints_only():
    r = gac_here("emulator", "--robot", "lrmate200id7l", "--protocol", "fci", "--duration", "1")
    assert r.returncode == 2 and "lrmate200id7l has 6 joints; link franka carries 7" in r.stderr


def test_the_net_ft_box_beside_the_emulated_fr3_reads_whichever_arm_holds_it():
    """`gac emulator --protocol fci --ft rdt`: the box streams the sensor of the arm in use: the velocity-driven one
    standing, the torque-driven one in a torque motion (the two emulated drives of one FR3)."""
    from types import SimpleNamespace

    from gac_runtime.control.task import load_task
    from gac_runtime.emulator.config import EmulatorConfig
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.emulator.fci_server import FciEmulatorConfig, serve_fci
    from gac_runtime.emulator.netft_server import NetFtServer, NetFtServerConfig
    from gac_runtime.model.registry import get_robot

    box = NetFtServer(NetFtServerConfig(port=0), lambda: None)
    cfg = SimpleNamespace(server=SimpleNamespace(host=free_host(), mode="realtime"), fci=FciEmulatorConfig())
    srv = serve_fci(EmulatedController(get_robot("fr3"), EmulatorConfig(), load_task("default")), cfg, netft=box)
    try:
        srv.client_udp = ("127.0.0.1", 9)  # a client's port: states go nowhere
        srv._new_session()
        srv._cycle()
        assert srv.active is srv.ctl["velocity"] and box.reading() is srv.ctl["velocity"].last_wrench
        srv._move(1, F.MoveRequest(F.MoveControllerMode.EXTERNAL_CONTROLLER, F.MoveMotionGeneratorMode.NONE, (0,) * 3, (0,) * 3))
        srv._cycle()
        assert srv.active is srv.ctl["torque"] and box.reading() is srv.ctl["torque"].last_wrench
    finally:
        srv.tcp.close()
        srv.udp.close()
        box.close()


@pytest.mark.serial  # the client answers from a thread of this process: a loaded host's scheduling is what it would test
def test_a_robot_whose_own_cycle_runs_long_still_takes_the_commands_that_came_in_time():
    """The emulated FR3's cycle taking longer than its millisecond (a heavy contact step on a busy host): the cycles run
    back to back, and each still takes the command that answered the state before it. The emulator read its socket
    only between cycles, so while it was behind no command was seen: 20 such cycles were the communication reflex
    that the client had not earned (the 1 kHz benchmark's reflexes). Its own lateness is counted apart."""
    from gac_runtime.emulator.config import EmulatorConfig
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.emulator.fci_server import FciEmulatorConfig, FciServer
    from gac_runtime.model.registry import get_robot

    robot = get_robot("fr3")
    emu = EmulatorConfig(cycle_s=0.001, physics_timestep_s=0.001, watchdog_cycles=10 ** 9, refuse_beyond_limits=False)
    twins = {a: EmulatedController(robot, EmulatorConfig(**{**emu.__dict__, "actuation": a})) for a in ("torque", "velocity")}
    host = free_host()
    server = FciServer(twins["torque"], twins["velocity"], host, "realtime", FciEmulatorConfig())
    after_physics = server._after_physics

    def heavy(ctl):  # every cycle 1.2 ms: the robot is behind its clock for as long as the motion lasts
        time.sleep(0.0012)
        after_physics(ctl)

    server._after_physics = heavy
    summary = {}
    thread = threading.Thread(target=lambda: summary.update(server.serve(max_duration_s=10.0)), daemon=True)
    thread.start()
    udp, tcp = raw_client(host)
    udp.settimeout(1.0)
    try:
        start_torque_motion(tcp, udp)
        answered, modes = 0, set()
        while answered < 300:
            data, addr = udp.recvfrom(2048)
            s = F.decode_state(data)
            modes.add(s.robot_mode)
            if s.robot_mode == F.RobotMode.MOVE:  # every state answered at once (zero torque: the arm floats)
                udp.sendto(F.encode_command(F.RobotCommand(s.message_id)), addr)
                answered += 1
            assert s.robot_mode != F.RobotMode.REFLEX, f"a reflex after {answered} commands answered at once"
        f, reflexes = dict(server.counters), dict(server.reflexes)  # before the client falls silent
    finally:
        server.request_stop()
        thread.join(timeout=10)
        tcp.close()
        udp.close()
    assert reflexes == {} and f["cycles_late"] >= 200 and summary["fci"]["cycles_late"] >= f["cycles_late"], f
    assert f["commands_valid"] >= 0.95 * (f["commands_valid"] + f["cycles_missed"]), f
