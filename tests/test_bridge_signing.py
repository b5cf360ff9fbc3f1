"""bridge.signing: keys from files, the unsigned policy's bookkeeping, the timestamp bump.

Signing over real links (unsigned, wrongly signed and replayed frames) is in
test_bridge_link.py.
"""

from __future__ import annotations

import hashlib
from types import SimpleNamespace

import pytest

from bridge.signing import (
    ALLOW_UNSIGNED_ARDUPILOT,
    SIGNING_EPOCH_UNIX_S,
    Signing,
    SigningKeyError,
    key_from_passphrase,
    load_key,
    wall_timestamp,
)

pytestmark = pytest.mark.unit


def test_raw_32_byte_key_file(tmp_path):
    raw = bytes(range(32))
    (tmp_path / "k").write_bytes(raw)
    assert load_key(tmp_path / "k") == raw


def test_passphrase_file_is_hashed_like_mavproxy(tmp_path):
    (tmp_path / "k").write_text("correct horse battery staple\n")
    want = hashlib.sha256(b"correct horse battery staple").digest()
    assert load_key(tmp_path / "k") == want == key_from_passphrase("correct horse battery staple")


@pytest.mark.parametrize("content", [b"", b"\n", b"\xff\xfe\x00bad"])
def test_unusable_key_files(tmp_path, content):
    (tmp_path / "k").write_bytes(content)
    with pytest.raises(SigningKeyError):
        load_key(tmp_path / "k")


def test_missing_key_file_and_wrong_key_length(tmp_path):
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_key(tmp_path / "absent")
    with pytest.raises(SigningKeyError):
        Signing(b"short")


def test_timestamp_units():
    assert wall_timestamp(SIGNING_EPOCH_UNIX_S + 1.0) == 100_000      # 10 us units
    assert wall_timestamp(0.0) == 0


def _state(**kw):
    f = dict(timestamp=0, badsig_count=0, sig_count=0, goodsig_count=0, unsigned_count=0,
             reject_count=0) | kw
    return SimpleNamespace(**f)


def test_periodic_timestamp_bump():
    now = [SIGNING_EPOCH_UNIX_S + 1000.0]
    s = Signing(key_from_passphrase("x"), wall_clock=lambda: now[0])
    state = _state(timestamp=wall_timestamp(now[0]))
    s.bind(state)
    now[0] += 5.0
    assert not s.tick() and state.timestamp == wall_timestamp(now[0] - 5.0)
    now[0] += 6.0                                    # 11 s after binding: bump to wall time
    assert s.tick() and state.timestamp == wall_timestamp(now[0])
    state.timestamp += 10**9                         # never moves the timestamp back
    now[0] += 11.0
    assert s.tick() and state.timestamp > wall_timestamp(now[0])
    assert s.counters().timestamp_bumps == 2


def test_callback_tells_unsigned_from_badly_signed():
    s = Signing(key_from_passphrase("x"))
    state = _state()
    s.bind(state)
    mav = SimpleNamespace(signing=state)
    assert 109 in ALLOW_UNSIGNED_ARDUPILOT
    assert s.allow_unsigned(mav, 109)                # unsigned RADIO_STATUS passes
    assert not s.allow_unsigned(mav, 76)             # unsigned COMMAND_LONG refused
    state.badsig_count += 1                          # pymavlink counts, then calls back
    assert not s.allow_unsigned(mav, 109)            # a bad signature never passes
    c = s.counters()
    assert (c.rejected_unsigned, c.rejected_bad_signature) == (1, 1)
