"""Launchers that put a real SITL autopilot in the air for the daemon: ArduPlane and PX4 SIH.

Each launcher runs the autopilot's own SITL binary as an external program (never imported or
vendored: ArduPilot is GPL-3.0) in a scratch working directory, in its own process group, with
ports shifted by an instance number so several can run side by side. A ``GcsSession``
(``gcs.py``) on the autopilot's ground-station link takes it off and records a telemetry trace;
the daemon then connects to ``daemon_url`` and a camera process to ``pose_url``:

    with ArduPlaneSitl(binary, defaults_parm, workdir, instance=1) as plane:
        plane.takeoff(altitude_m=200)
        run_daemon(plane.daemon_url)      # e.g. guidance.daemon_cli --mavlink <url>
        plane.rtl()

``SitlVehicle`` is the interface both share (start, takeoff, rtl, set_mode, pause/resume,
stop, the URLs and ports). Errors are ``SitlVehicleError`` with a sentence a user can act on;
``VehicleTimeout`` is a wait that ran out (of vehicle time, or of its wall-clock backstop).
"""

from guidance.sitl_vehicles.gcs import CommandRefused, GcsSession, VehicleState
from guidance.sitl_vehicles.launcher import (
    SitlBinaryMissing,
    SitlVehicle,
    SitlVehicleError,
    VehicleTimeout,
    require_file,
    tcp_listening,
    tcp_port_free,
    udp_port_free,
)

__all__ = ["SitlVehicleError", "VehicleTimeout", "SitlBinaryMissing", "SitlVehicle",
           "GcsSession", "VehicleState", "CommandRefused", "require_file", "tcp_port_free",
           "udp_port_free", "tcp_listening"]
