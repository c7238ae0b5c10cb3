"""MAVLink 2 message signing: a 32-byte secret key from a file or from a passphrase.

    key = the file's 32 bytes (raw), or its 64 hex characters, or SHA-256(passphrase)

(SHA-256 of a passphrase is how MAVProxy's `signing setup` and QGroundControl derive a key.)
The signature's timestamp is wall-clock time in 10 us units since 2015-01-01, as the MAVLink 2
signing specification counts it: a receiver accepts a new stream only if its timestamp is at
most a minute behind its own clock, so it cannot be the simulated time.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from sim.errors import TellsimError

MAVLINK_SIGNING_EPOCH_UNIX_S = 1420070400.0  # 2015-01-01 00:00 UTC


def key_from_passphrase(passphrase: str) -> bytes:
    if not passphrase:
        raise TellsimError("--signing-passphrase must not be empty")
    return hashlib.sha256(passphrase.encode()).digest()


def key_from_file(path: Path) -> bytes:
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"signing key file not found: {path}")
    data = path.read_bytes().strip()
    if len(data) == 32:
        return data
    try:
        key = bytes.fromhex(data.decode())
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != 32:
        raise TellsimError(f"{path}: a signing key is 32 raw bytes or 64 hex characters")
    return key


def enable(link_mav, key: bytes, unix_time_s: float | None = None, link_id: int = 0) -> None:
    """Sign everything this pymavlink MAVLink object sends from now on (timestamps from now)."""
    import time

    unix_time_s = time.time() if unix_time_s is None else unix_time_s
    link_mav.signing.secret_key = key
    link_mav.signing.sign_outgoing = True
    link_mav.signing.link_id = link_id
    link_mav.signing.timestamp = int((unix_time_s - MAVLINK_SIGNING_EPOCH_UNIX_S) * 1e5)
