"""Everything MAVLink: the only package that imports pymavlink.

- ``bridge.dialect``: ``fovtrack.xml`` (DETECTION_FRAME 59000, DETECTION 59001, over
  ``common.xml``) and its committed mavgen module ``bridge.dialect.fovtrack``.
- ``bridge.codec``: pure functions between pymavlink message objects and typed values with
  units in their names (written in ``bridge.telemetry``, ``bridge.commands`` and
  ``bridge.enums``, re-exported by ``bridge.codec``); wire units (degE7, mm, cm/s, cdeg, hJ,
  cA, mAh, mV, time_boot_ms) appear only in the codecs. Decoders raise ``FieldError`` on NaN,
  infinite or out-of-range fields. ``bridge.detections``: the camera's DETECTION_FRAME /
  DETECTION codec and the frame assembler; ``bridge.fields``: the shared field checks,
  ``FieldError``, quaternions and the geodetic origin (``GeoOrigin``); ``bridge.profiles``:
  how ArduPlane and PX4 read a command.
- ``bridge.link``: ``Link``, one pymavlink connection with an explicit connection string,
  dialect and source ids; ``recv(deadline_s)`` / ``send(msg)``; bad data counted, not raised.
- ``bridge.clock``: ``VehicleClock``, vehicle seconds from time_boot_ms / time_usec, reboots
  detected.
- ``bridge.signing``: MAVLink 2 signing keys from a file, the unsigned-message policy and its
  counters.

Importing ``bridge`` imports nothing else, so an entry point can call ``enable_mavlink2()``
before anything imports ``pymavlink.mavutil``.
"""

from __future__ import annotations

import os


def enable_mavlink2() -> None:
    """Put ``MAVLINK20=1`` in the environment: call it first thing in an entry point.

    pymavlink's ``mavutil`` picks its module-level default dialect (v1.0 or v2.0) from this
    variable when it is first imported; tools run on our logs (mavlogdump, MAVExplorer) read it
    too. ``Link`` itself does not depend on it: it installs the v2.0 fovtrack dialect on each
    connection explicitly. Library code and tests never call this; entry points do, once.
    """
    os.environ["MAVLINK20"] = "1"
