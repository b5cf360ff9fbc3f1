"""MAVLink FTP's wire format: the FILE_TRANSFER_PROTOCOL (110) payload as a typed value.

The payload (251 bytes) carries a 12-byte header and up to 239 bytes of data, little-endian
(https://mavlink.io/en/services/ftp.html)::

    seq u16 | session u8 | opcode u8 | size u8 | req_opcode u8 | burst_complete u8 | pad u8
    | offset u32 | data[size]

A reply (opcode ACK 128 or NAK 129) carries the request's sequence number plus one, its
session and, in ``req_opcode``, the opcode it answers; a NAK's data is one error code
(``MAV_FTP_ERR_*``), two for ``FailErrno`` (the errno after it). Pure: ``decode_ftp`` takes a
received message, ``encode_ftp`` makes one to send; what a server answers is its own business
(the sim vehicle's is ``sim_vehicle.handshakes.ftp_reply``).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from bridge.dialect import fovtrack as mavlink
from bridge.fields import FieldError

HEADER = struct.Struct("<HBBBBBBI")
HEADER_LEN = HEADER.size                   # 12
PAYLOAD_LEN = 251
MAX_DATA = PAYLOAD_LEN - HEADER_LEN        # 239

OP_TERMINATE_SESSION = mavlink.MAV_FTP_OPCODE_TERMINATESESSION      # 1
OP_RESET_SESSIONS = mavlink.MAV_FTP_OPCODE_RESETSESSION             # 2
OP_LIST_DIRECTORY = mavlink.MAV_FTP_OPCODE_LISTDIRECTORY            # 3
OP_OPEN_FILE_RO = mavlink.MAV_FTP_OPCODE_OPENFILERO                 # 4
OP_READ_FILE = mavlink.MAV_FTP_OPCODE_READFILE                      # 5
OP_CREATE_FILE = mavlink.MAV_FTP_OPCODE_CREATEFILE                  # 6
OP_WRITE_FILE = mavlink.MAV_FTP_OPCODE_WRITEFILE                    # 7
OP_REMOVE_FILE = mavlink.MAV_FTP_OPCODE_REMOVEFILE                  # 8
OP_CREATE_DIRECTORY = mavlink.MAV_FTP_OPCODE_CREATEDIRECTORY        # 9
OP_REMOVE_DIRECTORY = mavlink.MAV_FTP_OPCODE_REMOVEDIRECTORY        # 10
OP_OPEN_FILE_WO = mavlink.MAV_FTP_OPCODE_OPENFILEWO                 # 11
OP_TRUNCATE_FILE = mavlink.MAV_FTP_OPCODE_TRUNCATEFILE              # 12
OP_RENAME = mavlink.MAV_FTP_OPCODE_RENAME                           # 13
OP_CALC_FILE_CRC32 = mavlink.MAV_FTP_OPCODE_CALCFILECRC             # 14
OP_BURST_READ_FILE = mavlink.MAV_FTP_OPCODE_BURSTREADFILE           # 15
OP_LIST_DIRECTORY_WITH_TIME = 16           # ArduPilot's extension: entries with their mtime
OP_ACK = mavlink.MAV_FTP_OPCODE_ACK                                 # 128
OP_NAK = mavlink.MAV_FTP_OPCODE_NAK                                 # 129

ERR_FAIL = mavlink.MAV_FTP_ERR_FAIL                                 # 1
ERR_INVALID_SESSION = mavlink.MAV_FTP_ERR_INVALIDSESSION            # 4
ERR_UNKNOWN_COMMAND = mavlink.MAV_FTP_ERR_UNKNOWNCOMMAND            # 7
ERR_FILE_PROTECTED = mavlink.MAV_FTP_ERR_FILEPROTECTED              # 9
ERR_FILE_NOT_FOUND = mavlink.MAV_FTP_ERR_FILENOTFOUND               # 10


@dataclass(frozen=True)
class FtpOp:
    """One FTP request or reply: the header's fields and the ``size`` bytes of data."""

    seq: int
    session: int
    opcode: int
    req_opcode: int = 0
    offset: int = 0
    data: bytes = b""
    burst_complete: bool = False

    def path(self) -> str:
        """The data as a path (OpenFileRO, ListDirectory, ...): up to the first NUL."""
        return self.data.split(b"\x00", 1)[0].decode("utf-8", errors="replace")


def decode_ftp(msg) -> FtpOp:
    """The FtpOp of a FILE_TRANSFER_PROTOCOL message; FieldError if its header says more data
    than the payload holds."""
    payload = bytes(msg.payload)
    if len(payload) < HEADER_LEN:
        raise FieldError("FILE_TRANSFER_PROTOCOL", "payload", len(payload),
                         f"shorter than the {HEADER_LEN}-byte header")
    seq, session, opcode, size, req_opcode, burst, _, offset = HEADER.unpack_from(payload)
    if size > min(MAX_DATA, len(payload) - HEADER_LEN):
        raise FieldError("FILE_TRANSFER_PROTOCOL", "size", size,
                         f"more than the {MAX_DATA} bytes of data a payload holds")
    return FtpOp(seq, session, opcode, req_opcode, offset,
                 payload[HEADER_LEN:HEADER_LEN + size], bool(burst))


def encode_ftp(op: FtpOp, target_system: int, target_component: int):
    """FILE_TRANSFER_PROTOCOL carrying ``op`` to (``target_system``, ``target_component``)."""
    if len(op.data) > MAX_DATA:
        raise ValueError(f"FTP data of {len(op.data)} bytes: at most {MAX_DATA}")
    head = HEADER.pack(op.seq & 0xFFFF, op.session, op.opcode, len(op.data), op.req_opcode,
                       int(op.burst_complete), 0, op.offset)
    payload = (head + op.data).ljust(PAYLOAD_LEN, b"\x00")
    return mavlink.MAVLink_file_transfer_protocol_message(0, target_system, target_component,
                                                          list(payload))


def reply(request: FtpOp, opcode: int, data: bytes = b"") -> FtpOp:
    """The ACK or NAK of ``request``: its sequence number plus one, its session and opcode."""
    return FtpOp((request.seq + 1) & 0xFFFF, request.session, opcode,
                 req_opcode=request.opcode, offset=request.offset, data=data)


def nak(request: FtpOp, error: int) -> FtpOp:
    return reply(request, OP_NAK, bytes([error]))
