"""Command-line value types, the one-line-error parser and JSON output shared by every entry
point.

Each type raises ``argparse.ArgumentTypeError`` with what is allowed and what was given, and
``OneLineParser`` turns any parse error into a ``UsageError`` of one line (no usage dump), so
the errors read the same everywhere (``guidance mission: argument --seed: must be an integer
>= 0, got -1 (see --help)``) and every command exits 2 on them.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
from pathlib import Path

import bridge  # imports nothing else: an entry point sets MAVLINK20 first
from guidance.config import (
    MAX_DURATION_S,
    Config,
    load_config,
)

EXIT_BAD_INPUT = 2                 # every command's exit code for input it refuses


class UsageError(Exception):
    """Bad input from the command line: reported as one line, exit code 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump), raised as ``UsageError``."""

    def error(self, message: str):
        raise UsageError(f"{self.prog}: {message} (see --help)")


def parse_args(parser: argparse.ArgumentParser, argv: list[str] | None):
    """``parser.parse_args(argv)``, or None after printing a ``UsageError``'s one line."""
    try:
        return parser.parse_args(argv)
    except UsageError as e:
        print(str(e), file=sys.stderr)
        return None


def mavlink_program_args(parser: argparse.ArgumentParser, argv: list[str] | None):
    """The MAVLink programs' prologue (the daemon, sim-vehicle, the camera): MAVLink 2 on
    before anything imports pymavlink, the arguments (None after a usage error's one line),
    logging on stderr as their ``--quiet`` says."""
    bridge.enable_mavlink2()
    args = parse_args(parser, argv)
    if args is not None:
        log_to_stderr(args.quiet)
    return args


def mavlink_parser(prog: str, description: str, links: dict[str, str]) -> OneLineParser:
    """The parser of a MAVLink program (the daemon, sim-vehicle, the camera): its required
    links first, each a pymavlink URL (``{"--mavlink": help}``), then ``--quiet``."""
    p = OneLineParser(prog=prog, description=description)
    for flag, text in links.items():
        p.add_argument(flag, required=True, type=mavlink_url, metavar="URL", help=text)
    p.add_argument("--quiet", action="store_true", help="log warnings only")
    return p


def add_config(p: argparse.ArgumentParser, what: str = "", *, old_name: bool = False) -> None:
    """``--config FILE`` (``what`` says which sections the program reads); ``old_name`` keeps
    ``--scenario``, the flag's name in older releases, as an alias."""
    flags = ("--config", "--scenario") if old_name else ("--config",)
    p.add_argument(*flags, dest="config", metavar="FILE",
                   help=f"configuration YAML{f' ({what})' if what else ''}; default: the "
                        "built-in defaults" + ("; --scenario is its older name" if old_name
                                               else ""))


def add_outputs(p: argparse.ArgumentParser, flags: dict[str, str]) -> None:
    """Flags that each name a file the program writes (flag -> help), in that order, checked
    before any work starts (``output_file``)."""
    for flag, text in flags.items():
        p.add_argument(flag, type=output_file, metavar="FILE", help=text)


def add_seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=seed, default=0, metavar="N", help="scenario seed (default 0)")


def add_signing_key(p: argparse.ArgumentParser, then: str = "") -> None:
    """``--signing-key FILE``; ``then`` says what the program does with unsigned input."""
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key: 32 raw bytes, or a passphrase (SHA-256, as "
                        f"MAVProxy){f'; {then}' if then else ''}")


def configuration(args: argparse.Namespace, flag_keys: dict[str, str] | None = None) -> Config:
    """A program's configuration: ``--config FILE`` (or the defaults), then each flag of
    ``flag_keys`` (argument name -> dotted key, ``{"plan_deadline": "daemon.plan_deadline_s"}``)
    that was given, checked like the file's own values."""
    given = {key: getattr(args, name) for name, key in (flag_keys or {}).items()
             if getattr(args, name) is not None}
    return load_config(args.config, given)


def log_to_stderr(quiet: bool) -> None:
    """The entry points' logging: ``name: message`` on stderr, warnings only when quiet."""
    logging.basicConfig(level=logging.WARNING if quiet else logging.INFO,
                        format="%(name)s: %(message)s", stream=sys.stderr)


def _number(text: str, kind, allowed: str, ok) -> float | int:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"must be {allowed}, got {text}")
    return value


def seed(text: str) -> int:
    """A scenario seed: an integer >= 0."""
    return _number(text, int, "an integer >= 0", lambda v: v >= 0)


def seed_range(text: str) -> list[int]:
    """Seeds: one N, or a range A-B (both included), A <= B, each >= 0."""
    a, sep, b = text.partition("-")
    if not sep:
        return [seed(text)]
    lo, hi = seed(a), seed(b)
    if hi < lo:
        raise argparse.ArgumentTypeError(f"must be N or A-B with A <= B, got {text}")
    return list(range(lo, hi + 1))


def positive_int(text: str) -> int:
    return _number(text, int, "an integer >= 1", lambda v: v >= 1)


def positive_number(text: str) -> float:
    return _number(text, float, "a number > 0", lambda v: math.isfinite(v) and v > 0)


def nonnegative_number(text: str) -> float:
    return _number(text, float, "a number >= 0", lambda v: math.isfinite(v) and v >= 0)


def number_list(text: str) -> tuple[float, ...]:
    """Comma-separated finite numbers, at least one: ``14,20,25``."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"must be numbers separated by commas (e.g. "
                                         f"14,20,25), got {text!r}")
    return values


def system_id(text: str) -> int:
    """A MAVLink system id: an integer 1..255."""
    return _number(text, int, "an integer 1..255", lambda v: 1 <= v <= 255)


def instance(text: str) -> int:
    """A SITL instance number: an integer 0..9 (it shifts the autopilot's ports)."""
    return _number(text, int, "an integer 0..9", lambda v: 0 <= v <= 9)


def json_safe(obj):
    """Copy with non-finite floats as None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


# ---- bounds and paths: limits no real use comes near, output checked before the work ---------
MAX_RUNS = 1_000_000               # runs per configuration of a sweep (the paper's: 500)
MAX_WORKERS = 1024                 # local processes of a sweep or the bench corpus
MAX_REPEATS = 1000                 # timed plans per state of the planner bench
MAX_SPEEDUP = 1000.0               # vehicle seconds per wall second (the tests fly at 40)
MAX_WAIT_S = 86_400.0              # wall seconds of a wait: a day
UDP_TCP_SCHEMES = ("udp:", "udpin:", "udpout:", "udpbcast:", "tcp:", "tcpin:")


def _count(text: str, hi: int) -> int:
    return _number(text, int, f"an integer 1..{hi}", lambda v: 1 <= v <= hi)


def run_count(text: str) -> int:
    """Runs per configuration of a sweep: 1..MAX_RUNS."""
    return _count(text, MAX_RUNS)


def worker_count(text: str) -> int:
    """Local worker processes: 1..MAX_WORKERS."""
    return _count(text, MAX_WORKERS)


def repeat_count(text: str) -> int:
    """Timed repeats of a benchmark: 1..MAX_REPEATS."""
    return _count(text, MAX_REPEATS)


def _seconds(text: str, hi: float, what: str, zero_ok: bool = False) -> float:
    lo = "0" if zero_ok else "> 0"
    return _number(text, float, f"a number of seconds {lo} to {hi:g} ({what})",
                   lambda v: math.isfinite(v) and (v > 0 or zero_ok and v == 0) and v <= hi)


def duration_s(text: str) -> float:
    """Vehicle seconds to fly: > 0, at most a day (``guidance.config.MAX_DURATION_S``)."""
    return _seconds(text, MAX_DURATION_S, "a day of vehicle time")


def duration_s_or_0(text: str) -> float:
    """Vehicle seconds to fly, 0 for until stopped; at most a day."""
    return _seconds(text, MAX_DURATION_S, "0: until stopped; at most a day of vehicle time",
                    zero_ok=True)


def wait_s(text: str) -> float:
    """Wall seconds to wait for something: > 0, at most a day."""
    return _seconds(text, MAX_WAIT_S, "a day")


def speedup(text: str) -> float:
    """Vehicle time per wall time: > 0, at most MAX_SPEEDUP."""
    return _number(text, float, f"a number > 0 and <= {MAX_SPEEDUP:g}",
                   lambda v: math.isfinite(v) and 0 < v <= MAX_SPEEDUP)


def mavlink_url(text: str) -> str:
    """A pymavlink connection string: not empty, and for UDP and TCP ``SCHEME:HOST:PORT`` with
    a port 1..65535 (pymavlink itself exits on a missing port, and a port over 65535 raised
    only at the first datagram sent). Serial devices and the rest are passed on as given."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a MAVLink connection string (e.g. "
                                         "udpin:127.0.0.1:14550), got ''")
    scheme = next((s for s in UDP_TCP_SCHEMES if text.startswith(s)), None)
    if scheme is None:
        return text
    host, sep, port = text[len(scheme):].rpartition(":")        # HOST may be empty: any
    if not sep or ":" in host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"must be {scheme}HOST:PORT with a port 1..65535, "
                                         f"got {text!r}")
    return text


def _writable_dir(path: Path) -> str:
    """'' when files can be made in ``path``, else why not."""
    if not path.exists():
        return f"directory {str(path)!r} does not exist"
    if not path.is_dir():
        return f"{str(path)!r} is not a directory"
    if not os.access(path, os.W_OK | os.X_OK):
        return f"directory {str(path)!r} is not writable"
    return ""


def output_file(text: str) -> str:
    """A file to write (a record, a log, a database): its directory must exist and be
    writable and the path must not be a directory, checked before the work that fills it."""
    p = Path(text).expanduser()
    if not text or p.is_dir():
        raise argparse.ArgumentTypeError(f"must be a file to write, got {text!r}"
                                         + (" (a directory)" if text else ""))
    why = _writable_dir(p.parent) or (
        "" if not p.exists() or os.access(p, os.W_OK) else "the file is not writable")
    if why:
        raise argparse.ArgumentTypeError(f"cannot write {text}: {why}")
    return text


def output_dir(text: str) -> str:
    """A directory to write into (a report): made when missing, so the nearest part of it that
    exists must be a writable directory."""
    if not text:
        raise argparse.ArgumentTypeError("must be a directory to write into, got ''")
    p = Path(text).expanduser().absolute()
    existing = next(q for q in (p, *p.parents) if q.exists())
    why = _writable_dir(existing)
    if why:
        raise argparse.ArgumentTypeError(f"cannot write into {text}: {why}")
    return text
