"""A UDP relay with seeded loss and delay, between two real processes on loopback.

``FaultRelay(daemon_port)`` listens on its own ``port``: the sim sends there, the relay
forwards to the daemon from a socket of its own for each of the sim's addresses (as a NAT
does: the sim's vehicle and camera send from two sockets, and the daemon answers only the
vehicle's), and sends what the daemon answers on it back to that address. Each datagram,
either way, is dropped with probability ``drop`` or held for a delay uniform on
``[0, jitter_s)`` of wall time, which also reorders them. It runs in a thread of the test
process; counters say what it did.
"""

from __future__ import annotations

import heapq
import itertools
import random
import select
import socket
import threading
import time
from dataclasses import dataclass


@dataclass
class RelayCounters:
    relayed: int = 0
    dropped: int = 0


class FaultRelay:
    def __init__(self, daemon_port: int, drop: float, jitter_s: float, seed: int = 0):
        self.daemon_addr = ("127.0.0.1", daemon_port)
        self.drop, self.jitter_s = drop, jitter_s
        self.rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self._toward_daemon: dict = {}          # sim address -> the relay's socket for it
        self._from_daemon: dict = {}            # that socket -> the sim address
        self.counters = RelayCounters()
        self._queue: list = []                   # (due wall s, order, datagram, address)
        self._order = itertools.count()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> FaultRelay:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for sock in (self.sock, *self._from_daemon):
            sock.close()

    def _socket_for(self, sim_addr) -> socket.socket:
        sock = self._toward_daemon.get(sim_addr)
        if sock is None:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(("127.0.0.1", 0))
            self._toward_daemon[sim_addr], self._from_daemon[sock] = sock, sim_addr
        return sock

    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            while self._queue and self._queue[0][0] <= now:
                _, _, data, sock, addr = heapq.heappop(self._queue)
                try:
                    sock.sendto(data, addr)
                except OSError:
                    pass                              # the peer is gone: as on a radio
            wait = min(0.002, max(self._queue[0][0] - now, 0.0)) if self._queue else 0.002
            ready, _, _ = select.select([self.sock, *self._from_daemon], [], [], wait)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self.sock:                 # from the sim: on to the daemon
                    out, dest = self._socket_for(addr), self.daemon_addr
                elif addr == self.daemon_addr:        # the daemon's answer: back to the sim
                    out, dest = self.sock, self._from_daemon[sock]
                else:
                    continue
                if self.rng.random() < self.drop:
                    self.counters.dropped += 1
                    continue
                self.counters.relayed += 1
                heapq.heappush(self._queue, (time.monotonic() + self.rng.random() * self.jitter_s,
                                             next(self._order), data, out, dest))
