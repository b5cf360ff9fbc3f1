"""``camera-node``: the simulated world and camera as a process of its own, on any vehicle.

    python -m sim_vehicle.camera_node --pose URL --to URL [--config FILE] [--seed N]
        [--cue-out FILE] [--record FILE] [--duration S] [--signing-key FILE]

It reads the vehicle's telemetry on ``--pose`` (ArduPlane SITL's SERIAL2 ``tcp:127.0.0.1:5763``,
PX4's ``udpin:127.0.0.1:14030``, or a ``sim-vehicle`` output), draws the scenario's targets
around the vehicle, and sends a DETECTION_FRAME and its DETECTIONs every
``camera.frame_period_s`` of vehicle time to ``--to`` (where the daemon takes its camera
link), as the camera component (MAV_COMP_ID_CAMERA, 100) of the vehicle's system (1). On a real
aircraft this is the companion computer's camera process; an autopilot does not forward the
dialect's messages, so the camera needs a link of its own.

Choices, and why:

- Time: everything runs on the vehicle's clock (time_boot_ms of its telemetry, through
  ``bridge.clock.VehicleClock``); frames are stamped with it. The frame grid is aligned to
  the vehicle's boot time, ``t = k * frame_period_s``, from the first instant after the
  targets are placed: the same instants as the bundled sim's frames and planner steps,
  whenever the camera starts. Planner steps (the record's truth) use ``planner.step_s`` the
  same way.
- Pose at an instant: linear interpolation between the two samples bracketing it, per stream
  (ATTITUDE for roll, pitch, yaw, the yaw the short way round; LOCAL_POSITION_NED for the
  position), each sample within ``MAX_POSE_GAP_S`` (0.2 s) of the instant; otherwise the
  instant gets no frame (counted as stale). A frame goes out once both streams have a sample
  at or after its instant (at most one telemetry period late, stamped with its instant).
- Height above ground: ``-z`` of LOCAL_POSITION_NED, the same sample, frame and origin as
  the position: the ground is the plane ``down = 0`` of the local frame (the EKF origin's
  altitude). GLOBAL_POSITION_INT.relative_alt is relative to home, which ArduPilot moves on
  arming; it is only compared, and a difference past ``HEIGHT_MISMATCH_WARN_M`` is logged.
- Targets: ``make_scenario(cfg, default_rng(seed))`` (the UAV at the origin) translated by
  the vehicle's local position at its first LOCAL_POSITION_NED sample; headings, speeds and
  the initial tracks' offsets stay as drawn. The cue (``--cue-out``) is stamped with the boot
  time of that sample.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from bridge import codec, detections
from bridge.fields import MAX_ALT_AMSL_M, MIN_ALT_AMSL_M, FieldError, ranged
from bridge.signing import SigningKeyError, SigningSession, load_key
from guidance import argtypes
from guidance.argtypes import json_safe
from guidance.config import ConfigError
from sim_vehicle.camera_pose import CameraCore, FrameOut

log = logging.getLogger("camera-node")

EXIT_BAD_INPUT = 2
SYSID = 1
HEARTBEAT_PERIOD_S = 1.0            # wall seconds (a liveness signal, as the daemon's)
REQUEST_RETRY_S = 5.0               # wall seconds between stream requests while streams lack
STREAM_FRESH_S = 3.0                # wall seconds: a stream heard within it is flowing
ORIGIN_REQUESTS = 5
STREAM_RATES_HZ = {"ATTITUDE": 20.0, "LOCAL_POSITION_NED": 10.0, "GLOBAL_POSITION_INT": 10.0}
MSG_ID_GPS_GLOBAL_ORIGIN = 49       # common.xml; bridge.codec has no decoder for it yet


@dataclass
class ShellCounters:
    rejected_fields: dict = field(default_factory=dict)
    foreign_component: int = 0
    requests_sent: int = 0
    acks: dict = field(default_factory=dict)


class CameraNode:
    """The loop: receive telemetry with a deadline, decode, step the core, encode, send."""

    def __init__(self, cfg, seed: int, pose_url: str, to_url: str, *,
                 duration_s: float | None = None, cue_out: str | None = None,
                 signing_key: bytes | None = None, system_id: int = SYSID,
                 clock=time.monotonic):
        # here, not at the top: main() sets MAVLINK20 first, and pymavlink.mavutil (which
        # bridge.link imports) picks its default dialect from it when first imported
        from bridge.link import Link

        session = None if signing_key is None else SigningSession(signing_key)

        def signing():          # one signing state for both links (bridge.signing)
            return None if session is None else session.signing()

        self.core = CameraCore(cfg, seed, duration_s)
        self.core.warm_up()
        self.clock = clock
        self.cue_out = cue_out
        self.cue_written = False
        self.counters = ShellCounters()
        self.origin: dict | None = None
        camera = codec.MAV_COMP_ID_CAMERA
        self.system_id = system_id
        self.pose = Link(pose_url, source_system=system_id, source_component=camera,
                         target_system=system_id, signing=signing(), clock=clock)
        try:
            self.to = Link(to_url, source_system=system_id, source_component=camera,
                           signing=signing(), clock=clock)
        except Exception:
            self.pose.close()
            raise
        self._stop = False
        self._heard_vehicle = False
        self._next_hb = clock()
        self._next_request: float | None = None
        self._origin_requests = 0
        self._lacking: list[str] = []
        self._stream_wall: dict[str, float] = {}
        self._next_drain = clock()
        self.started_wall = clock()
        self.first_frame_wall: float | None = None

    def stop(self) -> None:
        self._stop = True

    def run(self, until=None) -> None:
        """Loop until the duration is flown, ``stop()``, or ``until()`` returns True."""
        while not self._stop and not self.core.done and not (until is not None and until()):
            self.step(min(self.clock() + 0.05, self._next_hb))

    def step(self, deadline_s: float) -> list[FrameOut]:
        """One turn: a message (or the deadline), the frames it decides, the housekeeping."""
        msg = self.pose.recv(deadline_s)
        if msg is not None:
            self._handle(msg)
        frames = self.core.poll()
        for f in frames:
            self._send_frame(f)
        self._service()
        return frames

    def _handle(self, msg) -> None:
        if msg.get_srcComponent() != codec.MAV_COMP_ID_AUTOPILOT1:
            self.counters.foreign_component += 1     # e.g. the sim-vehicle's own camera
            return
        mtype = msg.get_type()
        self._heard_vehicle = True
        try:
            if mtype == "GPS_GLOBAL_ORIGIN":
                self.origin = _decode_gps_global_origin(msg)
                return
            value = codec.decode(msg)
            if value is None:
                return
            if mtype == "HOME_POSITION" and self.origin is None:
                self.origin = {"source": "HOME_POSITION", "lat_deg": value.lat_deg,
                               "lon_deg": value.lon_deg, "alt_amsl_m": value.alt_amsl_m}
            elif mtype == "COMMAND_ACK":
                key = f"{value.command}:{value.result}"
                self.counters.acks[key] = self.counters.acks.get(key, 0) + 1
            self.core.feed(value)
        except FieldError as e:
            d = self.counters.rejected_fields
            d[mtype] = n = d.get(mtype, 0) + 1
            if n <= 3 or n % 100 == 0:
                log.info("rejected %s (%d so far): %s", mtype, n, e)
            return
        self._stream_wall[mtype] = self.clock()
        if not self.cue_written and self.cue_out and self.core.placed_s is not None:
            _save_atomic(self.core.prior(), self.cue_out)
            self.cue_written = True
            log.info("cue written to %s", self.cue_out)

    def _send_frame(self, f: FrameOut) -> None:
        p = f.pose
        for m in detections.encode_frame(f.frame, f.frame_seq, p.north_m, p.east_m, p.height_m,
                                         p.roll_rad, p.pitch_rad, p.yaw_rad):
            self.to.send(m)
        if self.first_frame_wall is None:
            self.first_frame_wall = self.clock()

    def _service(self) -> None:
        now = self.clock()
        if now >= self._next_hb:
            hb = codec.encode_heartbeat(codec.MAV_TYPE_CAMERA, codec.MAV_AUTOPILOT_INVALID, 0, 0)
            self.to.send(hb)
            if self.pose.peer_known:
                self.pose.send(hb)
            self._next_hb = now + HEARTBEAT_PERIOD_S
        if self._heard_vehicle and self.pose.peer_known and (
                self._next_request is None or now >= self._next_request):
            self._request(now)
        if now >= self._next_drain:                    # the daemon's heartbeats: not ours
            while self.to.recv(now) is not None:
                pass
            self._next_drain = now + 0.2

    def _request(self, now: float) -> None:
        """Ask for the streams (again, while one is missing) and the origin (a few times)."""
        lacking = [n for n in STREAM_RATES_HZ
                   if now - self._stream_wall.get(n, -math.inf) > STREAM_FRESH_S]
        first = self._next_request is None
        self._next_request = now + REQUEST_RETRY_S
        msgs = []
        for name in (STREAM_RATES_HZ if first else lacking):
            msgs.append(codec.encode_set_message_interval(self.system_id,
                                                          codec.MAV_COMP_ID_AUTOPILOT1,
                                                          codec.MSG_ID[name],
                                                          STREAM_RATES_HZ[name]))
        if self.origin is None and self._origin_requests < ORIGIN_REQUESTS:
            self._origin_requests += 1
            for msg_id in (MSG_ID_GPS_GLOBAL_ORIGIN, codec.MSG_ID["HOME_POSITION"]):
                msgs.append(codec.encode_request_message(self.system_id,
                                                         codec.MAV_COMP_ID_AUTOPILOT1, msg_id))
        if lacking and not first and lacking != self._lacking:
            log.info("no %s from the vehicle: asking (every %g s while it lacks)",
                     ", ".join(lacking), REQUEST_RETRY_S)
        self._lacking = lacking
        for m in msgs:
            self.pose.send(m)
        self.counters.requests_sent += len(msgs)

    def record(self) -> dict:
        s = self.core.summary()
        c = self.counters
        s.update({
            "origin": self.origin, "rejected_fields": c.rejected_fields,
            "foreign_component": c.foreign_component, "requests_sent": c.requests_sent,
            "acks": c.acks, "cue_written": self.cue_written,
            "flying_wall_s": None if self.first_frame_wall is None
            else self.clock() - self.first_frame_wall,
            "links": {"pose": self.pose.counters.snapshot(), "to": self.to.counters.snapshot()},
        })
        return {"summary": s, **self.core.record}

    def write_record(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(json_safe(self.record())))

    def close(self) -> None:
        self.pose.close()
        self.to.close()


def _decode_gps_global_origin(msg) -> dict:
    """GPS_GLOBAL_ORIGIN (49): latitude/longitude degE7, altitude mm AMSL. (To move into
    ``bridge.codec`` as ``decode_gps_global_origin``.)"""
    mt = "GPS_GLOBAL_ORIGIN"
    lat, lon = msg.latitude * 1e-7, msg.longitude * 1e-7          # degE7 -> deg
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise FieldError(mt, "latitude/longitude", (msg.latitude, msg.longitude), "off the globe")
    alt = ranged(mt, "altitude", msg.altitude * 1e-3, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M)  # mm -> m
    return {"source": mt, "lat_deg": lat, "lon_deg": lon, "alt_amsl_m": alt}


def _save_atomic(prior, path: str) -> None:
    """Write the cue beside its final name, then rename: a launcher polling for the file
    never reads half of it."""
    tmp = Path(f"{path}.tmp{os.getpid()}")
    prior.save(tmp)
    os.replace(tmp, path)


# ---- the command ------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argtypes.mavlink_parser(
        "camera-node", "Simulated ground targets and a body-fixed downward camera on any "
                       "vehicle: pose from its telemetry, DETECTION_FRAME/DETECTION to the daemon.",
        {"--pose": "the vehicle's telemetry, e.g. tcp:127.0.0.1:5763 (ArduPlane SITL SERIAL2) "
                   "or udpin:127.0.0.1:14030",
         "--to": "where the frames go, e.g. udpout:127.0.0.1:14600 (the daemon's camera link)"})
    argtypes.add_config(p, "scenario, camera, planner.step_s", old_name=True)
    argtypes.add_seed(p)
    argtypes.add_signing_key(p)
    argtypes.add_outputs(p, {
        "--cue-out": "write the initial tracks (the daemon's --cue) once the targets are placed",
        "--record": "write the truth and the frames as JSON at the end"})
    p.add_argument("--duration", type=argtypes.duration_s, metavar="S",
                   help="vehicle seconds after the first frame, then exit (default: until "
                        "stopped)")
    p.add_argument("--system", type=argtypes.system_id, default=SYSID, metavar="N",
                   help="the vehicle's MAVLink system id, which the camera is a component of "
                        f"(default {SYSID})")
    return p


def main(argv: list[str] | None = None) -> int:
    args = argtypes.mavlink_program_args(build_parser(), argv)
    if args is None:
        return EXIT_BAD_INPUT

    from bridge.link import LinkError  # after MAVLINK20: see CameraNode.__init__

    try:
        cfg = argtypes.configuration(args)
        key = load_key(args.signing_key) if args.signing_key else None
        node = CameraNode(cfg, args.seed, args.pose, args.to, duration_s=args.duration,
                          system_id=args.system,
                          cue_out=args.cue_out, signing_key=key)
    except (ConfigError, SigningKeyError, LinkError, ValueError) as e:
        print(f"camera-node: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT

    def _stop(signum, frame):
        node.stop()

    signal.signal(signal.SIGTERM, _stop)
    code = 0
    log.info("camera: pose from %s, frames to %s, seed %d", args.pose, args.to, args.seed)
    try:
        node.run()
    except KeyboardInterrupt:
        log.info("interrupted")
        code = 130
    finally:
        if args.record:
            node.write_record(args.record)
        s = node.core.summary()
        log.info("stopped at t=%s s: %d frames, observed %s %%, %d skipped (stale)",
                 "?" if s["t_s"] is None else f"{s['t_s']:.2f}", s["frames"],
                 ", ".join(f"{p:.0f}" for p in s["observed_pct"]), s["skipped_stale"])
        node.close()
    return code


if __name__ == "__main__":
    sys.exit(main())
