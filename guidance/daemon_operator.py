"""The daemon's side of the operator (issue 13): the I/O around ``guidance.operator``.

``Desk`` is fed by the daemon (``guidance.daemon``): the mission's start, each frame the
tracker took, the commands addressed to the daemon and the schedule's service; it sends the
map messages (``publish``), STATUSTEXT and COMMAND_ACK on the vehicle's link, and tells the
daemon where to loiter (``loiter_ne_m``) and when to let go of the vehicle (the handover's
``release``).

Commands: MAV_CMD_DO_SET_ROI_LOCATION and MAV_CMD_DO_SET_ROI_NONE addressed to our system and
to our component (191) or to all of them (0), from any system (a ground station, routed by the
vehicle): each answered with COMMAND_ACK to its sender (only when addressed to us, 191: a
broadcast is the autopilot's to answer) and a STATUSTEXT. A ROI (``guidance.operator``'s
rule) sets a track there and, if the daemon had let go of the vehicle, asks for its control
mode again; ROI NONE stops tracking: the vehicle goes to the autopilot's own loiter. Other
commands to us: MAV_RESULT_UNSUPPORTED.

Lost: each track's change is a STATUSTEXT (warning when lost, info when reacquired) and an
event in the record. When every track is lost, ``lost.action``: ``search`` nothing more;
``loiter`` plans an orbit about the primary track's estimate at that moment until a track is
reacquired; ``rtl`` / ``hand_back`` ask the autopilot for RTL / its loiter and let go.
"""

from __future__ import annotations

import logging
import math

from bridge import codec, fields, profiles
from bridge.map_messages import ROI_COMMANDS, decode_roi
from guidance.cue import Prior
from guidance.handover import RELEASED
from guidance.operator import (
    LOST,
    MapPublisher,
    TrackWatch,
    position_sigma_m,
    roi_belief,
    roi_track,
    track_fixes,
)

log = logging.getLogger("guidance")

OWN_MODE = {"rtl": "rtl", "hand_back": "loiter"}      # lost.action -> the autopilot's mode
CHECK_EVERY_S = 0.1       # vehicle seconds between looks (the daemon serves many times that)


class Desk:
    def __init__(self, daemon):
        self.d = daemon
        self.cfg = daemon.cfg
        self.watch: TrackWatch | None = None
        self.publisher = MapPublisher.from_config(self.cfg.publish, daemon.profile.name)
        pub = self.cfg.publish
        if pub.enabled and pub.tracks_hz > 0.0 and self.publisher.tracks_hz == 0.0:
            log.info("tracks not sent as ADSB_VEHICLE to PX4: its traffic check takes them for "
                     "aircraft (publish.adsb_on_px4: true sends them)")
        self.tracking = True                 # False after a ROI NONE, until the next ROI
        self.loiter_ne_m: tuple[float, float] | None = None
        self.acted = False                   # the lost action of this loss is taken
        self._next_check_s = -math.inf
        self.counts = {"roi": 0, "roi_none": 0, "roi_refused": 0, "lost": 0,
                       "reacquired": 0, "published": 0}

    # ---- fed by the daemon --------------------------------------------------------------
    def on_start(self, t_s: float) -> None:
        self.watch = TrackWatch(self.cfg.lost, self.d.ctl.tracker.n_tracks, t_s)

    def after_frame(self, t_s: float) -> None:
        if self.watch is not None:
            self.watch.on_counts(t_s, self.d.ctl.tracker.stats.detections_per_track)

    def on_command(self, msg) -> bool:
        """A COMMAND_LONG / COMMAND_INT: True if it was addressed to the daemon (handled)."""
        own = self.d.link.source_system, self.d.link.source_component
        if msg.target_system != own[0] or msg.target_component not in (0, own[1]):
            return False
        to_us = msg.target_component == own[1]
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.command not in ROI_COMMANDS:
            if to_us:
                self._ack(msg.command, codec.MAV_RESULT_UNSUPPORTED, src)
            return to_us
        try:
            roi = decode_roi(codec.decode(msg))
        except fields.FieldError as e:
            self.counts["roi_refused"] += 1
            self._say(codec.MAV_SEVERITY_WARNING, f"ROI refused: {e.field} {e.why}"[:50])
            if to_us:
                self._ack(msg.command, codec.MAV_RESULT_DENIED, src)
            return True
        now = self.d.clock.now_s
        if roi.location:
            self._roi_at(roi.lat_deg, roi.lon_deg, now)
        else:
            self._roi_none(now)
        if to_us:
            self._ack(msg.command, codec.MAV_RESULT_ACCEPTED, src)
        return True

    def service(self, now_s: float) -> None:
        """The lost rule and the map messages at ``now_s`` (the mission has started), every
        ``CHECK_EVERY_S`` of vehicle time at most."""
        if self.watch is None or now_s < self._next_check_s:
            return
        self._next_check_s = now_s + CHECK_EVERY_S
        means, covs = self.d.ctl.estimate(now_s)
        for i, change in self.watch.check(now_s, covs):
            self.counts[change] += 1
            sd = position_sigma_m(covs[i])
            if change == LOST:
                self._say(codec.MAV_SEVERITY_WARNING, f"track {i + 1} lost (sd {sd:.0f} m)")
            else:
                self._say(codec.MAV_SEVERITY_INFO, f"track {i + 1} reacquired (sd {sd:.0f} m)")
            self.d._event(now_s, f"track {i + 1} {change}", track=i, change=change)
        if self.watch.all_lost and self.tracking and not self.acted:
            self.acted = True
            self._lost_action(now_s, means)
        elif not self.watch.all_lost and self.acted:
            self.acted = False
            if self.loiter_ne_m is not None:
                self.loiter_ne_m = None
                log.info("t=%.2f s: a track is back: planning again", now_s)
        self._publish(now_s, means, covs)

    # ---- what it does -------------------------------------------------------------------
    def _lost_action(self, now_s: float, means) -> None:
        action = self.cfg.lost.action
        if action == "search":
            return
        if action == "loiter":
            p = means[self.watch.primary()]
            self.loiter_ne_m = (float(p[0]), float(p[1]))
            self._say(codec.MAV_SEVERITY_WARNING, "all tracks lost: loitering at the last "
                      "estimate")
            self.d._event(now_s, "lost: loiter")
            return
        if self.d.handover.state != RELEASED:     # let go once: it is not ours any more
            self._let_go(now_s, OWN_MODE[action], "all tracks lost")

    def _let_go(self, now_s: float, mode: str, why: str) -> None:
        d = self.d
        name = profiles.OWN_MODE_NAME[(d.profile.name, mode)]
        self._say(codec.MAV_SEVERITY_WARNING, f"{why}: {name}")
        d._event(now_s, f"{why}: {name}")
        d.handover.release()
        st = d.settings
        d._send_long(d.profile.set_own_mode(st.target_system, st.target_component, mode))

    def _roi_at(self, lat_deg: float, lon_deg: float, now_s: float | None) -> None:
        d, sc = self.d, self.cfg.scenario
        north, east, _ = d.vehicle.geo_origin().to_ned(lat_deg, lon_deg, 0.0)
        mean, cov = roi_belief(north, east, self.cfg.roi.sigma_m, sc.init_vel_var_m2_s2)
        ctl = d.ctl
        if ctl.started:
            tr = ctl.tracker
            i = roi_track(*tr.predicted(tr.t_s), north, east, tr.gate_d2)
            tr.set_track(i, mean, cov)
            if self.watch is not None:
                self.watch.restart(i, tr.t_s)
        else:                                   # before the mission: the cue it starts from
            means, covs = ctl.prior.means.copy(), ctl.prior.covs.copy()
            i = roi_track(means, covs, north, east, math.inf)
            means[i], covs[i] = mean, cov
            ctl.set_prior(Prior(means, covs, ctl.prior.t_s))
        self.counts["roi"] += 1
        self.tracking, self.loiter_ne_m, self.acted = True, None, False
        self._say(codec.MAV_SEVERITY_INFO, f"ROI: track {i + 1} at {north:.0f} N {east:.0f} E m")
        d._event(now_s, f"roi: track {i + 1}", track=i, roi_ne_m=[north, east])
        if now_s is not None:
            d.handover.resume(now_s)

    def _roi_none(self, now_s: float | None) -> None:
        self.counts["roi_none"] += 1
        self.loiter_ne_m = None
        if self.tracking and now_s is not None:
            self._let_go(now_s, "loiter", "ROI none")
        self.tracking = False

    def _publish(self, now_s: float, means, covs) -> None:
        geo, tracks = self.publisher.due(now_s)
        if not (geo or tracks):
            return
        v = self.d.vehicle
        s, h = v.latest, v.height_m(now_s)
        cam = None if s is None or h is None else (s.north_m, s.east_m, -h)
        fixes = track_fixes(means, covs, v.geo_origin(), cam, self.watch, now_s)
        for msg in MapPublisher.messages(fixes, self.watch, geo, tracks, self.tracking):
            if self.d.link.send(msg):
                self.counts["published"] += 1

    def _say(self, severity: int, text: str) -> None:
        (log.warning if severity <= codec.MAV_SEVERITY_WARNING else log.info)("%s", text)
        self.d.link.send(codec.encode_statustext(severity, text[:50]))

    def _ack(self, command: int, result: int, src: tuple[int, int]) -> None:
        self.d.link.send(codec.encode_command_ack(command, result, target_system=src[0],
                                                  target_component=src[1]))

    def status(self) -> str:
        """For the daemon's status line: lost tracks and what is being done about it."""
        if self.watch is None:
            return ""
        lost = [str(i + 1) for i, x in enumerate(self.watch.lost) if x]
        what = "tracking stopped" if not self.tracking else \
            "loitering" if self.loiter_ne_m is not None else ""
        return ", ".join(x for x in (f"lost {'/'.join(lost)}" if lost else "", what) if x)
