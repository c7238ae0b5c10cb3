"""Streaming telemetry to a ground station, paced in simulation time, without ever breaking the run.

Connection strings are pymavlink's: udpout:HOST:PORT, udpin:HOST:PORT, udp:HOST:PORT,
tcp:HOST:PORT, tcpin:HOST:PORT, or a serial device (/dev/ttyUSB0[,BAUD], COM3). A send that
fails (no listener, a refused port, a full buffer) is counted and skipped; what arrives is read
without blocking and the usual requests are answered (parameter list: one read-only parameter;
mission list: empty; commands: unsupported), so a ground station settles down.

The flight is simulated first and then streamed in order, so a slow or absent listener cannot
change it (`summary.json` is the same with or without streaming).
"""

from __future__ import annotations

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
    raise TellsimError(f"--mavlink {text!r}: expected udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, "
                       "tcpin:HOST:PORT or a serial device like /dev/ttyUSB0,57600")


@dataclass
class StreamReport:
    sent: int = 0
    failed: int = 0
    answered: int = 0
    connected: bool = True
    error: str = ""


def stream(messages, connection: str, speed: float | None = 1.0, system_id: int = 1, component_id: int = 1,
           clock=time.monotonic, sleep=time.sleep, signing_key: bytes | None = None) -> StreamReport:
    """Send [(sim time s, message)] paced at `speed` x real time (None: as fast as possible),
    signed with `signing_key` (MAVLink 2 signing) if given."""
    report = StreamReport()
    try:
        link = mavutil.mavlink_connection(check_connection(connection), source_system=system_id,
                                          source_component=component_id, dialect="common", autoreconnect=False)
    except TellsimError:
        raise
    except Exception as exc:  # noqa: BLE001 - a refused TCP port must not break the run
        report.connected, report.error = False, f"{type(exc).__name__}: {exc}"
        return report
    if signing_key is not None:
        from sim.telemetry.messages import EPOCH_UNIX_S
        from sim.telemetry.signing import enable

        enable(link.mav, signing_key, EPOCH_UNIX_S + (messages[0][0] if messages else 0.0))
    try:
        start_wall = clock()
        t_first = messages[0][0] if messages else 0.0
        for ts, message in messages:
            if speed is not None:
                delay = start_wall + (ts - t_first) / speed - clock()
                if delay > 0:
                    sleep(delay)
            try:
                link.mav.send(message)
                report.sent += 1
            except OSError:
                report.failed += 1
            report.answered += _answer(link)
    finally:
        try:
            link.close()
        except Exception:  # noqa: BLE001
            pass
    return report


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
