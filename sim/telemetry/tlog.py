"""The .tlog format: each packet preceded by its time as an 8-byte big-endian count of
microseconds since the Unix epoch (what MAVProxy and Mission Planner write and read)."""

from __future__ import annotations

import struct
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

from sim.errors import TellsimError
from sim.telemetry.messages import EPOCH_UNIX_S


def packer(system_id: int = 1, component_id: int = 1) -> mav.MAVLink:
    link = mav.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    link.robust_parsing = True
    return link


def write_tlog(
    path: Path, messages, system_id: int = 1, component_id: int = 1, signing_key: bytes | None = None
) -> int:
    """Write [(sim time s, message)] as a tlog (signed if a key is given); returns the packets."""
    link = packer(system_id, component_id)
    if signing_key is not None:
        from sim.telemetry.signing import enable

        enable(link, signing_key)
    n = 0
    with Path(path).open("wb") as handle:
        for ts, message in messages:
            handle.write(struct.pack(">Q", int((EPOCH_UNIX_S + ts) * 1e6)))
            handle.write(message.pack(link))
            n += 1
    return n


def read_tlog(path: Path) -> list[tuple[float, object]]:
    """[(unix time s, message)] from a tlog; a clear error if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"tlog not found: {path}")
    data = path.read_bytes()
    link = packer()
    out = []
    i = 0
    while i + 8 < len(data):
        stamp = struct.unpack(">Q", data[i : i + 8])[0]
        i += 8
        start = i
        if data[i] not in (0xFD, 0xFE):
            raise TellsimError(f"{path}: not a MAVLink tlog (no packet start at byte {start})")
        if i + 3 > len(data):
            raise TellsimError(f"{path}: truncated at byte {start}, after {len(out)} messages")
        length = data[i + 1] + (12 if data[i] == 0xFD else 8)
        if data[i] == 0xFD and data[i + 2] & 0x01:
            length += 13  # signature
        packet = data[i : i + length]
        if len(packet) < length:
            raise TellsimError(
                f"{path}: truncated at byte {start} (a packet of {length} bytes has {len(packet)}), "
                f"after {len(out)} messages"
            )
        i += length
        try:
            messages = link.parse_buffer(packet) or []
        except Exception as exc:  # noqa: BLE001 - pymavlink raises its own types
            raise TellsimError(f"{path}: unreadable packet at byte {start} ({exc})") from None
        out.extend((stamp / 1e6, m) for m in messages)
    if i < len(data):
        raise TellsimError(f"{path}: truncated at byte {i} (a torn last record), after {len(out)} messages")
    return out
