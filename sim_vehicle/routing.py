"""Where a message heard on one of the sim vehicle's links goes: ArduPilot's MAVLink routing.

As ``GCS_MAVLink/MAVLink_routing.cpp`` does it, the vehicle learns on which link each
(system, component) was heard, and for every message it receives decides whether it handles the
message itself (``Route.local``) and on which other links it sends the frame on as it came
(``Route.forward``: the sender's ids, sequence, payload and signature unchanged, never back on
the link it came in on):

- a message with no target, or with target system 0: handled, and sent on every other link;
- to our system and component 0: handled, and sent on the links where a component of our
  system was heard (a companion computer: the guidance daemon, 191);
- to our system and one of our components (the autopilot 1, the camera 100): handled, not
  forwarded;
- to another component of our system, or to another system: sent only on the links where
  that component (for our system) or that system (for another) was heard, not handled; heard
  on no link, it is dropped and counted (``unroutable``). ArduPilot would handle such a message
  itself (its rule 1e); the sim does not, so it never acknowledges a command meant for the
  daemon;
- HEARTBEAT: handled, and sent on every other link but those where its sender was heard;
  RADIO_STATUS and RADIO: handled, never forwarded; frames with our own ids (looped back):
  handled, neither learned nor forwarded.

Where the sim differs from ArduPilot, and why: a broadcast goes on every other link, also one
where nothing was heard yet (a ground station on a ``udpout`` output that only listens still
sees the daemon), where ArduPilot sends only on links with a learned route. ADSB_VEHICLE is
forwarded like any broadcast, as ArduPlane SITL (ADS-B off, its default) forwarded the
daemon's tracks to its ground-station link in the autopilot suite. Frames from system 0 are
dropped and counted (``bad_source``); at most ``MAX_ROUTES`` routes are learned
(``routes_full`` counts the senders past that), so a flood of forged ids cannot grow the table.

Pure: links are indices, the messages' sources, types and targets plain values.
"""

from __future__ import annotations

from dataclasses import dataclass

MAX_ROUTES = 64
NOT_FORWARDED = ("RADIO_STATUS", "RADIO")


@dataclass(frozen=True)
class Route:
    local: bool                     # the vehicle handles the message
    forward: tuple[int, ...] = ()   # the links it is sent on as it came


@dataclass
class RoutingCounters:
    forwarded: int = 0      # messages sent on at least one other link
    unroutable: int = 0     # for a component or system heard on no link: dropped
    bad_source: int = 0     # from system 0: dropped
    routes_full: int = 0    # senders not learned: the table was full


def targets(msg) -> tuple[int | None, int | None]:
    """A message's target system and component, None for a field it does not have."""
    return getattr(msg, "target_system", None), getattr(msg, "target_component", None)


class Router:
    """The routing table of a vehicle with ``n_links`` links: system ``system_id``, its
    components ``components`` (the first is the autopilot, whose ids it sends with)."""

    def __init__(self, n_links: int, system_id: int = 1, components: tuple[int, ...] = (1, 100)):
        if n_links < 1:
            raise ValueError(f"a router needs at least one link, got {n_links}")
        self.n_links = n_links
        self.system_id = system_id
        self.components = components
        self.routes: dict[tuple[int, int], set[int]] = {}   # (system, component) -> links
        self.counters = RoutingCounters()

    def learn(self, link: int, src: tuple[int, int]) -> None:
        links = self.routes.get(src)
        if links is not None:
            links.add(link)
        elif len(self.routes) < MAX_ROUTES:
            self.routes[src] = {link}
        else:
            self.counters.routes_full += 1

    def heard_on(self, link: int) -> bool:
        """True once any sender was learned on ``link``."""
        return any(link in links for links in self.routes.values())

    def route(self, link: int, src: tuple[int, int], mtype: str,
              target_system: int | None = None, target_component: int | None = None) -> Route:
        """What to do with a ``mtype`` from ``src`` heard on ``link`` (see the module)."""
        if src[0] == 0:
            self.counters.bad_source += 1
            return Route(False)
        if src == (self.system_id, self.components[0]):
            return Route(True)                     # our own frames, looped back
        self.learn(link, src)
        if mtype in NOT_FORWARDED:
            return Route(True)
        if mtype == "HEARTBEAT":
            heard = self.routes.get(src, set())
            return self._out(True, [i for i in range(self.n_links)
                                    if i != link and i not in heard])
        ts = -1 if target_system is None else target_system
        tc = -1 if target_component is None else target_component
        any_system = ts in (0, -1)
        any_component = tc in (0, -1)
        ours = any_system or ts == self.system_id
        local = ours and (any_component or tc in self.components)
        if local and not any_system and not any_component:
            return Route(True)                     # for us alone
        if any_system:
            out = [i for i in range(self.n_links) if i != link]
        else:
            out = sorted({i for (s, c), links in self.routes.items() for i in links
                          if s == ts and (any_component or c == tc or not ours)} - {link})
        if not local and not out:
            self.counters.unroutable += 1
        return self._out(local, out)

    def _out(self, local: bool, out: list[int]) -> Route:
        if out:
            self.counters.forwarded += 1
        return Route(local, tuple(out))
