"""The fovtrack MAVLink dialect: ``fovtrack.xml`` and the module mavgen made from it.

``fovtrack.xml`` includes ``common.xml`` (which includes ``standard.xml`` and ``minimal.xml``);
the three are copies of pymavlink's installed message definitions, kept here so the module
regenerates offline and identically. ``fovtrack.py`` is that module, committed: nothing is
generated into site-packages at run time (pymavlink's ``set_dialect`` would). Regenerate after
editing the XML with::

    python -c "from bridge.dialect import regenerate; regenerate()"

and commit both. ``tests/test_bridge_dialect.py`` regenerates into a temporary directory and
compares with the shipped file.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

DIALECT_DIR = Path(__file__).resolve().parent
XML_PATH = DIALECT_DIR / "fovtrack.xml"
MODULE_PATH = DIALECT_DIR / "fovtrack.py"
# Lines put before mavgen's output: the generated module is not ours to lint, and the header
# records which mavgen made it (another pymavlink release may print the same XML differently).
HEADER_PREFIX = "# ruff: noqa\n# mavgen: pymavlink "


def header(pymavlink_version: str) -> str:
    return f"{HEADER_PREFIX}{pymavlink_version}, wire protocol 2.0, Python3, from fovtrack.xml\n"


def regenerate(output: Path | str = MODULE_PATH, xml: Path | str = XML_PATH) -> Path:
    """Run pymavlink's mavgen (MAVLink 2, Python3) on ``xml`` and write the module to ``output``.

    The XML's includes are resolved next to it. Returns the path written. Raises RuntimeError
    when mavgen reports failure.
    """
    # here, not at the top: only a regeneration needs mavgen (no import cycle behind it)
    from importlib.metadata import version

    from pymavlink.generator import mavgen

    output = Path(output)
    opts = mavgen.Opts(str(output), wire_protocol="2.0", language="Python3", validate=False)
    with contextlib.redirect_stdout(io.StringIO()):  # mavgen narrates every step on stdout
        ok = mavgen.mavgen(opts, [str(xml)])
    if not ok:
        raise RuntimeError(f"mavgen failed on {xml}")
    body = output.read_text(encoding="utf-8")
    output.write_text(header(version("pymavlink")) + body, encoding="utf-8")
    return output
