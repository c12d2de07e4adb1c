"""FANUC Stream Motion (J519) and ATI Net F/T: golden bytes, fuzzing, the emulated controller, the runtime's link."""

import struct
import threading

import numpy as np
import pytest

from gac_runtime.common.errors import PreflightError, ProtocolError
from gac_runtime.control.task import load_task
from gac_runtime.core.limits import JointLimiter
from gac_runtime.emulator.config import EmulatorConfig
from gac_runtime.emulator.controller import EmulatedController
from gac_runtime.emulator.stream_motion_server import StreamMotionEmulatorConfig, StreamMotionServer
from gac_runtime.robots import LRMATE200ID7L
from gac_runtime.robots.stream_motion import StreamMotionConfig
from gac_runtime.robots.stream_motion.robot import StreamMotionRobot
from gac_runtime.robots.stream_motion.session import UdpTransport
from gac_runtime.transport import netft as N
from gac_runtime.transport import stream_motion as S

from conftest import start_emulator

# ----------------------------------------------------------------------------- golden vectors, from the offsets

IO = bytes(range(256))
# STATUS v4 (416 B): type 204, version 4, seq 7, status 0x05, robot_status 0, contact 0, unused 0, t 16 ms,
# position 9 x f32, joints 9 x f32, currents 9 x f32, safety_scale, force 6 x f32, fs_type 2, io
GOLDEN_STATUS_V4 = (
    bytes.fromhex("000000cc" "00000004" "00000007" "05" "00" "00" "00" "00000010")
    + b"".join(struct.pack(">f", v) for v in (450.0, 0.0, 300.0, 180.0, 0.0, 0.0, 0, 0, 0))
    + b"".join(struct.pack(">f", v) for v in (0.0, 11.5, -35.25, 0.0, -43.0, 0.0, 0, 0, 0))
    + bytes(36) + struct.pack(">f", 1.0)
    + b"".join(struct.pack(">f", v) for v in (1.0, -2.0, 4.9, 0.125, 0.0, -0.5)) + bytes.fromhex("00000002") + IO
)
GOLDEN_STATUS_V3 = GOLDEN_STATUS_V4[:4].replace(b"\xcc", b"\xca") + bytes.fromhex("00000003") + GOLDEN_STATUS_V4[8:132] + IO
# COMMAND (344 B): type 201, version 4, seq 7, last 1, motion 1, unused 0xffff, 9 x f64 deg, io
GOLDEN_COMMAND = (bytes.fromhex("000000c9" "00000004" "00000007" "01" "01" "ffff")
                  + b"".join(struct.pack(">d", v) for v in (0.5, 11.5, -35.25, 0.0, -43.0, 90.0, 0, 0, 0)) + IO)
GOLDEN_THRESHOLD_REQ = bytes.fromhex("00000003" "00000004" "00000002" "00000001")
GOLDEN_CAPABILITY = bytes.fromhex("00000007" "00000004" "00000001" "00000008" "00000000" "00000004" "00000000")
GOLDEN_START = bytes.fromhex("000000c8" "00000003")
GOLDEN_STOP = bytes.fromhex("00000002" "00000004")
GOLDEN_RDT_REQUEST = bytes.fromhex("1234" "0002" "00000000")
GOLDEN_RDT_RECORD = bytes.fromhex("00000001" "00000009" "00000000") + struct.pack(">6i", 1_500_000, -2_000_000, 0, 10, -20, 30)


def test_status_golden_vectors_both_versions():
    s = S.decode_from_robot(GOLDEN_STATUS_V4)
    assert (s.version, s.seq, s.time_stamp_ms, s.fs_type) == (4, 7, 16, S.FS_EXTERNAL)
    assert s.status == S.Status.MOTION_POSSIBLE | S.Status.SYSTEM_READY and not s.robot_status
    assert s.joint_deg[:6] == (0.0, 11.5, -35.25, 0.0, -43.0, 0.0) and s.force == (1.0, -2.0, pytest.approx(4.9), 0.125, 0.0, -0.5)
    assert s.io == IO and S.encode_status(s) == GOLDEN_STATUS_V4
    v3 = S.decode_from_robot(GOLDEN_STATUS_V3)
    assert len(GOLDEN_STATUS_V3) == 388 and v3.version == 3 and v3.force is None and v3.joint_deg == s.joint_deg
    assert S.encode_status(v3) == GOLDEN_STATUS_V3


def test_command_and_control_golden_vectors():
    c = S.decode_from_client(GOLDEN_COMMAND)
    assert (c.version, c.seq, c.last, c.motion, c.unused) == (4, 7, True, True, 0xFFFF)
    assert c.joint_deg[:6] == (0.5, 11.5, -35.25, 0.0, -43.0, 90.0) and c.io == IO
    assert S.encode_command(c) == GOLDEN_COMMAND
    buf = S.command_buffer()
    S.pack_command_into(buf, 4, 7, (0.5, 11.5, -35.25, 0.0, -43.0, 90.0), last=True)
    assert bytes(buf[:88]) == GOLDEN_COMMAND[:88]
    assert S.decode_from_client(GOLDEN_THRESHOLD_REQ) == S.ThresholdRequest(4, 2, S.ThresholdKind.ACCELERATION)
    assert S.encode_threshold_request(4, 2, S.ThresholdKind.ACCELERATION) == GOLDEN_THRESHOLD_REQ
    cap = S.decode_from_robot(GOLDEN_CAPABILITY)
    assert (cap.sampling_rate_ms, cap.available_version, cap.set) == (8, 4, False) and S.encode_capability(cap) == GOLDEN_CAPABILITY
    assert S.encode_start(3) == GOLDEN_START and S.encode_stop(4) == GOLDEN_STOP
    reply = S.ThresholdReply(4, 1, S.ThresholdKind.JERK, 2000, 0, tuple(float(i) for i in range(20)), (5.0,) * 20)
    b = S.encode_threshold_reply(reply)
    assert len(b) == 184 and b[24:28] == struct.pack(">f", 0.0) and b[104:108] == struct.pack(">f", 5.0)
    assert S.decode_from_robot(b) == reply


def test_rdt_golden_vectors():
    assert N.encode_request(N.Command.START_REALTIME) == GOLDEN_RDT_REQUEST
    assert N.decode_request(GOLDEN_RDT_REQUEST) == N.Request(N.Command.START_REALTIME, 0)
    r = N.decode_record(GOLDEN_RDT_RECORD)
    assert (r.rdt_sequence, r.ft_sequence, r.status) == (1, 9, 0)
    assert r.wrench() == (1.5, -2.0, 0.0, 1e-5, -2e-5, 3e-5) and N.encode_record(r) == GOLDEN_RDT_RECORD
    assert N.to_counts((1e9, 0, 0, 0, 0, 0))[0] == 2**31 - 1  # saturates as a converter does


@pytest.mark.parametrize("decode, seeds", [
    (S.decode_from_robot, [GOLDEN_STATUS_V4, GOLDEN_STATUS_V3, GOLDEN_CAPABILITY]),
    (S.decode_from_client, [GOLDEN_COMMAND, GOLDEN_THRESHOLD_REQ, GOLDEN_START, GOLDEN_STOP]),
    (N.decode_record, [GOLDEN_RDT_RECORD]),
    (N.decode_request, [GOLDEN_RDT_REQUEST]),
])
def test_fuzzed_datagrams_give_typed_errors_only(decode, seeds):
    """10 000 datagrams per decoder: random bytes, truncations, bit flips and splices of valid packets."""
    rng = np.random.default_rng(0)
    ok = bad = 0
    for i in range(10_000):
        kind = i % 4
        base = bytearray(seeds[i % len(seeds)])
        if kind == 0:
            data = rng.bytes(int(rng.integers(0, 500)))
        elif kind == 1:
            data = bytes(base[: int(rng.integers(0, len(base) + 1))])
        elif kind == 2:
            for _ in range(int(rng.integers(1, 8))):
                j = int(rng.integers(0, len(base)))
                base[j] ^= 1 << int(rng.integers(0, 8))
            data = bytes(base)
        else:
            data = bytes(base) + rng.bytes(int(rng.integers(1, 40)))
        try:
            decode(data)
            ok += 1
        except ProtocolError:
            bad += 1
    assert ok + bad == 10_000 and bad > 2_000


# ----------------------------------------------------------------------------- the emulated controller and the link


@pytest.fixture(scope="module")
def task():
    return load_task("default")


def serve(task, mode="lockstep", **sm):
    c = EmulatedController(LRMATE200ID7L, EmulatorConfig(lockstep_timeout_s=5.0), task, seed=1)
    srv = StreamMotionServer(c, "127.0.0.1", 0, mode, StreamMotionEmulatorConfig(**sm))
    th = threading.Thread(target=srv.serve, kwargs={"max_sessions": 1, "max_duration_s": 30}, daemon=True)
    th.start()
    return srv, th


def link(srv, **cfg):
    return StreamMotionRobot(StreamMotionConfig(robot_port=srv.address[1], connect_timeout_s=1.0, **cfg), LRMATE200ID7L, 0.5, 0.008)


def realtime_sm_emulator(tmp_path, name: str):
    """A one-session real-time `gac emulator --protocol stream-motion` process (its summary: tmp_path/NAME.json), and
    a link to it with the kernels loaded first, as the runtime loads them before it connects."""
    import subprocess

    from gac_runtime.apps.procs import free_udp_port
    from gac_runtime.core import kernels as K

    port = free_udp_port()
    emu = start_emulator("--protocol", "stream-motion", "--mode", "realtime", "--port", str(port), "--sessions", "1",
                         "--summary-json", str(tmp_path / f"{name}.json"), stderr=subprocess.PIPE)
    K.compile_all()  # (without, the limiter's first command would load them, 1 s late)
    return emu, StreamMotionRobot(StreamMotionConfig(robot_port=port, connect_timeout_s=5.0), LRMATE200ID7L, 0.5, 0.008)


def test_preflight_reads_the_controllers_tables_and_starts_at_the_measured_position(task):
    srv, th = serve(task)
    r = link(srv)
    st = r.connect()
    q_start = st.q.copy()
    assert r.info["version"] == 4 and r.info["cycle_ms"] == 8
    v = np.radians(r.info["velocity_deg_s"])
    np.testing.assert_allclose(v, LRMATE200ID7L.qdot_max, rtol=1e-6)  # the emulator serves the description's numbers
    np.testing.assert_allclose(r.limiter.limits.velocity, np.array(LRMATE200ID7L.qdot_max) * 0.5, rtol=1e-6)
    np.testing.assert_allclose(r.q_cmd, st.q)
    for _ in range(50):  # a stream of commands moving J1 within the limits: no alarm, the arm follows
        r.send_velocity(st.seq, [0.3, 0, 0, 0, 0, 0])
        st = r.read_state(1.0)
    assert st.status.ready and not st.status.stopped and srv.alarms == 0
    assert st.q[0] - q_start[0] > 0.05  # J1 moved as commanded (50 cycles, ramping up to 0.3 rad/s)
    r.stop()
    th.join(10)
    assert srv.sessions_done == 1 and srv.check.peak["acceleration"] <= 1.0 and srv.check.peak["jerk"] <= 1.0


@pytest.mark.parametrize("switch, words", [
    ({"e_stopped": True}, "e-stopped"), ({"teach_pendant_enabled": True}, "teach pendant is enabled"),
    ({"in_error": True}, "in error"),
])
def test_preflight_refuses_an_unfit_controller(task, switch, words):
    srv, th = serve(task, **switch)
    with pytest.raises(PreflightError, match=words):
        link(srv).connect()
    th.join(10)
    assert srv.rx["command"] == 0 and srv.sessions_done == 1  # the refusal stopped the stream; nothing was commanded


def test_preflight_refuses_another_cycle_time(task):
    c = EmulatedController(LRMATE200ID7L, EmulatorConfig(cycle_s=0.004), task)
    srv = StreamMotionServer(c, "127.0.0.1", 0, "lockstep")
    th = threading.Thread(target=srv.serve, kwargs={"max_duration_s": 3}, daemon=True)
    th.start()
    with pytest.raises(PreflightError, match="cycles every 4 ms but controller.period_s is 8 ms"):
        link(srv).connect()
    srv.request_stop()
    th.join(10)


def test_a_command_that_jumps_makes_the_controller_alarm(task):
    srv, th = serve(task)
    t = UdpTransport("127.0.0.1", srv.address[1])
    t.send(S.encode_start(4))
    st = S.decode_from_robot(t.recv(2.0))
    q = np.array(st.joint_deg)
    t.send(S.encode_command(S.Command(4, st.seq, False, True, tuple(q))))  # holding still: fine
    st = S.decode_from_robot(t.recv(2.0))
    assert not st.robot_status & S.RobotStatusBits.IN_ERROR
    q[0] += 2.0  # a 2 deg step in one 8 ms cycle: 250 deg/s from rest, far beyond the acceleration table
    t.send(S.encode_command(S.Command(4, st.seq, False, True, tuple(q))))
    st = S.decode_from_robot(t.recv(2.0))
    assert st.robot_status & S.RobotStatusBits.IN_ERROR and not st.status & S.Status.MOTION_POSSIBLE
    assert srv.alarms == 1 and "acceleration" in srv.controller.alarm_detail
    t.send(S.encode_stop(4))
    t.close()
    th.join(10)


def test_dry_run_moves_nothing_and_reports_what_it_would_send(task):
    srv, th = serve(task)
    r = link(srv, dry_run=True)
    st = r.connect()
    q0 = st.q.copy()
    for _ in range(60):
        r.send_velocity(st.seq, [0.5, 0.2, 0, 0, 0, 0])
        st = r.read_state(1.0)
    np.testing.assert_allclose(st.q, q0, atol=1e-3)  # do_motn_ctrl = 0: the arm stayed (its servo holds it under gravity)
    assert np.linalg.norm(r.q_cmd - q0) > 0.05  # while the stream it would have sent moved on
    peaks = r.counters()
    assert 0 < peaks["would_send_peak_acceleration_ratio"] <= 0.5 + 1e-6  # joint_speed_scale 0.5 of the tables
    r.stop()
    th.join(10)
    assert srv.alarms == 0


class Twice(UdpTransport):
    """The real socket, with every status delivered twice (the copy on the next read): a duplicating network."""

    def __init__(self, host, port):
        super().__init__(host, port)
        self.held = []

    def recv(self, timeout_s):
        if self.held and timeout_s > 0:  # a read's first recv: the copy arrives late, on its own
            return self.held.pop(0)
        data = super().recv(timeout_s)
        if data is not None and len(data) >= S.SIZES["status_v3"]:
            self.held.append(data)
        return data


def test_a_duplicated_status_is_answered_once_and_the_wait_goes_on_for_the_next(task):
    """Issue 10, over J519: a status seen twice got a second command (q_cmd stepped twice in one cycle: an alarm), and
    a duplicated or older status ended a robot-paced read at once (stale_state)."""
    srv, th = serve(task)
    r = StreamMotionRobot(StreamMotionConfig(robot_port=srv.address[1], connect_timeout_s=1.0), LRMATE200ID7L, 0.5, 0.008,
                          transport=Twice("127.0.0.1", srv.address[1]))
    st = r.connect()
    for _ in range(60):
        r.send_velocity(st.seq, [0.3, -0.2, 0, 0, 0, 0])
        r.send_velocity(st.seq, [0.3, -0.2, 0, 0, 0, 0])  # the loop's stale path answers its last status again
        nxt = r.read_state(1.0)
        assert nxt is not None and nxt.seq == st.seq + 1  # the copy of st was skipped, the wait went on
        st = nxt
    # every copy was dropped: by the read (it came alone) or by the drain (it came with the next status, before it:
    # dropped for the newer one; after it: dropped as older). No real status was (each read gave the next seq).
    rx = r.session.rx
    # (which way each went is timing: rx_duplicate 69 on an idle VM, 30 with three busy test workers beside it)
    assert r.rx_duplicate + rx["status_dropped_older"] + rx["status_dropped_for_newer"] >= 59 and r.rx_duplicate >= 20
    assert r.commands_skipped_answered == 60
    assert srv.rx["command"] == 60 and srv.rx["command_out_of_step"] == 0 and srv.alarms == 0
    r.stop()
    th.join(10)
    assert srv.check.peak["acceleration"] <= 0.5 + 1e-6 and srv.alarms == 0


class Script:
    def __init__(self, datagrams):
        self.datagrams = list(datagrams)

    def recv(self, timeout_s):
        return self.datagrams.pop(0) if self.datagrams else None

    def send(self, data):
        pass

    def close(self):
        pass


def test_the_newest_status_is_the_latest_in_sequence_not_the_last_to_arrive():
    def status(seq):
        return S.encode_status(S.StatusPacket(4, seq, S.Status(1), S.RobotStatusBits(0), S.ContactStop.NONE, 8 * seq,
                                             (0.0,) * 6, (0.0,) * 6, (0.0,) * 9, 1.0, (0.0,) * 6, S.FS_UNAVAILABLE))
    from gac_runtime.robots.stream_motion.session import StreamMotionSession
    s = StreamMotionSession(Script([status(5), status(7), status(6), status(7)]), 4)
    assert s.newest_status(0.0).seq == 7
    assert s.rx["status"] == 4 and s.rx["status_dropped_for_newer"] == 1 and s.rx["status_dropped_older"] == 2
    s = StreamMotionSession(Script([status(0xFFFFFFFF), status(1)]), 4)  # across the wrap
    assert s.newest_status(0.0).seq == 1


def test_a_missed_command_coasts_the_arm_at_the_streams_velocity_and_the_next_is_no_step(task):
    """As a real J519 (facts.md: it coasts ~120 ms at the last velocity): a command that missed its cycle leaves the
    reference moving, and the next command on the client's own trajectory is within the tables; the servo, its
    reference interpolated and filtered, is asked for nothing beyond the limits and ends at the stream's velocity."""
    c = EmulatedController(LRMATE200ID7L, EmulatorConfig(), task, seed=1)
    srv = StreamMotionServer(c, "127.0.0.1", 0, "realtime")
    addr = ("127.0.0.1", srv.address[1])  # statuses go back to the server's own socket: nobody listens to them
    srv._handle(S.Start(4), addr)
    q0, dt = np.degrees(c.servo_reference()), 0.008
    v = np.zeros(9)
    lim = JointLimiter(LRMATE200ID7L.joint_limits(0.5), dt)
    q = np.zeros(9)
    q[:6] = q0
    for k in range(60):
        v[:6] = np.degrees(lim(np.array([0.4, 0.3, 0, 0, 0, 0])))
        q = q + v * dt
        if k in (4, 5, 9, 20, 21, 22, 23):  # these came too late: the controller saw no command in their cycles
            before = c.qdot_cmd[0]
            srv._cycle()
            assert c.qdot_cmd[0] >= before - 1e-9 and before > 0  # the reference goes on (a ramp up still ramps), not stopping
            continue
        srv._handle(S.Command(4, srv._seq(), False, True, tuple(q)), addr)
        srv._cycle()
    assert srv.alarms == 0 and srv.check.peak["acceleration"] <= 0.5 + 1e-6 and srv.check.peak["jerk"] <= 1.0
    # the stream the client shaped at 0.5 of the tables, judged over its gaps: about as shaped, no alarm
    assert srv.alarms == 0 and srv.check.peak["acceleration"] <= 0.5 + 1e-6 and srv.check.peak["jerk"] <= 0.6
    assert c.session_missed == 7 and not c.bits.stopped
    assert c.counters.limit_violations == 0 and c.counters.peak_jerk_ratio <= 1.0, c.counters
    assert np.degrees(c.qdot_cmd[0]) == pytest.approx(v[0], rel=1e-3)  # through the lag, at the stream's velocity
    srv.sock.close()


def test_the_arm_ends_at_the_last_commanded_position_through_the_servos_lag(task):
    """FANUC's client ends a move with its last command: the reference (delayed, filtered) still goes there and the
    arm stands at it; it neither stops short by the lag nor drifts on at the velocity of the cycle before."""
    c = EmulatedController(LRMATE200ID7L, EmulatorConfig(), task, seed=1)
    srv = StreamMotionServer(c, "127.0.0.1", 0, "realtime")
    addr = ("127.0.0.1", srv.address[1])
    srv._handle(S.Start(4), addr)
    q = np.zeros(9)
    q[:6] = np.degrees(c.servo_reference())
    q_end = q.copy()
    q_end[5] += 2.0
    n = 60
    for k in range(n + 1):  # J6 2 degrees on a cosine ramp, as FANUC's own test move, the last at rest at the end
        target = q + (q_end - q) * 0.5 * (1 - np.cos(np.pi * k / n))
        srv._handle(S.Command(4, srv._seq(), k == n, True, tuple(target)), addr)
        srv._cycle()
    for _ in range(40):
        srv._cycle()
    assert np.degrees(c.servo_reference()[5]) == pytest.approx(q_end[5], abs=1e-6)
    assert np.degrees(c.physics.q[5]) == pytest.approx(q_end[5], abs=0.01)
    assert np.all(np.abs(c.physics.qdot) < 1e-3) and srv.alarms == 0 and c.counters.limit_violations == 0
    srv.sock.close()


@pytest.mark.serial  # "not yet" holds for the 8 ms to the next status: a busy neighbour could stretch the check past it
def test_the_link_says_when_a_status_is_waiting_so_a_rehearsal_can_stop(task):
    """Runtime._rehearse asks status_waiting before the tick's call and its send path (RehearsalCut): over J519 the
    connected socket tells."""
    import time

    srv, th = serve(task, "realtime")
    r = link(srv)
    st = r.connect()
    assert not r.status_waiting()  # the first status read, the next one 8 ms away
    r.send_velocity(st.seq, np.zeros(6))
    deadline = time.monotonic() + 1.0
    while not r.status_waiting() and time.monotonic() < deadline:
        time.sleep(0.001)
    assert r.status_waiting()  # the next status is in, not yet read
    nxt = r.read_state(0.0)
    assert nxt is not None and nxt.seq > st.seq and not r.status_waiting()
    # and when it came: the kernel's stamp, before it was read (status arrival -> command, the summary's reply_us)
    arrived = r.status_arrival_ns()
    assert 0 < nxt.received_ns - arrived < 8_000_000
    r.send_velocity(nxt.seq, np.zeros(6))
    time.sleep(0.03)  # three or four statuses queue up; the newest is read last
    late = r.read_state(0.0)
    assert late is not None and 0 < late.received_ns - r.status_arrival_ns() < 8_500_000
    r.stop()
    th.join(10)
    assert not r.status_waiting()  # disconnected: nothing to tell


class FakeClock:
    def __init__(self):
        self.t = 1_000_000_000

    def __call__(self):
        return self.t


class StatusesOnAClock:
    """A J519 controller's statuses every 8 ms on a fake clock: a read's wait advances the clock, a status arrives
    when the clock reaches its time. What the link sends is kept (a rehearsal must send nothing)."""

    def __init__(self, clock: FakeClock, template: bytes, seq: int, first_ns: int, period_ns: int = 8_000_000):
        self.clock, self.template, self.seq = clock, S.try_decode_from_robot(template), seq
        self.next_ns, self.period_ns, self.sent, self._arrived = first_ns, period_ns, [], 0

    def send(self, data: bytes) -> None:
        self.sent.append(bytes(data))

    def recv(self, timeout_s: float) -> bytes | None:
        until = self.clock.t + int(timeout_s * 1e9)
        if self.next_ns <= until:
            self.clock.t = max(self.clock.t, self.next_ns)
            self._arrived, self.next_ns, self.seq = self.clock.t, self.next_ns + self.period_ns, self.seq + 1
            fields = {f: getattr(self.template, f) for f in self.template.__dataclass_fields__}
            return S.encode_status(S.StatusPacket(**{**fields, "seq": self.seq}))
        self.clock.t = until
        return None

    def waiting(self) -> bool:
        return self.next_ns <= self.clock.t

    def arrival_ns(self) -> int:
        return self._arrived

    def close(self) -> None:
        pass


@pytest.mark.parametrize("repeat", [False, True], ids=["once", "repeat"])
def test_the_link_rehearses_the_tick_before_each_status_once_or_until_it_comes(task, repeat):
    """loop.rehearse_s over J519, on an injected clock: the read breaks its wait rehearse_s before the status is due and
    rehearses once, or (rehearse_repeat) again and again until the status is in, never after it; a read that begins
    inside that window does not rehearse (too late); every status is read, none twice; a rehearsal sends nothing."""
    from gac_runtime.robots.rehearsal import RehearsalSchedule

    srv, th = serve(task)
    r = link(srv)
    st = r.connect()
    clock = FakeClock()
    fake = StatusesOnAClock(clock, r.session._last_status, st.seq, clock.t + 8_000_000)
    r.session.t = fake
    calls: list[int] = []

    def rehearsal():  # as Runtime._rehearse: the send path's code (limiter, packing), nothing sent; 0.3 ms of work
        q_cmd = r.q_cmd.copy()
        r.rehearse_send()
        assert np.array_equal(r.q_cmd, q_cmd)
        calls.append(clock.t)
        clock.t += 300_000

    lead = 3_000_000
    r.rehearsal = RehearsalSchedule(rehearsal, lead * 1e-9, repeat, clock=clock)
    seqs = []
    for k in range(20):
        r.send_velocity(st.seq, np.full(6, 0.01))
        due = fake.next_ns  # the link is told when the status is due (the loop: from the last one's arrival)
        if k == 10:
            clock.t = due - lead // 2  # this read begins inside the window: too late to rehearse
        n0 = len(calls)
        nxt = r.read_state(0.1, due_ns=due)
        assert nxt is not None and nxt.seq == st.seq + 1 and nxt.received_ns
        seqs.append(nxt.seq)
        mine = calls[n0:]
        if k == 10:
            assert mine == []
        elif repeat:
            assert mine[0] == due - lead and len(mine) == lead // 300_000  # back to back through the window
            assert all(b - a == 300_000 for a, b in zip(mine, mine[1:])) and mine[-1] < due
        else:
            assert mine == [due - lead]  # once, at the window's start
        st = nxt
    assert seqs == list(range(seqs[0], seqs[0] + 20))  # every status read, none twice
    assert r.rehearsals == len(calls) == 19 * (10 if repeat else 1)
    assert len(fake.sent) == 20  # the commands; the rehearsals sent nothing
    r.session.t = UdpTransport("127.0.0.1", srv.address[1])  # the controller again, for the stop
    r.disconnect()
    srv.request_stop()
    th.join(10)


def _stream_after_a_stall(tmp_path, name: str, detect: bool) -> tuple[dict, StreamMotionRobot, float]:
    """Connect to a real-time `gac emulator --protocol stream-motion`, stall 0.2 s (25 statuses go by), then stream
    0.01 rad/s for 100 cycles answering each newest status; the emulator's summary, the link, joint 1's travel."""
    import json
    import time

    emu, r = realtime_sm_emulator(tmp_path, name)
    try:
        st = r.connect()
        q0 = st.q.copy()
        if not detect:
            r.status_waiting = lambda: False  # the link blind to the statuses gone by: it answers as if in time
            r.status_arrival_ns = lambda: 0
        time.sleep(0.2)
        for _ in range(100):
            r.send_velocity(st.seq, np.full(6, 0.01))
            nxt = r.read_state(0.5)
            assert nxt is not None
            st = nxt
        r.stop()
        r.disconnect()
        assert emu.wait(timeout=20) == 0
    finally:
        if emu.poll() is None:
            emu.kill()
    return json.loads((tmp_path / f"{name}.json").read_text()), r, float(st.q[0] - q0[0])


@pytest.mark.slow
def test_a_first_command_after_a_stall_holds_the_start_so_the_controller_takes_no_jerk(tmp_path):
    """The stream's first command answers the connect's status; after a stall the controller has passed it and drops
    it. The link holds the start until a command goes out with no newer status waiting, so the first command the
    controller takes is one step from the start."""
    em, r, travel = _stream_after_a_stall(tmp_path, "held", detect=True)
    assert r.start_commands_held >= 1 and r.counters()["start_commands_held"] == r.start_commands_held
    assert em["alarms"] == 0 and em["peak_ratio"]["jerk"] <= 1.0 + 1e-9, em
    assert em["rx"]["command_out_of_step"] >= 1  # the held answer to the passed status, dropped
    assert em["rx"]["command_out_of_step"] <= r.start_commands_held + 3  # (later, a host's late answers: rare)
    assert travel > 0.003  # and the stream went on (0.01 rad/s for most of 0.8 s)
    # the same stall with the link blind to it: the dropped step counted, the jump in one cycle beyond the jerk table
    em, r, _ = _stream_after_a_stall(tmp_path, "blind", detect=False)
    assert r.start_commands_held == 0 and em["alarms"] == 1, em


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_each_streams_first_statuses_are_sequence_1_2_3_as_a_raw_client_reads_them(task, mode):
    """Issue 29: a real controller's first status after START is sequence 1 (FANUC's client counts from 1 and logs a
    skip otherwise); the emulator's realtime cycle once advanced the arm before it, so its first status was 2."""
    import socket
    import time

    c = EmulatedController(LRMATE200ID7L, EmulatorConfig(lockstep_timeout_s=5.0), task, seed=1)
    srv = StreamMotionServer(c, "127.0.0.1", 0, mode, StreamMotionEmulatorConfig())
    th = threading.Thread(target=srv.serve, kwargs={"max_sessions": 3, "max_duration_s": 30}, daemon=True)
    th.start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(srv.address)
    sock.settimeout(2.0)
    try:
        for session in range(3):
            if session == 1:
                sock.send(S.encode_stop(4))  # FANUC's client sends a stop before it starts
            sock.send(S.encode_start(4))
            seqs = []
            while len(seqs) < 3:
                st = S.decode_from_robot(sock.recv(1024))
                assert isinstance(st, S.StatusPacket)
                seqs.append(st.seq)
                if mode == "lockstep" or len(seqs) == 3:  # answer each status (lockstep: the next comes after it)
                    sock.send(S.encode_command(S.Command(4, st.seq, len(seqs) == 3, True, st.joint_deg)))
            assert seqs == [1, 2, 3], (session, seqs)
            sock.send(S.encode_stop(4))
            end = time.monotonic() + 2.0
            while srv.sessions_done <= session and time.monotonic() < end:
                time.sleep(0.01)
            assert srv.sessions_done == session + 1
            try:  # the ended stream's last statuses, if any, are not the next stream's
                sock.settimeout(0.05)
                while True:
                    sock.recv(1024)
            except TimeoutError:
                sock.settimeout(2.0)
    finally:
        srv.request_stop()
        th.join(5)
        sock.close()


def test_the_link_counts_and_logs_once_a_stream_that_starts_elsewhere_or_skips(task, monkeypatch):
    """As FANUC's client ("Status seq skipped. Expected seq: 1 Received seq: 2"): the link counts a stream whose first
    status is not 1 and every status skipped, one warning line each kind per stream, and answers the newest."""
    from contextlib import contextmanager

    from gac_runtime.robots.stream_motion import session as session_module
    from gac_runtime.robots.stream_motion.session import StreamMotionSession

    @contextmanager
    def capture_logs():  # the session's own logger, whatever structlog's configuration (a worker's earlier tests)
        events = []

        class Log:
            def warning(self, event, **kw):
                events.append({"event": event, **kw})

        monkeypatch.setattr(session_module, "log", Log())
        yield events

    class Script:  # the statuses a controller sent, in order
        def __init__(self, seqs):
            st = S.decode_from_robot(GOLDEN_STATUS_V4)
            self.q = [S.encode_status(S.StatusPacket(*(getattr(st, f) if f != "seq" else s for f in st.__dataclass_fields__)))
                      for s in seqs]

        def send(self, data):
            pass

        def recv(self, timeout_s):  # one status a cycle: newest_status reads one, then finds the socket empty
            self.gap = not getattr(self, "gap", True)
            return self.q.pop(0) if self.q and not self.gap else None

    with capture_logs() as logs:
        s = StreamMotionSession(Script([3, 4, 7, 8, 9, 12]), 4)
        s.start()
        seen = [s.newest_status(0).seq for _ in range(6)]
    assert seen == [3, 4, 7, 8, 9, 12]
    assert s.rx["status_seq_start_elsewhere"] == 1 and s.rx["status_seq_skipped"] == 2 + 2
    warned = [e for e in logs if e["event"] == "stream_motion_status_seq"]
    assert [(e["expected"], e["received"]) for e in warned] == [(1, 3), (5, 7)]  # one line each kind
    with capture_logs() as logs:
        s = StreamMotionSession(Script([1, 2, 3, 3, 2, 4]), 4)
        s.start()
        [s.newest_status(0) for _ in range(6)]
    assert not s.rx["status_seq_start_elsewhere"] and not s.rx["status_seq_skipped"]  # duplicates, reordering: no skip
    assert not [e for e in logs if e["event"] == "stream_motion_status_seq"]


def test_a_nan_anywhere_in_a_status_or_a_command_position_reply_is_refused():
    """Issue 24.14: NaN was accepted in the status's currents, in its force block when fs_type was not a sensor's, and
    in a COMMAND POSITION reply. Offsets (v4): current at 92, force at 132, fs_type at 156."""
    nan = struct.pack(">f", float("nan"))
    assert isinstance(S.try_decode_from_robot(GOLDEN_STATUS_V4), S.StatusPacket)
    for off, fs in ((92, None), (124, None), (132, S.FS_UNAVAILABLE), (152, S.FS_UNSELECTED), (132, S.FS_EXTERNAL)):
        data = bytearray(GOLDEN_STATUS_V4)
        data[off:off + 4] = nan
        if fs is not None:
            struct.pack_into(">I", data, 156, fs)
        assert isinstance(S.try_decode_from_robot(bytes(data)), ProtocolError), (off, fs)
    reply = S.encode_command_position_reply(S.CommandPositionReply(4, 16, (0.0,) * 9, (0.0,) * 9))
    bad = bytearray(reply)
    bad[len(bad) - 4:] = nan
    assert isinstance(S.try_decode_from_robot(bytes(reply)), S.CommandPositionReply)
    assert isinstance(S.try_decode_from_robot(bytes(bad)), ProtocolError)


def test_what_the_j519_link_streams_keeps_the_direction_asked_for(task):
    """Issue 30, asked of every link: the J519 link's positions, differenced, lie on the line asked for."""
    srv, th = serve(task)
    r = link(srv)
    st = r.connect()
    V = r.limiter.V
    want = np.array([2.0 * V[0], -0.2 * V[1], 0.0, 0.0, 0.3 * V[4], 1.5 * V[5]])
    q_prev = r.q_cmd.copy()
    moved = 0
    for _ in range(60):
        held = r.start_commands_held
        r.send_velocity(st.seq, want)
        step = (r.q_cmd - q_prev) / r.dt  # what the command carries, in rad/s
        q_prev = r.q_cmd.copy()
        if moved == 0 and r.start_commands_held == held + 1:  # a start answered late (a loaded host): held, by design
            assert not step.any(), step
        else:
            cos = step @ want / (np.linalg.norm(step) * np.linalg.norm(want))
            assert 1 - cos < 1e-4, step
            moved += 1
        st = r.read_state(1.0)
        assert st is not None
    assert moved >= 50
    r.stop()
    r.disconnect()
    th.join(10)
    assert srv.alarms == 0, srv.controller.alarm_detail
