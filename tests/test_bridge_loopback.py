"""bridge.loopback: each fault at its seeded rate, the same seed the same run, delays on the
net's clock, and Links on wires read as on UDP (no sockets)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge import codec
from bridge.loopback import Faults, LoopbackBlocked, LoopbackNet, Wire
from bridge.signing import Signing, key_from_passphrase

pytestmark = pytest.mark.unit

N = 20_000


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _frames(n: int) -> list[bytes]:
    return [i.to_bytes(4, "big") + b"payload" for i in range(n)]


def _run(faults: Faults, seed: int, n: int = N) -> tuple[Wire, list[bytes]]:
    clock = Clock()
    wire = Wire(clock, faults, np.random.default_rng(seed))
    out = []
    for f in _frames(n):
        wire.put(f)
        while (got := wire.take()) is not None:
            out.append(got)
    return wire, out


def _within_binomial(k: int, n: int, p: float) -> bool:
    """k of n at rate p, within 5 standard deviations (a miss once in ~3.5 million runs)."""
    return abs(k - n * p) <= 5.0 * math.sqrt(n * p * (1.0 - p))


@pytest.mark.parametrize("name,p", [("drop", 0.1), ("corrupt", 0.05), ("duplicate", 0.2),
                                    ("reorder", 0.03)])
def test_each_fault_happens_at_its_seeded_rate(name, p):
    wire, out = _run(Faults(**{name: p}), seed=7)
    c = wire.counters
    count = {"drop": c.dropped, "corrupt": c.corrupted, "duplicate": c.duplicated,
             "reorder": c.reordered}[name]
    assert c.put == N
    if name == "reorder":             # a frame already held back is never held again
        n_eligible = N - c.reordered
        assert _within_binomial(count, n_eligible, p), (count, n_eligible)
    else:
        assert _within_binomial(count, N, p), count
    others = {"dropped", "corrupted", "duplicated", "reordered"} - {
        {"drop": "dropped", "corrupt": "corrupted", "duplicate": "duplicated",
         "reorder": "reordered"}[name]}
    assert all(getattr(c, k) == 0 for k in others)
    sent = _frames(N)
    if name == "drop":
        assert len(out) == N - c.dropped and set(out) <= set(sent)
        assert out == sorted(out)                              # the rest in order
    elif name == "corrupt":
        changed = [(a, b) for a, b in zip(sent, out, strict=True) if a != b]
        assert len(changed) == c.corrupted
        assert all(sum(x != y for x, y in zip(a, b, strict=True)) == 1 for a, b in changed)
    elif name == "duplicate":
        assert len(out) == N + c.duplicated and sorted(set(out)) == sent
        twice = [a for a, b in zip(out, out[1:], strict=False) if a == b]
        assert len(twice) == c.duplicated                      # the copy right behind
    else:
        assert sorted(out) == sent and out != sent
        swapped = sum(1 for a, b in zip(out, out[1:], strict=False) if a > b)
        assert swapped == c.reordered                          # each held behind one frame
    assert c.delivered == len(out) and wire.in_flight == 0


def test_the_same_seed_gives_the_same_sequence_and_another_seed_another():
    faults = Faults(drop=0.1, corrupt=0.05, duplicate=0.1, reorder=0.1, jitter_s=0.0)
    _, a = _run(faults, seed=3, n=2000)
    _, b = _run(faults, seed=3, n=2000)
    _, c = _run(faults, seed=4, n=2000)
    assert a == b and a != c


def test_reorder_puts_a_frame_right_after_the_next_one():
    _, out = _run(Faults(reorder=1.0), seed=0, n=6)
    f = _frames(6)
    assert out == [f[1], f[0], f[3], f[2], f[5], f[4]]


def test_delay_and_jitter_are_seconds_of_the_clock():
    clock = Clock()
    wire = Wire(clock, Faults(delay_s=0.5, jitter_s=0.2), np.random.default_rng(1))
    due = {}
    for k in range(200):
        clock.t = 0.01 * k
        wire.put(bytes([k]))
    clock.t = 0.0
    while clock.t < 3.0:
        while (got := wire.take()) is not None:
            due[got[0]] = clock.t
        clock.t = round(clock.t + 0.001, 3)
    assert len(due) == 200
    late = np.array([due[k] - 0.01 * k for k in range(200)])
    assert late.min() >= 0.5 - 1e-9 and late.max() < 0.7 + 1e-3
    assert late.std() > 0.04                                   # uniform on 0.2 s: sd 0.058
    order = sorted(due, key=lambda k: (due[k], k))
    assert order != list(range(200))                           # jitter reorders too


def test_faults_are_checked():
    for bad in ({"drop": 1.5}, {"corrupt": -0.1}, {"delay_s": -1.0},
                {"jitter_s": float("nan")}, {"reorder": "often"}):
        with pytest.raises(ValueError, match=f"faults.{next(iter(bad))}"):
            Faults(**bad)


# ---- links on the net -------------------------------------------------------------------------
def _pair(faults_to_b=None, seed=0, on_wait=None, **b_kw):
    clock = Clock()
    net = LoopbackNet(clock, seed=seed, on_wait=on_wait)
    a = net.link(source_system=1, source_component=1, clock=clock)
    b = net.link(faults=faults_to_b, source_system=1, source_component=191, target_system=1,
                 clock=clock, **b_kw)
    net.join(a, b)
    return net, a, b, clock


def _drain(link, clock):
    got = []
    while (msg := link.recv(clock())) is not None or link.waiting:
        if msg is not None:
            got.append(msg)
    return got


def test_links_exchange_mavlink2_messages_both_ways():
    _, a, b, clock = _pair()
    for i in range(5):
        a.send(codec.encode_attitude(0.1 * i, 0.2, 0.0, 0.0))
    b.send(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                  codec.MAV_AUTOPILOT_INVALID, 0, 0))
    got = _drain(b, clock)
    assert [codec.decode(m).time_boot_s for m in got] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert all(m.get_srcComponent() == 1 and m.get_seq() == i for i, m in enumerate(got))
    (hb,) = _drain(a, clock)
    assert hb.get_type() == "HEARTBEAT" and hb.get_srcComponent() == 191
    assert b.counters.accepted == 5 and a.counters.sent == 5 and b.counters.sent == 1


def test_corrupted_frames_are_the_receiving_links_bad_data():
    _, a, b, clock = _pair(Faults(corrupt=0.3), seed=5)
    for i in range(400):
        a.send(codec.encode_attitude(0.02 * i, 0.2, 0.0, 0.0))
    got = _drain(b, clock)
    c, w = b.counters, b.inbox.counters
    assert w.corrupted > 80 and w.delivered == 400
    # each corrupted frame is refused by the reader, whatever byte was hit ...
    assert c.bad_data + c.truncated + c.unknown_id + c.foreign_system + c.not_for_us \
        == w.corrupted == 400 - len(got)
    assert c.bad_data > 0.5 * w.corrupted and "CRC" in c.last_bad_reason
    # ... and the good ones come through, in order
    stamps = [codec.decode(m).time_boot_s for m in got]
    assert stamps == sorted(stamps)


def test_delays_follow_the_nets_clock_and_a_closed_link_hears_nothing():
    net, a, b, clock = _pair(Faults(delay_s=1.0))
    a.send(codec.encode_attitude(0.0, 0.0, 0.0, 0.0))
    clock.t = 0.999
    assert b.recv(clock()) is None and not b.waiting
    clock.t = 1.0
    assert b.waiting and b.recv(clock()).get_type() == "ATTITUDE"
    b.close()
    a.send(codec.encode_attitude(1.0, 0.0, 0.0, 0.0))
    assert b.inbox.in_flight == 0 and a.peers == []


def test_a_wait_without_a_peer_to_run_is_refused_and_with_one_it_runs():
    _, a, b, clock = _pair()
    with pytest.raises(LoopbackBlocked, match="poll with a deadline that has come"):
        b.recv(clock() + 0.1)
    waits = []

    def peer_runs(timeout_s):              # the peer sends 40 ms into the wait
        waits.append(timeout_s)
        clock.t += min(0.04, timeout_s)
        if len(waits) == 2:
            a.send(codec.encode_attitude(clock(), 0.0, 0.0, 0.0))

    _, a, b, clock = _pair(on_wait=peer_runs)
    msg = b.recv(clock() + 0.1)
    assert waits == pytest.approx([0.1, 0.06]) and msg.get_type() == "ATTITUDE"
    assert clock() == pytest.approx(0.08)
    assert b.recv(clock() + 0.05) is None and clock() == pytest.approx(0.13)


def test_signing_works_on_the_wire():
    key = key_from_passphrase("loopback")
    clock = Clock()
    net = LoopbackNet(clock)
    signed = net.link(source_system=1, source_component=1, clock=clock, signing=Signing(key))
    plain = net.link(source_system=1, source_component=1, clock=clock)
    keyed = net.link(source_system=1, source_component=191, target_system=1, clock=clock,
                     signing=Signing(key))
    net.join(signed, keyed)
    net.join(plain, keyed)
    for _ in range(3):
        signed.send(codec.encode_attitude(0.0, 0.0, 0.0, 0.0))
        plain.send(codec.encode_attitude(0.0, 0.0, 0.0, 0.0))
    got = _drain(keyed, clock)
    assert len(got) == 3 and keyed.counters.bad_signature == 3
    sc = keyed.signing_counters()
    assert sc.good_signatures == 3 and sc.rejected_unsigned == 3
