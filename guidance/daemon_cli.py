"""``guidance --mavlink URL ...``: the daemon's command line around ``guidance.daemon.Daemon``.

Parses the flags (a bad one is a one-line error and exit 2), loads the configuration, the
cue and the signing key, opens the link, warms the planner up and runs the loop until
Ctrl-C or SIGTERM; then logs a summary and writes ``--record``.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import time

from bridge import codec
from bridge.signing import SigningKeyError, SigningSession
from guidance import argtypes
from guidance.argtypes import EXIT_BAD_INPUT
from guidance.config import ConfigError
from guidance.cue import CueError, Prior
from guidance.daemon import Daemon
from guidance.daemon_settings import DaemonSettings

log = logging.getLogger("guidance")


def build_parser() -> argparse.ArgumentParser:
    p = argtypes.mavlink_parser(
        "guidance", "The guidance daemon: tracks ground targets with the vehicle's camera and "
                    "flies it by SET_ATTITUDE_TARGET (MAVLink 2).",
        {"--mavlink": "pymavlink connection string; udp:127.0.0.1:14550 listens there"})
    argtypes.add_config(p)
    p.add_argument("--camera", type=argtypes.mavlink_url, metavar="URL",
                   help="a link of its own for the camera's DETECTION_FRAME / DETECTION (a "
                        "camera process, e.g. udpin:127.0.0.1:14600); default: they come on "
                        "the vehicle's link, as from the bundled sim-vehicle")
    p.add_argument("--cue", metavar="FILE", help="initial belief of the targets (sim-vehicle "
                   "--cue-out writes one); default: diffuse around the local origin")
    p.add_argument("--wait-cue", type=argtypes.wait_s, metavar="S",
                   help="wait up to S wall seconds for the --cue file to appear (a camera "
                        "process that places the targets writes it), then start")
    argtypes.add_signing_key(p)
    p.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot",
                   help="profile of the vehicle: its control mode and who holds speed and "
                        "height (default ardupilot, which the bundled sim-vehicle is)")
    argtypes.add_outputs(p, {
        "--tlog": "write every message received and sent",
        "--record": "write plans, estimates and counters as JSON at the end"})
    p.add_argument("--no-set-mode", action="store_true",
                   help="never ask the vehicle for its control mode (switch it by hand)")
    p.add_argument("--status-every", type=argtypes.positive_number, default=50.0, metavar="S",
                   help="vehicle seconds between the log's one-line status (mode, plans, "
                        "commands, frames, each track's sigma, lost tracks; default 50)")
    p.add_argument("--plan-deadline", type=argtypes.positive_number, metavar="S",
                   help="vehicle seconds a plan may take after the instant it answers before "
                        "it counts as late (sets daemon.plan_deadline_s; default: the "
                        "configuration's, 0.5)")
    p.add_argument("--plan-inline", action="store_true",
                   help="make each plan on the loop itself, the setpoint stream waiting for "
                        "it (default: on a thread of its own while the last plan's setpoints "
                        "go on); for debugging")
    p.add_argument("--bank-slew", type=argtypes.nonnegative_number, default=0.0,
                   metavar="DEG_S", help="ramp bank reversals at this many degrees per second "
                   "of vehicle time (an autopilot's roll loop overshoots a step; default 0: "
                   "the plan's bank at once, as the paper's model)")
    p.add_argument("--bank-lead", type=argtypes.nonnegative_number, default=0.0, metavar="S",
                   help="command each planned bank S vehicle seconds early, to meet an "
                        "autopilot's roll lag (ArduPlane SITL: 0.6; default 0: the paper's "
                        "model, bank at once)")
    p.add_argument("--target-system", type=argtypes.system_id, default=1, metavar="N",
                   help="the vehicle's system id (default 1)")
    p.add_argument("--sysid", type=argtypes.system_id, default=1, metavar="N",
                   help="our system id (default 1: the vehicle's own, as an onboard computer)")
    return p


FLAG_KEYS = {"plan_deadline": "daemon.plan_deadline_s"}   # the flags that set a config key


def _wait_for_cue(daemon: Daemon, path: str, limit_s: float) -> bool:
    """Fly nothing, but keep the links read (the clock and the vehicle's state current, no
    telemetry queued) until ``path`` exists; then the mission starts from it at the next
    position. False after ``limit_s`` of wall time without it."""
    give_up = time.monotonic() + limit_s
    log.info("waiting up to %g s for the cue %s", limit_s, path)
    daemon.run(until=lambda: os.path.exists(path) or time.monotonic() > give_up)
    if not os.path.exists(path):
        return False
    daemon.release(Prior.from_file(path))
    return True


def main(argv: list[str] | None = None) -> int:
    args = argtypes.mavlink_program_args(build_parser(), argv)
    if args is None:
        return EXIT_BAD_INPUT

    # after mavlink_program_args: pymavlink.mavutil picks its default dialect from MAVLINK20
    # when first imported (bridge/__init__.py), and bridge.link is what imports it
    from bridge.link import Link, LinkError

    if args.wait_cue is not None and not args.cue:
        print("guidance: --wait-cue needs --cue FILE", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        cfg = argtypes.configuration(args, FLAG_KEYS)
        # one signing state for both links: a frame heard on one is a replay on the other
        session = SigningSession.from_file(args.signing_key) if args.signing_key else None
        # with --wait-cue the cue comes once the daemon listens (the camera places the targets
        # when it is ready): until then a diffuse prior and no mission
        waiting = args.wait_cue is not None
        prior = Prior.from_file(args.cue) if args.cue and not waiting else Prior.diffuse(cfg)
        settings = DaemonSettings(profile=args.autopilot, target_system=args.target_system,
                                  set_mode=not args.no_set_mode,
                                  bank_slew_deg_s=args.bank_slew,
                                  bank_lead_s=args.bank_lead,
                                  status_every_s=args.status_every,
                                  plan_in_thread=not args.plan_inline)
        daemon = Daemon(None, cfg, prior, settings, hold=waiting)
        # warmed up before the links open: an autopilot's telemetry queued behind a slow
        # start (its serial port drains at its baud rate) would stay seconds late for good
        daemon.warm_up()
        daemon.link = link = Link(args.mavlink, source_system=args.sysid,
                                  source_component=codec.MAV_COMP_ID_ONBOARD_COMPUTER,
                                  target_system=args.target_system,
                                  signing=session and session.signing(), tlog=args.tlog,
                                  reply_to="vehicle")
        camera = None if not args.camera else Link(
            args.camera, source_system=args.sysid,
            source_component=codec.MAV_COMP_ID_ONBOARD_COMPUTER,
            target_system=args.target_system,
            signing=session and session.signing())
        daemon.camera_link = camera
    except (ConfigError, CueError, SigningKeyError, LinkError, OSError) as e:
        print(f"guidance: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not args.cue:
        log.info("no --cue: starting from a diffuse prior around the local origin")
    pl = cfg.planner
    log.info("%s profile, %d target(s), %s mode, planner %s at ratio %g:%g, listening on %s",
             args.autopilot, prior.n_targets, cfg.mode, pl.kind, pl.lambda1, pl.lambda2,
             args.mavlink)
    signal.signal(signal.SIGTERM, lambda signum, frame: daemon.stop())
    code = 0
    try:
        if waiting and not _wait_for_cue(daemon, args.cue, args.wait_cue):
            print(f"guidance: no cue at {args.cue} after {args.wait_cue:g} s", file=sys.stderr)
            code = EXIT_BAD_INPUT
        else:
            daemon.run()
    except CueError as e:
        print(f"guidance: {e}", file=sys.stderr)
        code = EXIT_BAD_INPUT
    except KeyboardInterrupt:
        code = 130
    finally:
        s = daemon.summary()
        log.info("stopped: %d plans (%d late), %d commands sent, %d frames, %d tracker "
                 "restart(s)", s["plans"], s["deadline_misses"], s["commands_sent"],
                 s["frames"], s["tracker_restarts"])
        if args.record:
            daemon.write_record(args.record)
        daemon.close()
        link.close()
        if camera is not None:
            camera.close()
    return code


if __name__ == "__main__":
    sys.exit(main())
