"""The shipped dialect module is what mavgen makes of fovtrack.xml, and speaks common.xml."""

from __future__ import annotations

import importlib.util
import shutil
from importlib.metadata import version

import pytest

import bridge.dialect
from bridge.dialect import fovtrack

pytestmark = pytest.mark.unit

WIND_ID = 168                    # ardupilotmega.xml's WIND, the one message not ours nor common's


def _load(path):
    spec = importlib.util.spec_from_file_location("fovtrack_regenerated", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _signature(mod) -> dict:
    """Everything that decides the wire: per message id its name, CRC extra, fields, types."""
    return {mid: (c.msgname, c.crc_extra, tuple(c.fieldnames), tuple(c.fieldtypes),
                  tuple(c.array_lengths), tuple(c.orders), c.unpacker.format)
            for mid, c in mod.mavlink_map.items()}


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    """mavgen run on a copy of the XML (and its includes) in a temporary directory."""
    d = tmp_path_factory.mktemp("dialect")
    for name in ("fovtrack.xml", "common.xml", "standard.xml", "minimal.xml"):
        shutil.copy(bridge.dialect.DIALECT_DIR / name, d / name)
    return bridge.dialect.regenerate(d / "fovtrack.py", d / "fovtrack.xml")


def test_shipped_module_matches_regeneration(regenerated):
    shipped = bridge.dialect.MODULE_PATH.read_text(encoding="utf-8")
    fresh = regenerated.read_text(encoding="utf-8")
    first_line_shipped = shipped.splitlines()[1]
    assert first_line_shipped.startswith("# mavgen: pymavlink ")
    # the wire is the same whatever mavgen printed it
    assert _signature(_load(regenerated)) == _signature(fovtrack)
    if f"pymavlink {version('pymavlink')}," in first_line_shipped:
        assert fresh == shipped, "regenerate: python -c 'from bridge.dialect import regenerate;" \
                                 " regenerate()'"


def test_private_messages_and_fields():
    frame = fovtrack.MAVLink_detection_frame_message
    det = fovtrack.MAVLink_detection_message
    assert (frame.id, det.id) == (59000, 59001)
    assert frame.fieldnames[:3] == ["time_usec", "frame_seq", "det_count"]
    assert dict(zip(frame.fieldnames, frame.array_lengths, strict=True))["fp_north"] == 4
    assert det.fieldnames == ["time_usec", "frame_seq", "index", "x", "y", "cov_nn", "cov_ne",
                              "cov_ee", "score"]
    assert fovtrack.WIRE_PROTOCOL_VERSION == "2.0"


def test_common_messages_match_pymavlink_common():
    """Same CRC extras and layouts as pymavlink's own common dialect: standard peers agree."""
    from pymavlink.dialects.v20 import common

    ours, theirs = _signature(fovtrack), _signature(common)
    assert set(ours) - set(theirs) == {59000, 59001, WIND_ID}
    assert all(ours[k] == theirs[k] for k in theirs)


def test_wind_is_ardupilotmega_s():
    """WIND (168) is ArduPilot's message, field for field and CRC for CRC: ArduPlane's WIND
    decodes with our dialect and ours with pymavlink's ardupilotmega."""
    from pymavlink.dialects.v20 import ardupilotmega

    assert _signature(fovtrack)[WIND_ID] == _signature(ardupilotmega)[WIND_ID]
    assert fovtrack.MAVLink_wind_message.fieldnames == ["direction", "speed", "speed_z"]


def test_xml_units_documented():
    text = bridge.dialect.XML_PATH.read_text(encoding="utf-8")
    for unit in ('units="us"', 'units="m"', 'units="m^2"', 'units="rad"'):
        assert unit in text


def test_xml_validates_against_the_mavlink_schema(tmp_path, capsys):
    pytest.importorskip("lxml")
    from pymavlink.generator import mavgen

    opts = mavgen.Opts(str(tmp_path / "v.py"), wire_protocol="2.0", language="Python3",
                       validate=True)
    assert mavgen.mavgen(opts, [str(bridge.dialect.XML_PATH)])
    assert "Validating" in capsys.readouterr().out      # the schema check did run
