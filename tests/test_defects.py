"""Regression tests of the fault-injection pass's defects that have no home elsewhere (issue: faults and bad input).

Defect 1 (a flipped bit moves a joint): tests/test_protocol.py, tests/test_emulator_controller.py. 2 (a lost STOP
wedges the emulator): tests/test_e2e.py. 5, 6 (gain-channel sequences, floods): tests/test_gain_channel.py. 8 (flags):
tests/test_cli_flags.py. 9-12: tests/test_runtime.py, tests/test_policy.py, tests/test_recorder.py. The rest here.
"""

import gc
import socket
import subprocess
import sys
import time


from gac_runtime.apps.procs import free_udp_port
from gac_runtime.transport import protocol as P


def test_defect_3_nothing_slow_sits_between_the_first_status_and_the_first_command():
    """gc.collect() (25-75 ms with a big heap) ran after connect(): tick 0 answered an old status, the watchdog starved.
    Told by the collector's own callback, not a wall clock: no collection starts between the two."""
    from gac_runtime.control.task import load_task
    from gac_runtime.runtime import Runtime, load_run_config, make_robot

    # fixed-rate pacing holds the collector off (the lockstep sim waits for the runtime: it need not)
    cfg = load_run_config(overrides={"link.kind": "sim", "gain_channel.enabled": False, "loop.pacing": "fixed_rate"})
    task = load_task("default")
    robot = make_robot(cfg, task)
    events = []
    connect, send = robot.connect, robot._send

    def timed_connect(*a, **k):
        st = connect(*a, **k)
        events.append("connected")
        return st

    def timed_send(*a, **k):
        if "first_command" not in events:
            events.append("first_command")
        return send(*a, **k)

    def on_gc(phase, info):
        if phase == "start":
            events.append(f"gc{info['generation']}")

    robot.connect, robot._send = timed_connect, timed_send
    gc.callbacks.append(on_gc)
    try:
        Runtime(cfg, robot, task).run()
    finally:
        gc.callbacks.remove(on_gc)
    i, j = events.index("connected"), events.index("first_command")
    assert "gc2" in events[:i], events[:i]  # the runtime's full collection ran, before connect
    assert events[i + 1:j] == [], f"collections between the first status and the first command: {events[i + 1:j]}"


def test_defect_4_a_second_emulator_on_a_port_in_use_fails_to_bind(tmp_path, emulator):
    port = free_udp_port()
    emulator("--port", str(port), "--duration", "10")
    second = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "emulator", "--port", str(port),
                             "--duration", "1"], capture_output=True, text=True, timeout=60)
    assert second.returncode == 3 and "cannot bind UDP" in second.stderr and "Traceback" not in second.stderr


def test_defect_6_unsigned_subscribes_cannot_fill_a_keyed_channel(tmp_path):
    from gac_runtime.control.arbiter import GainArbiter, GainChannelConfig
    from gac_runtime.core.mapping import PAPER_MAPPING
    from gac_runtime.runtime.gain_server import GainServer
    from gac_runtime.transport import gain_protocol as GP

    key = tmp_path / "key"
    key.write_bytes(b"k3y")
    cfg = GainChannelConfig(port=0, hmac_key_file=str(key))
    srv = GainServer(cfg, GainArbiter(cfg, PAPER_MAPPING, 0.008))
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(cfg.max_subscribers + 2)]
    try:
        for i, s in enumerate(socks):
            s.sendto(GP.encode_subscribe(i + 1, 50.0, False), srv.address)  # unsigned
        time.sleep(0.05)
        srv.poll(time.monotonic())
        assert not srv.subscribers and srv.counters["auth"] == len(socks)
        socks[0].sendto(GP.encode_subscribe(100, 50.0, False, b"k3y"), srv.address)  # signed: served
        time.sleep(0.05)
        srv.poll(time.monotonic())
        assert len(srv.subscribers) == 1
    finally:
        for s in socks:
            s.close()
        srv.close()


def test_defect_7_one_corrupted_status_sequence_number_does_not_end_the_session():
    from gac_runtime.robots.gac import GacRobot, GacRobotConfig
    from gac_runtime.robots import LRMATE200ID7L

    robot_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    robot_sock.bind(("127.0.0.1", 0))
    robot_sock.settimeout(2)
    r = GacRobot(cfg=GacRobotConfig(robot_port=robot_sock.getsockname()[1]), limits=LRMATE200ID7L.joint_limits(0.5), dt=0.008)

    def status(seq):
        return P.encode_status(P.Status(seq, 0, P.StatusBits.READY, P.ErrorCode.NONE, 0, 0, (0.0,) * 6, (0.0,) * 6, (0.0,) * 6))

    import threading

    def serve():
        _, client = robot_sock.recvfrom(256)  # START
        robot_sock.sendto(status(0), client)
        robot_sock.sendto(status(1 + (1 << 30)), client)  # one corrupted sequence number (a v1 robot has no CRC)
        time.sleep(0.05)
        robot_sock.sendto(status(2), client)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        assert r.connect(2.0).seq == 0
        st = r.read_state(1.0)
        assert st is not None and st.seq == 2  # the implausible one was dropped, the next one believed
        assert r.rx["implausible_seq"] == 1
    finally:
        th.join(2)
        r.disconnect()
        robot_sock.close()
