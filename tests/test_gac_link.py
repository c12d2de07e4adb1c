"""The gac UDP link's rehearsal of its wire (link.gac.rehearse_sendto): the send path warmed on a socket of its own,
never a datagram to the robot, nothing counted."""

import socket
import threading
import time

import numpy as np
import pytest

from gac_runtime.robots import LRMATE200ID7L
from gac_runtime.robots.rehearsal import RehearsalSchedule
from gac_runtime.robots.gac import GacRobot, GacRobotConfig
from gac_runtime.transport import protocol as P


def _status(seq: int) -> bytes:
    return P.encode_status(P.Status(seq, 0, P.StatusBits.READY, P.ErrorCode.NONE, 0, 0, (0.0,) * 6, (0.0,) * 6, (0.0,) * 6))


@pytest.fixture
def fake_robot():
    """A robot socket that answers START with one status; yields (socket, link factory)."""
    robot_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    robot_sock.bind(("127.0.0.1", 0))
    robot_sock.settimeout(2)
    links = []

    def link(**cfg) -> GacRobot:
        def serve():
            _, client = robot_sock.recvfrom(256)  # START
            robot_sock.sendto(_status(0), client)

        th = threading.Thread(target=serve, daemon=True)
        th.start()
        r = GacRobot(cfg=GacRobotConfig(robot_port=robot_sock.getsockname()[1], **cfg),
                     limits=LRMATE200ID7L.joint_limits(0.5), dt=0.008)
        assert r.connect(2.0).seq == 0
        th.join(2)
        links.append(r)
        return r

    yield robot_sock, link
    for r in links:
        r.disconnect()
    robot_sock.close()


def _nothing_waiting(sock: socket.socket) -> bool:
    sock.setblocking(False)
    try:
        sock.recv(256)
    except BlockingIOError:
        return True
    finally:
        sock.settimeout(2)
    return False


def test_a_rehearsal_sends_its_scratch_command_to_its_own_sink_never_to_the_robot(fake_robot):
    robot_sock, link = fake_robot
    r = link()
    sent = []
    r.sock = _Spy(r.sock, sent)
    r.send_velocity(0, np.full(6, 0.01))  # one real command: the robot gets it
    assert P.try_decode(robot_sock.recv(256)).seq == 0
    counters = r.counters()
    for _ in range(5):
        r.rehearse_send()
    assert _nothing_waiting(robot_sock)  # not one rehearsal datagram reached the robot
    assert [a for _, a in sent[1:]] == [r._sink_addr] * 5  # each went to the link's own sink ...
    cmd = P.try_decode(sent[-1][0])
    assert isinstance(cmd, P.Command) and cmd.seq == 0  # ... as the scratch packet it packed
    assert _nothing_waiting(r._sink)  # and was read back there
    assert r.counters() == counters  # nothing counted: no tx_commands, no rx


def test_rehearse_sendto_off_opens_no_sink_and_a_failing_sink_turns_itself_off(fake_robot):
    robot_sock, link = fake_robot
    r = link(rehearse_sendto=False)
    assert r._sink is None
    r.rehearse_send()  # packs only
    assert _nothing_waiting(robot_sock)

    r2 = link()
    assert r2._sink is not None
    r2._sink_addr = ("127.0.0.1", 0)  # a destination the kernel refuses (port 0): the warm-up goes, the link stays
    r2.rehearse_send()
    assert r2._sink is None and r2._sink_addr is None
    r2.rehearse_send()  # and from then on packs only
    r2.send_velocity(0, np.zeros(6))
    assert P.try_decode(robot_sock.recv(256)).seq == 0


class _Spy:
    """A socket whose sendto calls are recorded (payload, address), then made."""

    def __init__(self, sock: socket.socket, log: list):
        self._sock, self._log = sock, log

    def sendto(self, data, addr):
        self._log.append((bytes(data), addr))
        return self._sock.sendto(data, addr)

    def __getattr__(self, name):
        return getattr(self._sock, name)


def test_status_waiting_and_the_kernel_arrival_time_of_the_newest_status(fake_robot):
    robot_sock, link = fake_robot
    r = link()
    client = r.local_address
    assert not r.status_waiting()
    robot_sock.sendto(_status(1), client)
    t_sent = time.perf_counter_ns()
    time.sleep(0.03)
    assert r.status_waiting()  # what a rehearsal asks before its call and its send path
    st = r.read_state(0.5)
    assert st is not None and st.seq == 1 and not r.status_waiting()
    arrived = r.status_arrival_ns()
    # the kernel stamped it on arrival, 30 ms before it was read (the clocks' conversion is good to well under 5 ms)
    assert t_sent - 5_000_000 < arrived < t_sent + 5_000_000
    assert st.received_ns - arrived > 25_000_000
    # a datagram read after the newest status (here a foreign one) carries the socket's stamp: not the status's
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.sendto(b"not a status", client)
    time.sleep(0.01)
    assert r.read_state(0.0) is None and r.rx["foreign"] == 1
    assert r.status_arrival_ns() == 0
    other.close()


class FakeClock:
    def __init__(self):
        self.t = 10**12

    def __call__(self) -> int:
        return self.t


def _on_a_clock(r: GacRobot, clock: FakeClock, arrives_ns: int, poll_ns: int = 2_000) -> None:
    """The link's waits on ``clock``: the status (already in its socket) counts as arrived at ``arrives_ns``; a select()
    sleeps until then or its timeout, a poll of the socket takes ``poll_ns``."""
    real_drain = r._drain

    def drain():
        clock.t += poll_ns
        return real_drain() if clock.t >= arrives_ns else None

    def wait_readable(timeout_s: float) -> None:
        clock.t = min(clock.t + int(timeout_s * 1e9), max(clock.t, arrives_ns))

    r._drain, r._wait_readable = drain, wait_readable


@pytest.mark.parametrize("begins_ms", [0.0, 15.0])
def test_one_rehearsal_early_then_again_and_again_through_the_spin_cut_by_the_status(fake_robot, begins_ms):
    """loop.rehearse_s over the gac link, on an injected clock: the status due at 30 ms, arriving at 32.5 ms, the
    rehearsal lead 20 ms, the spin from 10 ms before it is due. A read from 0 ms sleeps to 10 ms, rehearses once, sleeps
    to the spin and rehearses again and again in it until the status is in; a read from 15 ms (inside the lead: the
    status may come any moment) does not rehearse at all."""
    robot_sock, link = fake_robot
    r = link()
    robot_sock.sendto(_status(1), r.local_address)
    time.sleep(0.05)  # in the link's socket; "arrived" when the fake clock says so
    clock = FakeClock()
    t0 = clock.t
    due, arrives, spin_from = t0 + 30_000_000, t0 + 32_500_000, t0 + 20_000_000
    _on_a_clock(r, clock, arrives)
    calls = []

    def rehearsal():
        calls.append(clock.t)
        clock.t += 50_000  # a section's worth of work

    r.rehearsal = RehearsalSchedule(rehearsal, 0.020, repeat=False, clock=clock)  # the loop's schedule, handed to the link
    clock.t = t0 + int(begins_ms * 1e6)
    st = r.read_state(0.2, due_ns=due, spin_s=0.010)
    assert st is not None and st.seq == 1 and clock.t >= arrives
    if begins_ms > 0:
        assert calls == []
        return
    early = [c for c in calls if c < spin_from]
    assert len(early) == 1 and due - 20_000_000 <= early[0] < due - 20_000_000 + 10_000  # at the lead, asleep before
    spun = [c for c in calls if c >= spin_from]
    assert spun and spun[0] < spin_from + 10_000  # from the spin's start
    assert all(b - a == 52_000 for a, b in zip(spun, spun[1:]))  # back to back, one poll between
    assert arrives - 52_000 <= spun[-1] < arrives  # the last just before the status was in
    assert r.rehearsal.count == len(calls)


def test_what_the_gac_link_puts_on_the_wire_keeps_the_direction_asked_for(fake_robot):
    """Issue 30, asked of every link: a request beyond the limits on several axes in different ratios leaves on the wire
    on the line asked for, scaled by one factor (here the gac link; the J519 and in-process links in their files)."""
    robot_sock, link = fake_robot
    r = link()
    V = r.limiter.V
    want = np.array([2.0 * V[0], -0.5 * V[1], 3.0 * V[2], 0.0, 0.1 * V[4], 0.0])
    for seq in range(400):
        r.send_velocity(seq, want)
        got = np.array(P.try_decode(robot_sock.recv(256)).qdot)
        cos = got @ want / (np.linalg.norm(got) * np.linalg.norm(want))
        assert 1 - cos < 1e-4, (seq, got)
    moving = np.abs(want) > 0
    np.testing.assert_allclose(got, want * np.min(V[moving] / np.abs(want[moving])), rtol=1e-6)  # one factor for all
