"""The gain channel over real UDP sockets on 127.0.0.1: every safety rule, telemetry, and `gac gains set`."""

import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from gac_runtime.control.arbiter import GainArbiter, GainChannelConfig
from gac_runtime.runtime.gain_server import GainServer
from gac_runtime.transport.gain_client import GainClient
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.apps.procs import free_udp_port
from gac_runtime.transport import gain_protocol as GP

pytestmark = pytest.mark.serial  # leases and heartbeats in wall-clock time: run alone, after the parallel pass (make test)

DT = 0.008
BASE = PAPER_MAPPING.gains(np.zeros(6))


def make(**kw):
    cfg = GainChannelConfig(port=0, **kw)
    arb = GainArbiter(cfg, PAPER_MAPPING, DT)
    srv = GainServer(cfg, arb)
    return cfg, arb, srv


def pump(srv, arb, seconds=0.05, base=BASE, now=None):
    """Let the datagrams land, then run ticks of poll + step."""
    t_end = time.monotonic() + seconds
    k = d = None
    while time.monotonic() < t_end:
        now_ = time.monotonic() if now is None else now
        srv.poll(now_)
        k, d = arb.step(base, now_)
        time.sleep(0.001)
    return k, d


def telemetry_of(srv, arb, k, d, client):
    srv.publish(time.monotonic(), lambda: GP.Telemetry(1, 1, 0.0, 0, arb.source, arb.last_seq, GP.TelemetryFlags(int(arb.clamped)),
                                                        (0.0,) * 6, tuple(k[:3]), tuple(k[3:]), tuple(d), tuple(arb.req_k[:3]),
                                                        tuple(arb.req_k[3:]), (0.0,) * 6, dict(arb.counters)))
    return client.telemetry(1.0)


@pytest.fixture
def channel():
    cfg, arb, srv = make(slew_tau_s=0.0)
    client = GainClient("127.0.0.1", srv.address[1])
    yield cfg, arb, srv, client
    client.close()
    srv.close()


def test_base_source_until_a_packet_arrives(channel):
    cfg, arb, srv, client = channel
    k, _ = pump(srv, arb)
    assert arb.source == "base" and np.allclose(k, BASE)
    client.set([800, 800, 300], [150, 150, 150])
    k, d = pump(srv, arb)
    assert arb.source == "udp" and np.allclose(k, [800, 800, 300, 150, 150, 150])
    assert np.allclose(d, 8 * np.sqrt(k))
    client.defaults()
    k, _ = pump(srv, arb)
    assert arb.source == "base" and np.allclose(k, BASE)


def test_out_of_bounds_gain_is_clamped_and_reported_in_telemetry(channel):
    cfg, arb, srv, client = channel
    client.subscribe(100)
    client.set([1e6, 5.0, 300], [150, 1e4, 1.0])
    k, d = pump(srv, arb)
    b = cfg.bounds
    assert np.allclose(k, [b.kp_max[0], b.kp_min[1], 300, 150, b.kr_max[1], b.kr_min[2]])
    t = telemetry_of(srv, arb, k, d, client)
    assert t.flags & GP.TelemetryFlags.CLAMPED
    assert t.req_kp == (1e6, 5.0, 300.0) and t.kp[0] == pytest.approx(b.kp_max[0])
    assert t.counters["clamped"] == 1 and t.counters["accepted"] == 1


def test_replayed_and_old_packets_are_dropped(channel):
    cfg, arb, srv, client = channel
    pkt = GP.encode_gain(1000, [800, 800, 300], [150] * 3)
    client.sock.sendto(pkt, client.addr)
    k, _ = pump(srv, arb)
    assert np.allclose(k[:3], [800, 800, 300])
    client.sock.sendto(GP.encode_gain(999, [50, 50, 50], [50] * 3), client.addr)  # older
    client.sock.sendto(pkt, client.addr)  # the same again
    k, _ = pump(srv, arb)
    assert np.allclose(k[:3], [800, 800, 300])
    assert arb.counters["replay"] == 2 and arb.counters["accepted"] == 1


def test_with_a_key_an_unsigned_packet_changes_nothing(tmp_path):
    key_file = tmp_path / "key"
    key_file.write_bytes(b"s3cret-key\n")
    cfg, arb, srv = make(slew_tau_s=0.0, hmac_key_file=str(key_file))
    try:
        plain = GainClient("127.0.0.1", srv.address[1])
        wrong = GainClient("127.0.0.1", srv.address[1], key=b"not-the-key")
        signed = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
        signed.session = wrong.session = plain.session = srv.session  # as learned from its telemetry (GainClient.join)
        plain.set([900, 900, 900], [300] * 3)
        wrong.set([900, 900, 900], [300] * 3)
        k, _ = pump(srv, arb)
        assert arb.source == "base" and np.allclose(k, BASE)
        assert arb.counters["auth"] == 2 and arb.counters["accepted"] == 0
        signed.set([900, 900, 900], [300] * 3)
        k, _ = pump(srv, arb)
        assert arb.source == "udp" and np.allclose(k[:3], 900)
        for c in (plain, wrong, signed):
            c.close()
    finally:
        srv.close()


def test_gain_step_is_slew_limited():
    cfg, arb, srv = make(slew_tau_s=0.1)
    client = GainClient("127.0.0.1", srv.address[1])
    try:
        now = 100.0
        srv.poll(now)
        arb.step(BASE, now)
        client.set([3000, 3000, 3000], [300] * 3)
        time.sleep(0.05)
        applied = []
        for i in range(100):  # ticks of 8 ms, simulated clock
            now += DT
            srv.poll(now)
            k, _ = arb.step(BASE, now)
            applied.append(k[2])
        applied = np.array(applied)
        alpha = DT / (0.1 + DT)
        assert applied[0] == pytest.approx(BASE[2] + alpha * (3000 - BASE[2]))  # a first-order step, no jump
        assert np.all(np.diff(applied) > 0)  # monotone approach
        k_half = BASE[2] + (3000 - BASE[2]) * (1 - (1 - alpha) ** 12)
        assert applied[11] == pytest.approx(k_half)
        assert applied[-1] == pytest.approx(3000, rel=1e-3)
    finally:
        client.close()
        srv.close()


def test_silence_falls_back_to_safe_gains():
    cfg, arb, srv = make(slew_tau_s=0.0, timeout_s=0.2)
    client = GainClient("127.0.0.1", srv.address[1])
    try:
        client.set([2000, 2000, 2000], [300] * 3)
        time.sleep(0.05)
        now = time.monotonic()
        srv.poll(now)
        k, _ = arb.step(BASE, now)
        assert arb.source == "udp"
        k, _ = arb.step(BASE, now + 0.19)
        assert arb.source == "udp"
        k, _ = arb.step(BASE, now + 0.25)
        assert arb.source == "safe" and arb.timed_out and arb.counters["timeouts"] == 1
        assert np.allclose(k, cfg.safe.stiffness(PAPER_MAPPING))
    finally:
        client.close()
        srv.close()


def test_a_persistent_set_stays_until_released_and_a_lease_expires():
    """Issue 12: `gac gains set` lasted 0.94 s, then safe gains; a set now persists, a stream's lease expires."""
    cfg, arb, srv = make(slew_tau_s=0.0, timeout_s=0.2)
    client = GainClient("127.0.0.1", srv.address[1])
    try:
        client.set([2000, 2000, 2000], [300] * 3, persist=True)
        time.sleep(0.05)
        now = time.monotonic()
        srv.poll(now)
        arb.step(BASE, now)
        k, _ = arb.step(BASE, now + 60.0)  # a minute of silence
        assert arb.source == "udp" and not arb.lease and not arb.timed_out
        np.testing.assert_allclose(k, [2000, 2000, 2000, 300, 300, 300])
        client.hold(persist=True)
        time.sleep(0.05)
        srv.poll(now + 61.0)
        arb.step(BASE, now + 61.0)
        assert arb.source == "hold" and arb.step(BASE, now + 120.0) is not None and arb.source == "hold"
        client.defaults()  # released: the base source again
        time.sleep(0.05)
        srv.poll(now + 121.0)
        k, _ = arb.step(BASE, now + 121.0)
        assert arb.source == "base" and np.allclose(k, BASE)
        client.set([900, 900, 900], [100] * 3)  # a lease (what a streaming tuner sends): it expires
        time.sleep(0.05)
        srv.poll(now + 122.0)
        arb.step(BASE, now + 122.0)
        assert arb.source == "udp" and arb.lease
        arb.step(BASE, now + 122.3)
        assert arb.source == "safe" and arb.timed_out
    finally:
        client.close()
        srv.close()


def test_non_finite_malformed_and_foreign_senders_are_counted(channel):
    cfg, arb, srv, client = channel
    good = GP.encode_gain(10**6, [500] * 3, [100] * 3)
    nan = good[:16] + struct.pack(">d", float("nan")) + good[24:]
    client.sock.sendto(nan, client.addr)
    client.sock.sendto(b"\x00\x00\x00\x10garbage", client.addr)
    client.sock.sendto(good[:4] + b"\x00\x00\x00\x09" + good[8:], client.addr)
    k, _ = pump(srv, arb)
    assert arb.source == "base"
    assert arb.counters["nonfinite"] == 1 and arb.counters["malformed"] == 2
    cfg2, arb2, srv2 = make(allow=("10.1.2.3",))
    try:
        c2 = GainClient("127.0.0.1", srv2.address[1])
        c2.set([500] * 3, [100] * 3)
        pump(srv2, arb2)
        assert arb2.counters["sender"] == 1 and arb2.source == "base"
        c2.close()
    finally:
        srv2.close()


def test_a_flood_cannot_starve_the_tick():
    cfg, arb, srv = make(slew_tau_s=0.0)
    srv.clock_ns = lambda: 0  # the count bound alone, on a clock that does not move (the time bound: below)
    client = GainClient("127.0.0.1", srv.address[1])
    try:
        for _ in range(cfg.max_packets_per_tick + 200):
            client.sock.sendto(b"x" * 20, client.addr)
        time.sleep(0.1)
        srv.poll(time.monotonic())
        assert srv.work["read"] == cfg.max_packets_per_tick  # bounded per tick
        assert srv.work["decoded"] == arb.counters["malformed"] == cfg.per_sender_per_tick  # one sender: its budget
        assert arb.counters["over_budget"] == cfg.max_packets_per_tick - cfg.per_sender_per_tick
        assert arb.counters["time_budget_spent"] == 0
    finally:
        client.close()
        srv.close()


def test_the_channels_work_per_tick_is_bounded_in_time_on_its_clock(channel):
    """Issue 24.9: 2048 reads took 7-20 ms, more than the 8 ms period. An injected clock that moves 50 us a read: the
    poll stops once its budget (half the 8 ms period: 4 ms) is spent, looked at every 16 reads; the rest waits for the
    next tick."""
    cfg, arb, srv, client = channel
    for _ in range(500):
        client.sock.sendto(b"x" * 20, client.addr)
    time.sleep(0.1)
    fake = {"t": 0}

    def clock():
        fake["t"] += 50_000 * 16  # looked at every 16 reads: 16 reads' worth of 50 us each
        return fake["t"]

    srv.clock_ns = clock
    srv.poll(time.monotonic())
    # the budget ends 4 ms after the poll's first clock read; each look at it is 0.8 ms on: over at the sixth (96 reads)
    assert srv.work["read"] == 96
    assert arb.counters["time_budget_spent"] == 1
    srv.clock_ns = lambda: 0  # a still clock: the budget never ends, however loaded the machine
    srv.poll(time.monotonic())
    assert srv.work["read"] == 500 - 96  # the next tick reads on
    assert arb.counters["time_budget_spent"] == 1


def test_a_sender_failing_its_hmac_again_and_again_is_ignored_for_a_while(tmp_path):
    cfg, arb, srv = _keyed(tmp_path, per_sender_per_tick=64)
    bad = GainClient("127.0.0.1", srv.address[1], key=b"wrong")
    bad.session = srv.session
    try:
        for _ in range(20):
            bad.send([800, 800, 300], [150] * 3)
        time.sleep(0.05)
        now = time.monotonic()
        srv.poll(now)
        assert arb.counters["auth"] == cfg.bad_before_ignore and arb.counters["ignored"] == 20 - cfg.bad_before_ignore
        bad.send([800, 800, 300], [150] * 3)
        time.sleep(0.02)
        srv.poll(now + cfg.ignore_s + 0.1)  # its time out is over: read and checked again
        assert arb.counters["auth"] == cfg.bad_before_ignore + 1
    finally:
        bad.close()
        srv.close()


FLOODER = """
import socket, sys, time
from gac_runtime.transport import gain_protocol as GP
port, rate, seconds = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
pkt = GP.encode_gain(1, [800] * 3, [150] * 3, key=b"not-the-key")
t0 = time.monotonic(); n = 0
while (t := time.monotonic() - t0) < seconds:
    while n < rate * t:
        s.sendto(pkt, ("127.0.0.1", port)); n += 1
    time.sleep(0.0005)
print(n)
"""


def test_under_a_50k_packet_flood_a_legitimate_client_gets_through(tmp_path):
    """50 000 wrong-HMAC packets/s from one process; a signed 50 Hz client still gets >= 90 % applied."""
    key_file = tmp_path / "key"
    key_file.write_bytes(b"s3cret-key")
    cfg, arb, srv = make(slew_tau_s=0.0, hmac_key_file=str(key_file))
    flood = subprocess.Popen([sys.executable, "-c", FLOODER, str(srv.address[1]), "50000", "3.0"], stdout=subprocess.PIPE, text=True)
    legit = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
    legit.session = srv.session  # as learned from its telemetry
    sent, work = 0, []
    try:
        time.sleep(0.3)  # the flood is on
        t_end = time.monotonic() + 2.0
        next_send = time.monotonic()
        while time.monotonic() < t_end:  # the loop: poll every 8 ms; the client sends every 20 ms
            now = time.monotonic()
            if now >= next_send:
                legit.set([800 + sent, 800, 300], [150] * 3)
                sent += 1
                next_send += 0.02
            srv.poll(now)
            work.append(dict(srv.work))
            arb.step(BASE, now)
            time.sleep(0.008)
        flooded = int(flood.communicate(timeout=10)[0])
    finally:
        legit.close()
        srv.close()
    assert flooded > 100_000  # the flood really ran (~50k/s for 3 s)
    assert arb.counters["auth"] > 0 and arb.counters["over_budget"] + arb.counters["ignored"] > 1000
    assert arb.counters["accepted"] >= 0.9 * sent, (arb.counters, sent)  # only the signed client's packets pass
    assert max(w["read"] for w in work) <= cfg.max_packets_per_tick  # the gain work per tick stays bounded
    assert max(w["decoded"] for w in work) <= 2 * cfg.per_sender_per_tick  # two senders, each at most its budget


def test_one_clients_sequence_numbers_do_not_lock_out_another(channel):
    cfg, arb, srv, client = channel
    other = GainClient("127.0.0.1", srv.address[1], seq_start=5)
    try:
        client.sock.sendto(GP.encode_gain(2**32 - 1, [800, 800, 300], [150] * 3), client.addr)  # the highest seq there is
        pump(srv, arb)
        seq = other.set([900, 900, 300], [150] * 3)
        other.subscribe(200)
        k, _ = pump(srv, arb, 0.1)
        assert np.allclose(k[:3], [900, 900, 300]) and arb.counters["replay"] == 0
        for _ in range(5):
            srv.publish(time.monotonic() + 1.0, lambda: GP.Telemetry(0, 0, 0.0, 0, "udp", arb.last_seq, GP.TelemetryFlags(0),
                                                                     (0,) * 6, (1,) * 3, (1,) * 3, (1,) * 6, (1,) * 3, (1,) * 3,
                                                                     (0,) * 6, {}))
        t = other.telemetry(0.5)
        assert t is not None and t.last_gain_seq == seq  # its telemetry confirms its own packet, not the other's
    finally:
        other.close()


def test_gac_gains_set_against_a_running_runtime(tmp_path):
    from conftest import start_hover_runtime

    # a task that cannot end early: on `default` the episode could succeed before the lease below expires
    run, gain_port, _ = start_hover_runtime(tmp_path)
    try:
        out = subprocess.run([sys.executable, "-m", "gac_runtime", "gains", "set", "--port", str(gain_port),
                              "--kp", "9000", "800", "300", "--kr", "150", "150", "150"], capture_output=True, text=True, timeout=30)
        assert out.returncode == 0, out.stderr
        assert "source udp" in out.stdout and "(clamped)" in out.stdout
        assert "requested kp [9000, 800, 300]" in out.stdout and "held until replaced" in out.stdout
        with GainClient("127.0.0.1", gain_port) as c:
            t = c.join(2.0)
            time.sleep(1.5)  # past gain_channel.timeout_s (1 s): a set is no lease
            t = c.telemetry(1.0)
            assert t.source == "udp" and not t.flags & GP.TelemetryFlags.LEASE and t.kp[1] == pytest.approx(800, rel=0.01)
        out = subprocess.run([sys.executable, "-m", "gac_runtime", "gains", "release", "--port", str(gain_port)],
                             capture_output=True, text=True, timeout=30)
        assert out.returncode == 0 and "source base" in out.stdout, out.stdout + out.stderr
        out = subprocess.run([sys.executable, "-m", "gac_runtime", "gains", "set", "--port", str(gain_port), "--lease",
                              "--kp", "900", "900", "300", "--kr", "150", "150", "150"], capture_output=True, text=True, timeout=30)
        assert out.returncode == 0 and "on a lease" in out.stdout, out.stdout + out.stderr
        with GainClient("127.0.0.1", gain_port) as c:
            c.join(2.0)
            time.sleep(1.5)
            t = c.telemetry(1.0)
            assert t.source == "safe" and t.flags & GP.TelemetryFlags.TIMED_OUT
    finally:
        run.terminate()
        run.wait(timeout=60)
    # nobody listening: a clear error, not a hang or a traceback
    out = subprocess.run([sys.executable, "-m", "gac_runtime", "gains", "set", "--port", str(free_udp_port()), "--kp", "1", "1", "1",
                          "--kr", "1", "1", "1", "--timeout", "0.5"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 3 and "no telemetry confirming" in out.stderr and "Traceback" not in out.stderr


def test_a_signed_packet_captured_from_one_run_is_refused_by_the_next(tmp_path):
    """With a key, GAIN carries the runtime's session inside its MAC: replaying it to a restarted runtime fails."""
    key_file = tmp_path / "key"
    key_file.write_bytes(b"s3cret-key")
    cfg, arb, srv = make(slew_tau_s=0.0, hmac_key_file=str(key_file))
    client = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
    try:
        client.subscribe(200)
        pump(srv, arb)
        srv.publish(time.monotonic(), lambda: GP.Telemetry(0, 0, 0.0, 0, "base", 0, GP.TelemetryFlags(0), (0,) * 6, (1,) * 3,
                                                           (1,) * 3, (1,) * 6, (1,) * 3, (1,) * 3, (0,) * 6, {}, srv.session))
        assert client.telemetry(1.0) is not None and client.session == srv.session  # learned from the telemetry
        captured = GP.encode_gain(client._next(), [800, 800, 300], [150] * 3, key=b"s3cret-key", session=client.session)
        client.sock.sendto(captured, client.addr)
        k, _ = pump(srv, arb)
        assert np.allclose(k[:3], [800, 800, 300]) and arb.counters["accepted"] == 1
    finally:
        srv.close()
    cfg2, arb2, srv2 = make(slew_tau_s=0.0, hmac_key_file=str(key_file))  # the runtime restarted: its seq state is new
    try:
        client.sock.sendto(captured, srv2.address)
        k, _ = pump(srv2, arb2)
        assert arb2.counters["stale_session"] == 1 and arb2.counters["accepted"] == 0
        assert np.allclose(k, BASE)
    finally:
        client.close()
        srv2.close()


def _keyed(tmp_path, **kw):
    key_file = tmp_path / "key"
    key_file.write_bytes(b"s3cret-key\n")
    return make(slew_tau_s=0.0, hmac_key_file=str(key_file), **kw)


class serving:
    """The runtime's side in a thread: poll, step and publish telemetry every 2 ms (with every counter, the session)."""

    def __init__(self, srv, arb):
        import threading

        self.srv, self.arb, self.stop = srv, arb, threading.Event()
        self.th = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        srv, arb = self.srv, self.arb
        while not self.stop.is_set():
            srv.poll(time.monotonic())
            k, d = arb.step(BASE, time.monotonic())
            srv.publish(time.monotonic(), lambda: GP.Telemetry(0, 0, 0.0, 0, arb.source, 0, GP.TelemetryFlags(0), (0,) * 6,
                                                               tuple(k[:3]), tuple(k[3:]), tuple(d), (1,) * 3, (1,) * 3, (0,) * 6,
                                                               dict(arb.counters), srv.session))
            time.sleep(0.002)

    def __enter__(self):
        self.th.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.th.join(2)


def _spoof(data, srv, n):
    """``data`` sent from n fresh sockets (other ports of this host): a captured packet replayed."""
    import socket

    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.sendto(data, ("127.0.0.1", srv.address[1]))
        s.close()


def test_a_signed_gain_replayed_from_other_ports_is_refused(tmp_path):
    """Issue 24.3: sequence numbers were kept per (ip, port): a captured persistent set replayed from a second and a
    third port reverted the gains each time. The window is now the signed sender's (v3) or the key's (v1, v2)."""
    cfg, arb, srv = _keyed(tmp_path)
    c = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
    try:
        c.session = srv.session
        c.sock.sendto(GP.encode_gain(c._next(), [900, 900, 900], [300] * 3, GP.GainFlags.PERSIST, key=b"s3cret-key",
                                     session=srv.session, sender=c.sender), c.addr)
        captured = GP.encode_gain(c._next(), [200, 200, 200], [100] * 3, GP.GainFlags.PERSIST, key=b"s3cret-key",
                                  session=srv.session, sender=c.sender)
        c.sock.sendto(captured, c.addr)
        pump(srv, arb)
        c.set([700, 700, 700], [250] * 3, persist=True)  # the operator's newer set
        k, _ = pump(srv, arb)
        assert np.allclose(k[:3], 700)
        _spoof(captured, srv, 2)
        legacy = GP.encode_gain(c._next(), [200, 200, 200], [100] * 3, GP.GainFlags.PERSIST, key=b"s3cret-key",
                                session=srv.session, version=2)
        c.sock.sendto(legacy, c.addr)
        pump(srv, arb)
        _spoof(legacy, srv, 2)  # a v2 packet's window is the key's: replayed from elsewhere, refused too
        mark = GP.encode_gain(c._next(), [1, 1, 1], [1, 1, 1], GP.GainFlags.KEEP | GP.GainFlags.MARK_SUCCESS, key=b"s3cret-key",
                              session=srv.session, sender=c.sender)
        c.sock.sendto(mark, c.addr)
        srv.poll(time.monotonic())
        time.sleep(0.02)
        srv.poll(time.monotonic())
        _spoof(mark, srv, 3)
        marks = []
        for _ in range(10):
            time.sleep(0.005)
            srv.poll(time.monotonic())
            marks += srv.controls
        k, _ = pump(srv, arb)
        assert np.allclose(k[:3], 200)  # the legacy packet itself (a newer seq) was taken once ...
        assert arb.counters["replay"] == 2 + 2 + 3 and not marks  # ... every copy from another port refused
    finally:
        c.close()
        srv.close()


def test_a_subscribe_replayed_from_eight_ports_takes_no_slot_and_the_operator_still_joins(tmp_path):
    cfg, arb, srv = _keyed(tmp_path)
    victim = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
    operator = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
    try:
        captured = GP.encode_subscribe(victim._next(), 50.0, key=b"s3cret-key", sender=victim.sender)
        victim.sock.sendto(captured, victim.addr)
        pump(srv, arb, 0.02)
        _spoof(captured, srv, 8)
        pump(srv, arb, 0.05)
        assert len(srv.subscribers) == 1 and arb.counters["replay"] == 8
        with serving(srv, arb):
            seq = operator.set([800, 800, 300], [150] * 3, persist=True)  # joins first (keyed): a slot is free
            assert operator.wait_applied(seq, 2.0) is not None
        assert arb.source == "udp" and arb.last_seq == seq and len(srv.subscribers) == 2
    finally:
        victim.close()
        operator.close()
        srv.close()


def test_a_lost_subscribe_is_sent_again_and_a_keyed_client_without_a_session_says_so(tmp_path):
    """Issue 24.9: a lost SUBSCRIBE left a GainClient on session 0, every GAIN refused, nothing said."""
    from gac_runtime.common.errors import GacError

    cfg, arb, srv = _keyed(tmp_path)
    c = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
    lost = {"n": 0}
    orig = c.sock.sendto

    class Sock:  # the first SUBSCRIBE is lost on the way
        def __getattr__(self, name):
            return getattr(c._real, name)

        def sendto(self, data, addr):
            if GP.decode(data).__class__ is GP.Subscribe and lost["n"] == 0:
                lost["n"] += 1
                return len(data)
            return orig(data, addr)

    c._real, c.sock = c.sock, Sock()
    try:
        with serving(srv, arb):
            seq = c.set([800, 800, 300], [150] * 3)
            assert lost["n"] == 1 and c.session == srv.session
            assert c.wait_applied(seq, 2.0) is not None and arb.counters["stale_session"] == 0
    finally:
        c.sock = c._real
        c.close()
        srv.close()
    silent = GainClient("127.0.0.1", free_udp_port(), key=b"s3cret-key")
    silent.join_timeout_s = 0.3
    with pytest.raises(GacError, match="no telemetry from the runtime's gain channel"):
        silent.set([800, 800, 300], [150] * 3)
    silent.close()


def test_telemetry_and_the_summary_carry_every_counter_of_the_channel(tmp_path):
    """Issue 24.15: stale_session, subscribers_full and over_budget were in neither."""
    cfg, arb, srv = _keyed(tmp_path, max_subscribers=1, per_sender_per_tick=1)
    c = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
    other = GainClient("127.0.0.1", srv.address[1], key=b"s3cret-key")
    try:
        c.join(0.05)
        pump(srv, arb, 0.02)
        other.subscribe(50)  # no slot left
        c.session = 12345  # a wrong session
        c.send([800, 800, 300], [150] * 3)
        c.send([800, 800, 300], [150] * 3)  # over the per-sender budget of the tick it lands in (1)
        c.session = srv.session
        k, d = pump(srv, arb, 0.05)
        t = telemetry_of(srv, arb, k, d, c)
        assert t.counters["subscribers_full"] == 1 and t.counters["stale_session"] >= 1
        assert {"stale_session", "subscribers_full", "over_budget"} <= set(t.counters)
    finally:
        c.close()
        other.close()
        srv.close()
