"""MAVLink FTP: the payload codec (``bridge.ftp``) and the sim vehicle's answers (an empty,
read-only file system), so a ground station that asks for a file hears "no" at once."""

from __future__ import annotations

import time

import pytest

from bridge import codec, ftp
from bridge.dialect import fovtrack
from bridge.fields import FieldError
from bridge.loopback import LoopbackNet
from guidance.config import Config
from sim_vehicle.handshakes import ftp_reply
from sim_vehicle.server import SimServer, SimSettings

pytestmark = pytest.mark.unit

PARAMS_FILE = b"@PARAM/param.pck?withdefaults=1"      # what MAVProxy 1.8.75 asks for first


def _received(msg):
    """``msg`` as a peer parses it off the wire."""
    mav = fovtrack.MAVLink(None, srcSystem=255, srcComponent=190)
    return mav.parse_buffer(bytes(msg.pack(mav)))[0]


def test_the_header_round_trips():
    op = ftp.FtpOp(seq=65535, session=7, opcode=ftp.OP_OPEN_FILE_RO, offset=123456,
                   data=PARAMS_FILE)
    back = ftp.decode_ftp(_received(ftp.encode_ftp(op, 1, 1)))
    assert back == op and back.path() == PARAMS_FILE.decode()
    assert ftp.HEADER_LEN == 12 and ftp.MAX_DATA == 239


@pytest.mark.parametrize("opcode, error", [
    (ftp.OP_OPEN_FILE_RO, ftp.ERR_FILE_NOT_FOUND), (ftp.OP_LIST_DIRECTORY, ftp.ERR_FILE_NOT_FOUND),
    (ftp.OP_LIST_DIRECTORY_WITH_TIME, ftp.ERR_FILE_NOT_FOUND),
    (ftp.OP_CALC_FILE_CRC32, ftp.ERR_FILE_NOT_FOUND), (ftp.OP_CREATE_FILE, ftp.ERR_FILE_PROTECTED),
    (ftp.OP_BURST_READ_FILE, ftp.ERR_INVALID_SESSION), (ftp.OP_READ_FILE, ftp.ERR_INVALID_SESSION),
    (99, ftp.ERR_UNKNOWN_COMMAND)])
def test_an_empty_file_system_says_no_at_once(opcode, error):
    req = ftp.FtpOp(seq=41, session=201, opcode=opcode, data=PARAMS_FILE)
    ans = ftp_reply(req)
    # the spec's NAK: the request's seq + 1, its session, its opcode echoed, one error byte
    assert (ans.opcode, ans.seq, ans.session, ans.req_opcode) == (ftp.OP_NAK, 42, 201, opcode)
    assert ans.data == bytes([error])


def test_sessions_end_with_an_ack_and_replies_get_none():
    for opcode in (ftp.OP_TERMINATE_SESSION, ftp.OP_RESET_SESSIONS):
        ans = ftp_reply(ftp.FtpOp(seq=65535, session=3, opcode=opcode))
        assert (ans.opcode, ans.seq, ans.data) == (ftp.OP_ACK, 0, b"")       # seq wraps
    assert ftp_reply(ftp.FtpOp(seq=1, session=3, opcode=ftp.OP_NAK)) is None


def test_a_header_that_claims_more_data_than_the_payload_is_refused():
    bad = fovtrack.MAVLink_file_transfer_protocol_message(0, 1, 1, [0, 0, 1, 4, 240] + [0] * 246)
    with pytest.raises(FieldError, match="size"):
        ftp.decode_ftp(_received(bad))
    with pytest.raises(ValueError, match="at most 239"):
        ftp.encode_ftp(ftp.FtpOp(0, 0, ftp.OP_ACK, data=bytes(240)), 1, 1)


def test_the_sim_answers_ftp_to_its_sender_and_counts_a_malformed_request():
    net = LoopbackNet(time.monotonic)
    v, gcs = net.link(source_system=1, source_component=1), \
        net.link(source_system=255, source_component=190)
    net.join(v, gcs)
    sim = SimServer(Config(), 0, v, settings=SimSettings(start="now"))
    try:
        gcs.send(fovtrack.MAVLink_file_transfer_protocol_message(0, 1, 1, [0, 0, 1, 4, 240]
                                                                 + [0] * 246))
        gcs.send(ftp.encode_ftp(ftp.FtpOp(0, 201, ftp.OP_OPEN_FILE_RO, data=PARAMS_FILE), 1, 1))
        sim._poll_all()
        got = []
        while (m := gcs.recv(time.monotonic())) is not None:
            got.append(m)
    finally:
        sim.close()
    answers = [m for m in got if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    assert len(answers) == 1 and (answers[0].target_system, answers[0].target_component) == \
        (255, 190)
    assert ftp.decode_ftp(answers[0]) == ftp.FtpOp(1, 201, ftp.OP_NAK, ftp.OP_OPEN_FILE_RO,
                                                   data=bytes([ftp.ERR_FILE_NOT_FOUND]))
    assert sim.counters.rejected_fields == {"FILE_TRANSFER_PROTOCOL": 1}
    assert codec.decode(answers[0]) is None            # the codec leaves FTP to bridge.ftp
