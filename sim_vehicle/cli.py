"""``sim-vehicle``: the bundled simulated fixed-wing vehicle, its targets and camera, over MAVLink.

    sim-vehicle --mavlink URL [--config FILE] [--seed N] [--speedup X] [--out URL ...]
                [--signing-key FILE] [--duration S] [--start controller|any|now]
                [--loiter-bank-deg DEG] [--cue-out FILE] [--record FILE]

``--config FILE`` (or its older name ``--scenario FILE``) is a configuration YAML
(``configs/default.yaml`` shows every key; the sim uses the scenario, uav, camera, sim and
origin sections, ticking every ``sim.vehicle_dt_s``; ``sim.physics_dt_s`` is the in-process
runs' step). ``--cue-out`` writes the scenario's initial tracks, the prior the daemon's
tracker needs (``guidance --mavlink URL --cue FILE``); ``--record`` writes the truth (UAV
path, targets, frames, energy, counters) as JSON at the end. Bad input is one line on
standard error and exit code 2; SIGINT/SIGTERM stop the vehicle cleanly (the record is still
written).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys

from bridge.signing import SigningKeyError, load_key
from guidance import argtypes
from guidance.argtypes import EXIT_BAD_INPUT
from guidance.config import ConfigError


def _fail(text: str) -> int:
    print(text, file=sys.stderr)
    return EXIT_BAD_INPUT


def build_parser() -> argparse.ArgumentParser:
    p = argtypes.mavlink_parser(
        "sim-vehicle", "Simulated fixed-wing UAV, ground targets and a downward camera, "
                       "speaking MAVLink 2 (ArduPlane-like, GUIDED).",
        {"--mavlink": "pymavlink connection string, e.g. udpout:127.0.0.1:14550 (where the "
                      "daemon listens)"})
    p.add_argument("--out", action="append", default=[], type=argtypes.mavlink_url, metavar="URL",
                   help="another output (a ground station), e.g. udpout:127.0.0.1:14551; "
                        "repeatable")
    argtypes.add_config(p, old_name=True)
    argtypes.add_seed(p)
    p.add_argument("--speedup", type=argtypes.speedup, default=1.0, metavar="X",
                   help="vehicle time runs X times wall time (default 1)")
    p.add_argument("--duration", type=argtypes.duration_s_or_0, metavar="S",
                   help="vehicle seconds to fly, 0 = until stopped (default: the scenario's "
                        "duration_s)")
    argtypes.add_signing_key(p, "unsigned and wrongly signed commands are then refused")
    p.add_argument("--start", choices=("controller", "any", "now"), default="controller",
                   help="start the clock on an onboard controller's heartbeat (the guidance "
                        "daemon's; controller, default), on any peer's (a ground station's "
                        "too), or now; until then the telemetry of time 0 streams")
    p.add_argument("--progress-every", type=argtypes.positive_number, default=50.0, metavar="S",
                   help="vehicle seconds between progress lines (energy, observed, the "
                        "daemon's track error; default 50)")
    p.add_argument("--start-timeout", type=argtypes.wait_s, metavar="S",
                   help="give up (exit 1) if no peer is heard within S wall seconds")
    p.add_argument("--loiter-bank-deg", type=argtypes.nonnegative_number, metavar="DEG",
                   help="bank of the loiter after the 3 s attitude-target timeout (sets "
                        "sim.loiter_bank_deg; default: the configuration's, 20)")
    argtypes.add_outputs(p, {
        "--cue-out": "write the scenario's initial tracks (the daemon's --cue) and go on",
        "--record": "write the run's truth as JSON at the end"})
    return p


FLAG_KEYS = {"loiter_bank_deg": "sim.loiter_bank_deg"}   # the flags that set a config key


def main(argv: list[str] | None = None) -> int:
    args = argtypes.mavlink_program_args(build_parser(), argv)
    if args is None:
        return EXIT_BAD_INPUT

    # after mavlink_program_args: pymavlink.mavutil picks its default dialect from MAVLINK20
    # when first imported (bridge/__init__.py); bridge.link (the server's links) imports it
    from bridge.link import LinkError
    from sim_vehicle.server import SimServer, SimSettings, StartTimeout

    try:
        cfg = argtypes.configuration(args, FLAG_KEYS)
        key = load_key(args.signing_key) if args.signing_key else None
        duration = cfg.scenario.duration_s if args.duration is None else (args.duration or None)
        settings = SimSettings(speedup=args.speedup, duration_s=duration, start=args.start,
                               start_timeout_s=args.start_timeout,
                               progress_every_s=args.progress_every)
        server = SimServer(cfg, args.seed, args.mavlink, outs=tuple(args.out),
                           settings=settings, signing_key=key)
    except (ConfigError, SigningKeyError, LinkError, ValueError) as e:
        return _fail(f"sim-vehicle: {e}")
    if args.cue_out:
        server.world.prior().save(args.cue_out)

    def _stop(signum, frame):
        server.stop()

    signal.signal(signal.SIGTERM, _stop)
    code = 0
    try:
        server.run()
    except KeyboardInterrupt:
        logging.getLogger("sim-vehicle").info("interrupted")
        code = 130
    except StartTimeout as e:
        print(f"sim-vehicle: {e}", file=sys.stderr)
        code = 1
    finally:
        if args.record:
            server.write_record(args.record)
        server.close()
    return code


if __name__ == "__main__":
    sys.exit(main())
