"""MAVLink 2 signing: the key, which unsigned messages to let through, and the counters.

Key (``--signing-key FILE``): a file of exactly 32 bytes is the raw key; any other file is a
UTF-8 passphrase (trailing CR/LF removed) whose SHA-256 digest is the key, as MAVProxy's
``signing setup PASSPHRASE`` derives it. So ``echo -n secret > key`` and MAVProxy's
``signing setup secret`` give the same key (a 32-character passphrase file without newline
would be read as a raw key: add the newline).

Policy: with a key set, pymavlink drops every frame whose signature is missing, wrong or
replayed (timestamp not newer than the stream's last) unless ``allow_unsigned_callback``
says yes. ``Signing.allow_unsigned`` says yes only to unsigned frames whose message id is in
``allow_unsigned_ids`` (default RADIO_STATUS alone, as ArduPilot does on its radio links;
PX4 also passes HEARTBEAT, ADSB_VEHICLE and COLLISION: ``ALLOW_UNSIGNED_PX4``), and never to a
frame that carries a bad signature. So every unsigned command (COMMAND_LONG/INT,
SET_ATTITUDE_TARGET, SET_MODE, PARAM_SET, mission items, SETUP_SIGNING ...) is refused.

Counters (``SigningCounters``): pymavlink's own on ``mav.signing`` (``sig_count``,
``goodsig_count``, ``badsig_count``, ``unsigned_count``, ``reject_count``) under plain names,
plus ``rejected_unsigned`` and ``rejected_bad_signature`` that split pymavlink's
``reject_count`` by cause.

Timestamp: 48 bits of 10 us units since 2015-01-01 00:00 UTC. pymavlink adds one per signed
frame sent and raises it to the newest timestamp received; a receiver refuses a new stream
more than 60 s behind its own. A quiet link falls behind wall time, so ``tick()`` raises it
to wall time every ``bump_period_s`` (10 s, as MAVProxy does).

One state per process, not per link (``SigningSession``): the MAVLink 2 signing rule is that a
stream's timestamps only go up, a stream being (link id, system, component) as the frame
carries it, whichever link it arrives on. pymavlink keeps that table (``stream_timestamps``)
and the outgoing timestamp in each connection's own ``MAVLinkSigning``, so a process with two
links under one key accepted on link B every signed frame captured on link A (a replay the
per-link tables cannot see). ``SigningSession(key).signing()`` gives each link of the process
its ``Signing`` (its own link id, 0, 1, 2, ..., its policy and counters) over the one table
and the one outgoing timestamp, as ArduPilot keeps one table for all its channels. A
``Signing`` made on its own has a session of its own (one link).
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

KEY_LEN = 32
SIGNING_EPOCH_UNIX_S = 1420070400        # 2015-01-01 00:00:00 UTC
TIMESTAMP_UNITS_PER_S = 100_000          # 10 us
BUMP_PERIOD_S = 10.0
MSG_ID_HEARTBEAT = 0
MSG_ID_RADIO_STATUS = 109
MSG_ID_ADSB_VEHICLE = 246
MSG_ID_COLLISION = 247
ALLOW_UNSIGNED_ARDUPILOT = frozenset({MSG_ID_RADIO_STATUS})
ALLOW_UNSIGNED_PX4 = frozenset({MSG_ID_HEARTBEAT, MSG_ID_RADIO_STATUS, MSG_ID_ADSB_VEHICLE,
                                MSG_ID_COLLISION})


class SigningKeyError(ValueError):
    """A signing key file that cannot give a key."""


def key_from_passphrase(passphrase: str) -> bytes:
    """SHA-256 of the UTF-8 passphrase, as MAVProxy derives it."""
    if not passphrase:
        raise SigningKeyError("signing passphrase is empty")
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def load_key(path: str | Path) -> bytes:
    """The 32-byte key from ``path``: the raw bytes if exactly 32, else a passphrase's digest."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise SigningKeyError(f"cannot read signing key file {path}: {e.strerror}") from e
    if len(data) == KEY_LEN:
        return data
    try:
        text = data.decode("utf-8").rstrip("\r\n")
    except UnicodeDecodeError as e:
        raise SigningKeyError(f"signing key file {path}: {len(data)} bytes, neither a raw "
                              f"{KEY_LEN}-byte key nor a UTF-8 passphrase") from e
    return key_from_passphrase(text)


def wall_timestamp(unix_s: float) -> int:
    """The signing timestamp (10 us units since 2015-01-01) of a UNIX time."""
    return int(max(unix_s - SIGNING_EPOCH_UNIX_S, 0.0) * TIMESTAMP_UNITS_PER_S)


@dataclass(frozen=True)
class SigningCounters:
    signed_frames: int           # mav.signing.sig_count: frames that carried a signature
    good_signatures: int         # goodsig_count: signature and timestamp checked out
    bad_signatures: int          # badsig_count: wrong key, corrupted or replayed
    accepted_unsigned: int       # unsigned_count: let through by allow_unsigned_ids
    rejected: int                # reject_count: refused by the callback (both causes below)
    rejected_unsigned: int       # ours: unsigned and not in allow_unsigned_ids
    rejected_bad_signature: int  # ours: carried a bad signature
    timestamp_bumps: int         # ours: times tick() raised the timestamp to wall time


def _check_key(key: bytes) -> bytes:
    if not isinstance(key, bytes) or len(key) != KEY_LEN:
        raise SigningKeyError(f"signing key must be {KEY_LEN} bytes, got "
                              f"{len(key) if isinstance(key, bytes) else type(key).__name__}")
    return key


class SigningSession:
    """One key's signing state for every link of a process: the outgoing timestamp and the
    newest timestamp accepted per stream (link id, system, component).

    ``signing(**policy)`` makes the ``Signing`` of the process's next link (link ids 0, 1, ...
    in that order); ``policy`` is ``Signing``'s keywords but the key and link id.
    """

    def __init__(self, key: bytes, *, wall_clock: Callable[[], float] = time.time):
        self.key = _check_key(key)
        self.timestamp = 0                   # the next frame sent on any link carries it + 1
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}
        self._wall_clock = wall_clock
        self._next_link_id = 0

    @classmethod
    def from_file(cls, path: str | Path, **kw) -> SigningSession:
        return cls(load_key(path), **kw)

    def signing(self, **policy) -> Signing:
        if self._next_link_id > 255:
            raise ValueError("a signing session has link ids 0..255: no more links")
        link_id, self._next_link_id = self._next_link_id, self._next_link_id + 1
        return Signing(self.key, link_id=link_id, session=self,
                       wall_clock=policy.pop("wall_clock", self._wall_clock), **policy)


class LinkSigningState:
    """What pymavlink's parser and packer read as ``mav.signing`` (its ``MAVLinkSigning``), for
    one link: the key, the link id, the policy callback and the counters are the link's; the
    timestamp and the stream table are the session's."""

    def __init__(self, session: SigningSession, link_id: int, sign_outgoing: bool,
                 allow_unsigned_callback: Callable):
        self._session = session
        self.secret_key = session.key
        self.link_id = link_id
        self.sign_outgoing = sign_outgoing
        self.allow_unsigned_callback = allow_unsigned_callback
        self.stream_timestamps = session.stream_timestamps      # the one table, shared
        self.sig_count = self.badsig_count = self.goodsig_count = 0
        self.unsigned_count = self.reject_count = 0

    @property
    def timestamp(self) -> int:
        return self._session.timestamp

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._session.timestamp = value


class Signing:
    """Signing for one link: pass to ``Link(..., signing=...)``, which installs it.

    ``session``: the process's ``SigningSession`` (better made with ``session.signing()``);
    None: a session of its own. ``wall_clock`` (UNIX seconds) is injected for tests; signing
    is the one place where the link needs wall time, because peers compare timestamps against
    theirs.
    """

    def __init__(self, key: bytes, *, sign_outgoing: bool = True,
                 allow_unsigned_ids: frozenset[int] = ALLOW_UNSIGNED_ARDUPILOT,
                 link_id: int = 0, bump_period_s: float = BUMP_PERIOD_S,
                 wall_clock: Callable[[], float] = time.time,
                 session: SigningSession | None = None):
        _check_key(key)
        if not 0 <= link_id <= 255:
            raise ValueError(f"link_id must be 0..255, got {link_id}")
        if session is not None and session.key != key:
            raise SigningKeyError("a link's signing key must be its session's")
        self.session = session if session is not None else SigningSession(key,
                                                                            wall_clock=wall_clock)
        self.key = key
        self.sign_outgoing = sign_outgoing
        self.allow_unsigned_ids = frozenset(allow_unsigned_ids)
        self.link_id = link_id
        self.bump_period_s = bump_period_s
        self._wall_clock = wall_clock
        self._state = None            # pymavlink's MAVLinkSigning of the link, once installed
        self._badsig_seen = 0
        self._last_bump_s = None
        self.rejected_unsigned = 0
        self.rejected_bad_signature = 0
        self.timestamp_bumps = 0

    @classmethod
    def from_file(cls, path: str | Path, **kw) -> Signing:
        return cls(load_key(path), **kw)

    def initial_timestamp(self) -> int:
        return wall_timestamp(self._wall_clock())

    def install(self) -> LinkSigningState:
        """The link's ``mav.signing`` (``Link`` sets it): the session's timestamp raised to
        wall time, as pymavlink's ``setup_signing`` starts it."""
        session = self.session
        session.timestamp = max(session.timestamp, self.initial_timestamp())
        state = LinkSigningState(session, self.link_id, self.sign_outgoing,
                                 self.allow_unsigned)
        self.bind(state)
        return state

    def bind(self, state) -> None:
        """Start counting on ``state`` (the link's ``mav.signing``)."""
        self._state = state
        self._badsig_seen = state.badsig_count
        self._last_bump_s = self._wall_clock()

    def allow_unsigned(self, mav, msg_id: int) -> bool:
        """pymavlink's allow_unsigned_callback: called for every frame that failed the check.

        pymavlink raises ``badsig_count`` just before calling back for a badly signed frame
        and leaves it alone for an unsigned one; that is how the two are told apart.
        """
        bad_signature = mav.signing.badsig_count != self._badsig_seen
        self._badsig_seen = mav.signing.badsig_count
        if bad_signature:
            self.rejected_bad_signature += 1
            return False
        if msg_id in self.allow_unsigned_ids:
            return True
        self.rejected_unsigned += 1
        return False

    def tick(self) -> bool:
        """Raise the outgoing timestamp to wall time if ``bump_period_s`` has passed."""
        if self._state is None:
            return False
        now = self._wall_clock()
        if now - self._last_bump_s < self.bump_period_s:
            return False
        self._last_bump_s = now
        self._state.timestamp = max(self._state.timestamp, wall_timestamp(now))
        self.timestamp_bumps += 1
        return True

    def counters(self) -> SigningCounters:
        s = self._state
        return SigningCounters(
            signed_frames=s.sig_count if s else 0, good_signatures=s.goodsig_count if s else 0,
            bad_signatures=s.badsig_count if s else 0,
            accepted_unsigned=s.unsigned_count if s else 0, rejected=s.reject_count if s else 0,
            rejected_unsigned=self.rejected_unsigned,
            rejected_bad_signature=self.rejected_bad_signature,
            timestamp_bumps=self.timestamp_bumps)
