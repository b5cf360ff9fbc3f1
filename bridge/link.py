"""``Link``: one MAVLink 2 connection with deadlines, counters and the fovtrack dialect.

The one module that imports ``pymavlink.mavutil``. How the dialect gets in: pymavlink keeps
"the" dialect as module state (``mavutil.mavlink``, chosen by ``set_dialect`` from
``MAVLINK20``/``MAVLINK_DIALECT`` and, for a name it does not ship, generated into
site-packages). ``Link`` leaves that state alone: it opens the connection with
``mavutil.mavlink_connection(url, dialect=None, ...)``, then replaces the connection's parser
and packer ``conn.mav`` with ``bridge.dialect.fovtrack.MAVLink`` (a v2.0 module, so every frame
sent is MAVLink 2 whatever the environment says), pins ``WIRE_PROTOCOL_VERSION = "2.0"`` and
clears ``first_byte``, without which mavutil's ``auto_mavlink_version`` would swap in its own
module-level dialect on the first v2 byte received. Two links in one process never share
parser state, and nothing depends on import order. (The parser is a subclass of the dialect's
``MAVLink`` that fixes one signing flaw: see ``_MAVLink``.)

``recv(deadline_s)`` is the one reader loop: it returns the next message that passes the
filters, or None at the deadline (``time.monotonic()`` seconds, or the injected ``clock``),
and never blocks past it. Filtered out and counted (``LinkCounters``), never raised:
BAD_DATA (garbage, bad CRC, bad length), frames refused by signing, ids outside the dialect,
messages from a system other than ``target_system`` (when set) and messages addressed to
another system. UDP datagrams are parsed one at a time (``udp_framing="datagram"``): a
truncated frame is dropped at the end of its datagram instead of swallowing the next
datagram's frame, and bytes from two senders are never spliced. A UDP source that splits
frames across datagrams (a raw serial-to-UDP bridge) needs ``udp_framing="stream"``.

``udp:HOST:PORT`` / ``udpin:`` listen, and answer only addresses they chose (``reply_to``);
``udpout:`` sends; ``tcp:``/``tcpin:`` and serial devices work as in mavutil. In-process links
with no socket (``bridge.loopback``) run on a ``ChannelPort``, read as UDP is.

Who a listening UDP link answers: pymavlink's ``mavudp`` sends every frame to every address
that ever sent it a datagram (its ``clients``, kept for ever: 4,000 after a port scan), which
makes the stream an amplifier and a capture point for anyone who can reach the port. Here the
link reads the datagrams itself and ``clients`` holds only what ``reply_to`` chose:

- ``"senders"`` (the default): each address that sent a frame the link accepted (signed, with
  signing on), at most ``MAX_PEERS``, the one heard least recently making room. Junk, frames
  refused by signing and other systems' frames make no one a peer; a peer that talks (an
  accepted frame within ``PEER_SILENT_S``) is never pushed out by newcomers.
- ``"vehicle"`` (the daemon): one address, the vehicle's: where the first accepted autopilot
  HEARTBEAT (``Heartbeat.is_vehicle``; signed, with signing on) came from. Another address
  takes over only after the chosen one has sent nothing accepted for ``PEER_SILENT_S`` of the
  link's clock (a vehicle rebooted on a new port), so a forged heartbeat cannot steal a
  vehicle that is talking.
"""

from __future__ import annotations

import socket
import struct
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import BinaryIO

from pymavlink import mavutil

from bridge.dialect import fovtrack
from bridge.signing import Signing, SigningCounters
from bridge.telemetry import decode_heartbeat

SIGNATURE_REFUSED = "Invalid signature"   # pymavlink's BAD_DATA reason when signing refuses
REPLY_TO = ("senders", "vehicle")
MAX_PEERS = 8                    # addresses a listening link answers with reply_to="senders"
# taken from any system when addressed to ours: a ground station's commands, which the vehicle
# routes to us with the station's system id
COMMANDS = ("COMMAND_LONG", "COMMAND_INT")
PEER_SILENT_S = 5.0              # ... the vehicle's address is held while it talks this often


class _MAVLink(fovtrack.MAVLink):
    """The dialect's parser with one fix to pymavlink's signature check.

    pymavlink (2.4.50) stores a frame's timestamp as its stream's newest *before* checking
    the signature, so one forged frame with a future timestamp on a legitimate stream's
    (link id, system, component) makes every genuine frame after it "old" and refused: a
    denial of service by anyone who can reach the port, without the key. Here a frame that
    fails the check leaves the stream's timestamp as it was.
    """

    def check_signature(self, msgbuf, srcSystem, srcComponent):
        stream = (msgbuf[-13], srcSystem, srcComponent)
        before = self.signing.stream_timestamps.get(stream)
        ok = super().check_signature(msgbuf, srcSystem, srcComponent)
        if not ok:
            if before is None:
                self.signing.stream_timestamps.pop(stream, None)
            else:
                self.signing.stream_timestamps[stream] = before
        return ok


class LinkError(OSError):
    """A connection that cannot be opened."""


@dataclass
class LinkCounters:
    frames: int = 0            # everything the parser returned, good or bad
    accepted: int = 0          # returned by recv()
    bad_data: int = 0          # BAD_DATA other than signing: garbage, bad CRC, bad length
    truncated: int = 0         # UDP datagrams that ended inside a frame
    bad_signature: int = 0     # refused by signing: unsigned, wrongly signed or replayed
    unknown_id: int = 0        # message ids outside the dialect
    foreign_system: int = 0    # from a system id other than target_system
    not_for_us: int = 0        # addressed (target_system) to another system
    sent: int = 0
    send_errors: int = 0
    io_errors: int = 0
    last_bad_reason: str = ""

    def snapshot(self) -> dict:
        return asdict(self)


def _recv_from(sock) -> tuple[bytes, tuple | None]:
    """One datagram and its sender, or (b"", None) when none is waiting (mavudp's reading)."""
    try:
        return sock.recvfrom(mavutil.UDP_MAX_PACKET_LEN)
    except (BlockingIOError, ConnectionRefusedError):
        return b"", None


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that was free a moment ago (pymavlink cannot listen on port 0 and report it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def read_tlog(path: str | Path, types: Iterable[str]) -> Iterator[tuple[float, object]]:
    """(unix_s, message) of each record of a .tlog (as ``Link`` and pymavlink write them) of
    one of ``types``, in the file's order: pymavlink's reader
    (``mavutil.mavlink_connection`` on the file) with the dialect's parser put in its place as
    ``Link`` puts it. ``LinkError`` for a path that is not a file."""
    if not Path(path).is_file():
        raise LinkError(f"{path}: not a file")
    try:
        log = mavutil.mavlink_connection(str(path), dialect=None)
    except Exception as e:  # mavutil raises whatever its reader raises
        raise LinkError(f"{path}: cannot read as a MAVLink log: {e}") from e
    log.mav = fovtrack.MAVLink(log)
    log.mav.robust_parsing = True         # bad bytes are skipped as BAD_DATA
    wanted = set(types)
    try:
        while (msg := log.recv_match(type=wanted)) is not None:
            yield msg._timestamp, msg
    finally:
        log.close()


class ChannelPort(mavutil.mavfile):
    """A pymavlink port over in-process byte channels (``bridge.loopback``), read as UDP is.

    ``take()`` gives the next datagram's bytes or None, ``put(bytes)`` takes one frame sent,
    and ``wait(timeout_s)`` is called where a socket would block (nothing in this process can
    arrive meanwhile unless the caller runs the peer or moves the clock).
    """

    def __init__(self, take: Callable[[], bytes | None], put: Callable[[bytes], None],
                 wait: Callable[[float], None], source_system: int, source_component: int):
        super().__init__(None, "loopback", source_system=source_system,
                         source_component=source_component, input=False)
        self._take, self._put, self._wait = take, put, wait

    def recv(self, n=None) -> bytes:
        return self._take() or b""

    def write(self, buf) -> int:
        self._put(bytes(buf))
        return len(buf)

    def select(self, timeout: float) -> bool:
        self._wait(timeout)
        return True

    def close(self) -> None:
        pass


class Link:
    """A pymavlink connection speaking MAVLink 2 with the fovtrack dialect.

    ``url``: a pymavlink connection string, given explicitly (never a default port).
    ``source_system``/``source_component``: our ids, 1..255 (component 0 means "all").
    ``target_system``: if set, messages from other system ids are counted and dropped, but
    COMMAND_LONG and COMMAND_INT addressed to our system (a ground station's, routed by the
    vehicle).
    ``signing``: a ``Signing``; with it, frames are signed (unless it says otherwise) and
    unsigned or badly signed frames are refused as its policy says.
    ``tlog``: a path or binary file; every message received (not BAD_DATA) and sent is
    written as a standard .tlog record (big-endian uint64 UNIX microseconds + the frame), which
    pymavlink's tools (mavlogdump.py) read.
    ``reply_to``: on a listening UDP link, whom to answer: ``"senders"`` or ``"vehicle"`` (see
    the module).
    """

    def __init__(self, url: str, *, source_system: int, source_component: int,
                 target_system: int | None = None, signing: Signing | None = None,
                 tlog: str | Path | BinaryIO | None = None, drop_not_for_us: bool = True,
                 udp_framing: str = "datagram", clock: Callable[[], float] = time.monotonic,
                 wall_clock: Callable[[], float] = time.time, reply_to: str = "senders"):
        if not isinstance(url, str) or not url:
            raise ValueError(f"a MAVLink connection string is required, got {url!r}")
        for name, v in (("source_system", source_system), ("source_component", source_component)):
            if not 1 <= v <= 255:
                raise ValueError(f"{name} must be 1..255, got {v}")
        if target_system is not None and not 1 <= target_system <= 255:
            raise ValueError(f"target_system must be 1..255 or None, got {target_system}")
        if udp_framing not in ("datagram", "stream"):
            raise ValueError(f"udp_framing must be 'datagram' or 'stream', got {udp_framing!r}")
        if reply_to not in REPLY_TO:
            raise ValueError(f"reply_to must be 'senders' or 'vehicle', got {reply_to!r}")
        self.url = url
        self.source_system = source_system
        self.source_component = source_component
        self.target_system = target_system
        self.drop_not_for_us = drop_not_for_us
        self.counters = LinkCounters()
        self._clock = clock
        self._wall_clock = wall_clock
        self._pending: deque = deque()
        conn = self._open(url, source_system, source_component)
        mav = _MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
        mav.robust_parsing = True     # bad bytes come back as BAD_DATA, never as exceptions
        conn.mav = mav
        conn.robust_parsing = True
        conn.WIRE_PROTOCOL_VERSION = fovtrack.WIRE_PROTOCOL_VERSION
        conn.first_byte = False       # keep auto_mavlink_version from replacing conn.mav
        self._conn = conn
        self._listening = isinstance(conn, mavutil.mavudp) and conn.udp_server
        self._datagrams = isinstance(conn, (mavutil.mavudp, ChannelPort)) \
            and udp_framing == "datagram"
        self.reply_to = reply_to
        self._peers: dict = {}        # address answered -> link clock when last accepted from
        self.signing = signing
        if signing is not None:
            mav.signing = signing.install()     # the process's session, this link's id
        self._tlog_owned = isinstance(tlog, (str, Path))
        self._tlog = open(tlog, "wb") if self._tlog_owned else tlog

    def _open(self, url: str, source_system: int, source_component: int):
        """The transport under the link: a pymavlink connection (``bridge.loopback`` gives a
        ``ChannelPort`` instead)."""
        try:
            return mavutil.mavlink_connection(url, source_system=source_system,
                                              source_component=source_component, dialect=None)
        except Exception as e:  # mavutil raises whatever its transport raises
            raise LinkError(f"cannot open MAVLink connection {url!r}: {e}") from e

    # ---- receiving ------------------------------------------------------------------------
    def recv(self, deadline_s: float):
        """The next accepted message, or None once ``clock() >= deadline_s``.

        A deadline already past still reads what is waiting (a poll). Never raises on bad
        input; socket errors are counted in ``io_errors``.
        """
        polled = False
        while True:
            while self._pending:
                msg, addr = self._pending.popleft()
                if self._accept(msg):
                    self.counters.accepted += 1
                    if addr is not None:
                        self._heard(msg, addr)
                    return msg
            if self.signing is not None:
                self.signing.tick()
            if polled and self._clock() >= deadline_s:
                return None
            polled = True
            if self._read():
                continue
            remaining = deadline_s - self._clock()
            if remaining <= 0:
                return None
            self._conn.select(remaining)

    def _read(self) -> bool:
        """Move what the transport has into ``_pending``; True if anything was read."""
        conn = self._conn
        addr = None
        try:
            if self._listening:
                data, addr = _recv_from(conn.port)
                if addr is None:
                    return False
            elif not self._datagrams:
                msg = conn.recv_msg()           # mavutil's own loop, post_message included
                if msg is None:
                    return False
                self._pending.append((msg, None))
                return True
            else:
                data = conn.recv()
        except OSError as e:
            self.counters.io_errors += 1
            self.counters.last_bad_reason = f"socket: {e}"
            return False
        if not data:
            return addr is not None             # an empty datagram: read, nothing in it
        msgs = conn.mav.parse_buffer(data) or []
        if self._datagrams and conn.mav.buf_len() > 0:
            # the datagram ended inside a frame: drop the piece (pymavlink's parser state,
            # reset as its own parse_char does when the buffer empties)
            self.counters.truncated += 1
            conn.mav.buf = bytearray()
            conn.mav.buf_index = 0
            conn.mav.expected_length = fovtrack.HEADER_LEN_V1 + 2
        for msg in msgs:
            conn.post_message(msg)              # mavutil's bookkeeping: seq loss, link_id
            self._pending.append((msg, addr))
        return True

    def _heard(self, msg, addr) -> None:
        """An accepted frame from ``addr`` on a listening link: is it (still) a peer?"""
        now = self._clock()
        peers = self._peers
        if addr in peers:
            peers[addr] = now
            return
        if self.signing is not None and not msg.get_signed():
            return                              # unsigned frames let through choose no one
        if self.reply_to == "vehicle":
            if msg.get_type() != "HEARTBEAT" or not decode_heartbeat(msg).is_vehicle:
                return
            if any(now - t < PEER_SILENT_S for t in peers.values()):
                return                          # the chosen vehicle is talking: held
            peers.clear()
        elif len(peers) >= MAX_PEERS:
            oldest = min(peers, key=peers.get)
            if now - peers[oldest] < PEER_SILENT_S:
                return                          # full of peers that talk: no room
            del peers[oldest]
        peers[addr] = now
        self._conn.clients = set(peers)         # what mavudp.write sends to

    def _accept(self, msg) -> bool:
        c = self.counters
        c.frames += 1
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            reason = getattr(msg, "reason", "")
            if reason == SIGNATURE_REFUSED:
                c.bad_signature += 1
            else:
                c.bad_data += 1
            c.last_bad_reason = reason
            return False
        if mtype.startswith("UNKNOWN_"):
            c.unknown_id += 1
            return False
        self._log(msg)
        if self.target_system is not None and msg.get_srcSystem() != self.target_system and \
                not (mtype in COMMANDS and msg.target_system == self.source_system):
            c.foreign_system += 1
            return False
        if self.drop_not_for_us:
            dest = getattr(msg, "target_system", 0)
            if dest not in (0, self.source_system):
                c.not_for_us += 1
                return False
        return True

    # ---- sending --------------------------------------------------------------------------
    def send(self, msg) -> bool:
        """Pack (sequence, our ids, signature) and send; False, counted, on a socket error.

        On a listening UDP link no peer may be known yet: the frame then goes nowhere
        (``peer_known``).
        """
        return self._write(msg, lambda: self._conn.mav.send(msg))

    def forward(self, msg) -> bool:
        """Send a message received on another link as it came: its frame's bytes, so the
        sender's ids, sequence number and signature (if any) are kept, not ours (ArduPilot's
        routing resends frames so: ``_mavlink_resend_uart``). False, counted, on a socket
        error."""
        return self._write(msg, lambda: self._conn.write(bytes(msg.get_msgbuf())))

    def _write(self, msg, write: Callable[[], object]) -> bool:
        try:
            write()
        except OSError:
            self.counters.send_errors += 1
            return False
        self.counters.sent += 1
        self._log(msg)
        return True

    @property
    def peer_known(self) -> bool:
        """False on a listening UDP link that has chosen no one to answer yet."""
        return bool(self._peers) if self._listening else True

    @property
    def answered(self) -> list:
        """The addresses a listening UDP link answers (``reply_to``); [] on other links."""
        return list(self._peers)

    # ---- the rest -------------------------------------------------------------------------
    def _log(self, msg) -> None:
        if self._tlog is not None:
            usec = int(self._wall_clock() * 1e6) & ~3   # mavutil's tlog stamping
            self._tlog.write(struct.pack(">Q", usec) + bytes(msg.get_msgbuf()))

    def signing_counters(self) -> SigningCounters | None:
        return None if self.signing is None else self.signing.counters()

    @property
    def packet_loss_frames(self) -> int:
        """Frames missing from the senders' sequence numbers (mavutil's count)."""
        return self._conn.mav_loss

    def close(self) -> None:
        self._conn.close()
        if self._tlog is not None:
            if self._tlog_owned:
                self._tlog.close()
            else:
                self._tlog.flush()
            self._tlog = None

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
