"""An in-process MAVLink network with seeded faults: ``LoopbackLink``, a ``Link`` on wires.

A ``LoopbackLink`` is a ``bridge.link.Link`` whose transport is a ``Wire`` instead of a socket:
what it sends is packed, signed and logged as on UDP, and what it receives goes through the
same reader (one datagram at a time, the same counters: a corrupted frame is ``bad_data``, a
cut one ``truncated``, another system's ``foreign_system``). ``LoopbackNet.join(a, b)`` puts
every frame ``a`` sends on the wire into ``b`` and back, as a UDP pair (a link joined to several
sends to each, as a listening UDP link sends to every peer it heard).

Each link's incoming ``Wire`` applies its ``Faults`` to every frame put on it, with its own
``numpy.random.Generator`` (from the net's seed and the link's number, so the same seed and the
same traffic give the same faults): drop, corrupt one byte, duplicate, hold back behind the
next frame (reorder), and delay by ``delay_s`` plus up to ``jitter_s``, in the seconds of the
net's ``clock`` (in a daemon test, vehicle seconds: the wall clock times the speedup, which is
vehicle time while the vehicle keeps its pace and runs on while it is paused or not yet
started, as a network does). The model is pycyphal's ``LoopbackTransport`` with fault
injection.

Nothing runs by itself: a link's ``recv(deadline)`` returns what has arrived (due) by now, and
where a socket would block it calls the net's ``on_wait(timeout_s)``, which has to run the peers
or move the clock on (in-process tests: ``tests/loopback_sitl.py``); without one it raises
``LoopbackBlocked``. Always called from one thread.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from bridge.link import ChannelPort, Link

N_DRAWS = 7      # uniforms drawn per frame put, used or not: the stream never shifts


class LoopbackBlocked(RuntimeError):
    """A loopback link was asked to wait and nothing can run meanwhile."""


@dataclass(frozen=True)
class Faults:
    """What happens to each frame on a wire, drawn independently per frame: the first four are
    probabilities, the last two seconds of the net's clock."""

    drop: float = 0.0
    corrupt: float = 0.0        # one byte XORed with a nonzero value
    duplicate: float = 0.0      # delivered twice
    reorder: float = 0.0        # held back and delivered right after the next frame put
    delay_s: float = 0.0
    jitter_s: float = 0.0       # uniform on [0, jitter_s), added to the delay

    def __post_init__(self):
        for name in ("drop", "corrupt", "duplicate", "reorder"):
            p = getattr(self, name)
            if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
                raise ValueError(f"faults.{name}: must be a probability in [0, 1], got {p!r}")
        for name in ("delay_s", "jitter_s"):
            s = getattr(self, name)
            if not (isinstance(s, (int, float)) and math.isfinite(s) and s >= 0.0):
                raise ValueError(f"faults.{name}: must be >= 0 s, got {s!r}")


@dataclass
class WireCounters:
    put: int = 0                 # frames put on the wire
    delivered: int = 0           # taken off it (duplicates counted twice)
    dropped: int = 0
    corrupted: int = 0           # delivered with a byte changed (a duplicated one twice)
    duplicated: int = 0
    reordered: int = 0

    def snapshot(self) -> dict:
        return asdict(self)


class Wire:
    """One direction into one link: frames in (``put``), faults applied, out when due (``take``).

    Frames leave in order of their due time (``clock()`` at ``put`` plus the delay), frames due
    at the same time in the order they were put; a reordered frame is put right after the next.
    """

    def __init__(self, clock: Callable[[], float], faults: Faults | None = None,
                 rng: np.random.Generator | None = None):
        self.clock = clock
        self.faults = faults or Faults()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.counters = WireCounters()
        self._queue: list = []              # heap of (due_s, order, frame, corrupted)
        self._order = itertools.count()
        self._held: tuple[float, list[bytes], bool] | None = None

    def put(self, frame: bytes) -> None:
        f, c = self.faults, self.counters
        u = self.rng.random(N_DRAWS)        # drop, corrupt, duplicate, reorder, jitter, at, by
        c.put += 1
        if u[0] < f.drop:
            c.dropped += 1
            return
        corrupted = u[1] < f.corrupt and bool(frame)
        if corrupted:
            b = bytearray(frame)
            b[int(u[5] * len(b))] ^= 1 + int(u[6] * 255)         # a nonzero XOR: always changed
            frame = bytes(b)
        copies = [frame, frame] if u[2] < f.duplicate else [frame]
        c.duplicated += len(copies) - 1
        due = self.clock() + f.delay_s + f.jitter_s * u[4]
        if u[3] < f.reorder and self._held is None:
            self._held = (due, copies, corrupted)
            c.reordered += 1
            return
        self._enqueue(due, copies, corrupted)
        if self._held is not None:
            held_due, held, held_corrupted = self._held
            self._held = None
            self._enqueue(max(due, held_due), held, held_corrupted)

    def _enqueue(self, due: float, frames: list[bytes], corrupted: bool) -> None:
        for fr in frames:
            heapq.heappush(self._queue, (due, next(self._order), fr, corrupted))

    def take(self) -> bytes | None:
        """The next frame due by ``clock()``, or None."""
        if self._queue and self._queue[0][0] <= self.clock():
            _, _, frame, corrupted = heapq.heappop(self._queue)
            self.counters.delivered += 1
            self.counters.corrupted += corrupted
            return frame
        return None

    def ready(self) -> bool:
        return bool(self._queue) and self._queue[0][0] <= self.clock()

    @property
    def in_flight(self) -> int:
        """Frames put and not yet taken (a held-back one included)."""
        return len(self._queue) + (len(self._held[1]) if self._held is not None else 0)


class LoopbackLink(Link):
    """A ``Link`` whose frames travel on wires of a ``LoopbackNet`` (made by ``net.link``)."""

    def __init__(self, net: LoopbackNet, inbox: Wire, name: str, **link_kw):
        self.net, self.inbox, self.peers = net, inbox, []
        super().__init__(f"loopback:{name}", **link_kw)

    def _open(self, url: str, source_system: int, source_component: int) -> ChannelPort:
        return ChannelPort(self.inbox.take, self._put, self.net.wait, source_system,
                           source_component)

    def _put(self, frame: bytes) -> None:
        for peer in self.peers:
            peer.inbox.put(frame)

    @property
    def waiting(self) -> bool:
        """Something to read now: a frame due on the wire, or one parsed and not yet returned."""
        return bool(self._pending) or self.inbox.ready()

    def close(self) -> None:
        super().close()
        self.net.leave(self)


class LoopbackNet:
    """Links joined by fault-injecting wires, on one clock for the delays.

    ``clock``: the seconds delays are counted in. ``seed``: the faults' seed (link ``i``'s wire
    draws from ``default_rng([seed, i])``). ``on_wait(timeout_s)``: called when a link's
    ``recv`` would block; it must run whatever else there is or move the clocks.
    """

    def __init__(self, clock: Callable[[], float], *, seed: int = 0,
                 on_wait: Callable[[float], None] | None = None):
        self.clock = clock
        self.seed = seed
        self.on_wait = on_wait
        self.links: list[LoopbackLink] = []
        self._n = 0

    def link(self, *, faults: Faults | None = None, name: str | None = None,
             **link_kw) -> LoopbackLink:
        """A new link; ``faults`` apply to what it receives; the rest is ``Link``'s keywords
        (``source_system``, ``source_component``, ``target_system``, ``signing``, ``tlog``,
        ``clock`` for its deadlines, ...)."""
        i = self._n
        self._n += 1
        wire = Wire(self.clock, faults, np.random.default_rng([self.seed, i]))
        link = LoopbackLink(self, wire, name or str(i), **link_kw)
        self.links.append(link)
        return link

    def join(self, a: LoopbackLink, b: LoopbackLink) -> None:
        """What ``a`` sends reaches ``b`` and back."""
        if b not in a.peers:
            a.peers.append(b)
        if a not in b.peers:
            b.peers.append(a)

    def leave(self, link: LoopbackLink) -> None:
        """A closed link: nothing reaches it any more (frames on its way are lost)."""
        for other in self.links:
            if link in other.peers:
                other.peers.remove(link)
        if link in self.links:
            self.links.remove(link)

    def wait(self, timeout_s: float) -> None:
        if self.on_wait is None:
            raise LoopbackBlocked(
                f"a loopback link would wait {timeout_s:.3g} s for its peer, and nothing else "
                f"runs in this process: poll with a deadline that has come, or give the net "
                f"an on_wait that runs the peer")
        self.on_wait(timeout_s)
