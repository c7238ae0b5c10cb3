"""Streaming telemetry to a ground station, paced in simulation time, without ever breaking the run.

Connection strings are pymavlink's: udpout:HOST:PORT, udpin:HOST:PORT, udp:HOST:PORT,
tcp:HOST:PORT, tcpin:HOST:PORT, or a serial device (/dev/ttyUSB0[,BAUD], COM3). A send that
fails (no listener, a refused port, a full buffer) is counted and skipped; what arrives is read
without blocking and the usual requests are answered (parameter list: one read-only parameter;
mission list: empty; commands: unsupported), so a ground station settles down.

During a flight the loop's observer (sim.telemetry.live) sends each message as the simulation
produces it; nothing the link does reaches back into the flight (`summary.json` is the same with
or without streaming), and pacing only makes the run take real time.
"""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from sim.errors import TellsimError

_NETWORK = re.compile(r"^(udpout|udpin|udp|tcp|tcpin):[^:\s]+:\d{1,5}$")
_SERIAL = re.compile(r"^(/dev/[\w./-]+|COM\d+)(,\d+)?$")


def check_connection(text: str) -> str:
    if _NETWORK.match(text):
        port = int(text.rsplit(":", 1)[1])
        if not 0 < port < 65536:
            raise TellsimError(f"--mavlink {text!r}: port must be 1..65535")
        return text
    if _SERIAL.match(text):
        return text
    raise TellsimError(
        f"--mavlink {text!r}: expected udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, "
        "tcpin:HOST:PORT or a serial device like /dev/ttyUSB0,57600"
    )


@dataclass
class StreamReport:
    sent: int = 0
    failed: int = 0
    answered: int = 0
    connected: bool = True
    error: str = ""


class Streamer:
    """An open link: send(ts, message) paces to `speed` x real time (None: unpaced) from the first
    message's time, counts failures instead of raising, and answers requests without blocking."""

    def __init__(
        self,
        connection: str,
        speed: float | None = 1.0,
        system_id: int = 1,
        component_id: int = 1,
        signing_key: bytes | None = None,
        clock=time.monotonic,
        sleep=time.sleep,
        first_time_s: float = 0.0,
    ):
        self.report = StreamReport()
        self.speed, self.clock, self.sleep = speed, clock, sleep
        self._t_first: float | None = None
        self._wall_first = 0.0
        # MAVLink 2 from the start: a link opened as MAVLink 1 switches itself to 2 on the first MAVLink 2
        # packet it receives (a ground station's heartbeat) by making a new parser, which drops the
        # signing set up on the old one; every later message would go out unsigned
        os.environ.setdefault("MAVLINK20", "1")
        try:
            self.link = mavutil.mavlink_connection(
                check_connection(connection),
                source_system=system_id,
                source_component=component_id,
                dialect="common",
                autoreconnect=False,
            )
        except TellsimError:
            raise
        except Exception as exc:  # noqa: BLE001 - a refused TCP port must not break the run
            self.link = None
            self.report.connected, self.report.error = False, f"{type(exc).__name__}: {exc}"
            return
        if signing_key is not None:
            from sim.telemetry.signing import enable

            enable(self.link.mav, signing_key)

    def send(self, ts: float, message) -> None:
        if self.link is None:
            return
        if self._t_first is None:
            self._t_first, self._wall_first = ts, self.clock()
        if self.speed is not None:
            delay = self._wall_first + (ts - self._t_first) / self.speed - self.clock()
            if delay > 0:
                self.sleep(delay)
        try:
            self.link.mav.send(message)
            self.report.sent += 1
        except OSError:
            self.report.failed += 1
        self.report.answered += _answer(self.link)

    def close(self) -> StreamReport:
        if self.link is not None:
            try:
                self.link.close()
            except Exception:  # noqa: BLE001
                pass
        return self.report


def stream(
    messages,
    connection: str,
    speed: float | None = 1.0,
    system_id: int = 1,
    component_id: int = 1,
    clock=time.monotonic,
    sleep=time.sleep,
    signing_key: bytes | None = None,
) -> StreamReport:
    """Send [(sim time s, message)] paced at `speed` x real time (None: as fast as possible),
    signed with `signing_key` (MAVLink 2 signing) if given."""
    streamer = Streamer(
        connection, speed, system_id, component_id, signing_key, clock, sleep, messages[0][0] if messages else 0.0
    )
    for ts, message in messages:
        streamer.send(ts, message)
    return streamer.close()


def _answer(link) -> int:
    answered = 0
    for _ in range(8):
        try:
            msg = link.recv_msg()
        except Exception:  # noqa: BLE001 - garbage on the link is ignored
            return answered
        if msg is None:
            return answered
        kind = msg.get_type()
        try:
            if kind == "PARAM_REQUEST_LIST":
                link.mav.param_value_send(b"TELLSIM", 1.0, mav.MAV_PARAM_TYPE_REAL32, 1, 0)
            elif kind == "MISSION_REQUEST_LIST":
                link.mav.mission_count_send(msg.get_srcSystem(), msg.get_srcComponent(), 0)
            elif kind == "COMMAND_LONG":
                link.mav.command_ack_send(msg.command, mav.MAV_RESULT_UNSUPPORTED)
            else:
                continue
            answered += 1
        except OSError:
            pass
    return answered
