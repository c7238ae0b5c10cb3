"""MAVLink telemetry: what is sent, the tlog, streaming that never changes the flight."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from sim.errors import TellsimError
from sim.results import read_columns_csv
from sim.telemetry.link import check_connection, stream
from sim.telemetry.live import FINAL_REPEATS, LANDED_BEACON_S
from sim.telemetry.tlog import read_tlog
from tests.conftest import REPO


@pytest.fixture(scope="module")
def streamed(tmp_path_factory):
    """One closed-loop flight streamed unpaced to a UDP port nobody listens on, and one without."""
    base = tmp_path_factory.mktemp("tm")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    run = lambda *extra, out: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "sim.cli", "fly", "--no-compare", "--no-plots", "--out", str(base / out), *extra],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    with_link = run("--mavlink", f"udpout:127.0.0.1:{port}", "--speed", "max", out="link")
    without = run(out="plain")
    assert with_link.returncode == 0, with_link.stderr
    assert without.returncode == 0, without.stderr
    return base


def test_streaming_to_nobody_leaves_the_flight_unchanged(streamed):
    a = json.loads((streamed / "link" / "summary.json").read_text())
    b = json.loads((streamed / "plain" / "summary.json").read_text())
    drop = {"wall_time_s"}
    assert {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}


def test_tlog_reads_back_with_pymavlink_and_carries_the_flight(streamed):
    tlog = streamed / "link" / "flight.tlog"
    ours = read_tlog(tlog)
    reader = mavutil.mavlink_connection(str(tlog), dialect="common")
    theirs = []
    while (msg := reader.recv_match()) is not None:
        theirs.append(msg)
    assert len(theirs) == len(ours) > 1000
    # and pymavlink's own mavlogdump.py prints the same ALTITUDE messages
    dump = subprocess.run(
        [sys.executable, str(REPO / ".venv" / "bin" / "mavlogdump.py"), "--types", "ALTITUDE", str(tlog)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert dump.returncode == 0, dump.stderr
    assert dump.stdout.count("ALTITUDE") == sum(1 for _, m in ours if m.get_type() == "ALTITUDE")
    assert [m.get_type() for m in theirs] == [m.get_type() for _, m in ours]
    heartbeats = [m for m in theirs if m.get_type() == "HEARTBEAT"]
    assert heartbeats[0] is theirs[0] and all(m.type == mavutil.mavlink.MAV_TYPE_ROCKET for m in heartbeats)
    # the stream's times never run backwards (an event found within a period, 'lift-off detected',
    # went out 2 ms before the period's last barometer sample)
    assert np.all(np.diff([m._timestamp for m in theirs]) >= 0.0)
    # about 1 Hz of simulation time
    times = np.array([m._timestamp for m in heartbeats])
    assert np.allclose(np.diff(times), 1.0, atol=1e-3)
    # after touchdown the landing is repeated at 1 Hz (a lost datagram must not hide it): the
    # last heartbeats are all landed, one a second over the beacon's time
    landed = [m for m in heartbeats if m.custom_mode == 4]
    assert heartbeats[-len(landed) :] == landed and len(landed) >= LANDED_BEACON_S
    # ALTITUDE peaks at the estimate's highest altitude (float32 in the message)
    estimate = read_columns_csv(streamed / "link" / "estimate.csv")
    peak = max(m.altitude_relative for m in theirs if m.get_type() == "ALTITUDE")
    assert peak == pytest.approx(estimate["h_m"].max(), abs=0.5)
    # the brake command values are the controller's commands
    control = read_columns_csv(streamed / "link" / "control.csv")
    sent = {round(m.value, 4) for m in theirs if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "brake_cmd"}
    assert sent <= {round(v, 4) for v in control["command"]} | {0.0} and len(sent) > 10
    # vertical speed in cm/s is clamped to int16, not wrapped
    vz = [m.vz for m in theirs if m.get_type() == "GLOBAL_POSITION_INT"]
    assert min(vz) >= -32768 and max(vz) <= 32767 and min(vz) < -20000
    gps = [m.fix_type for m in theirs if m.get_type() == "GPS_RAW_INT"]
    assert 1 in gps and 3 in gps
    ratios = [m.pos_vert_ratio for m in theirs if m.get_type() == "ESTIMATOR_STATUS"]
    assert max(ratios) > 0.0 and np.median(ratios) < 1.0  # height innovations mostly inside the gate
    texts = [m.text for m in theirs if m.get_type() == "STATUSTEXT"]
    assert any(t.startswith("apogee") for t in texts) and "burnout detected" in texts
    # the official altimeter's reading, the apogee the judges score, at the end, FINAL_REPEATS
    # times 1 s apart (float32): one lost packet does not lose it
    summary = json.loads((streamed / "link" / "summary.json").read_text())
    final = [m for m in theirs if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "apo_offic"]
    assert [m.value for m in final] == [pytest.approx(summary["apogee_official_agl_m"], abs=1e-3)] * FINAL_REPEATS
    assert np.diff([m.time_boot_ms for m in final]).tolist() == [1000] * (FINAL_REPEATS - 1)
    # after the landed beacon in time too, not stamped back at the flight's end (a paced link
    # sent them in one burst, the likeliest to be lost, and the ground station saw time go back)
    last_position = [m for m in theirs if m.get_type() == "GLOBAL_POSITION_INT"][-1]
    assert final[0].time_boot_ms > last_position.time_boot_ms
    assert final[0]._timestamp > heartbeats[-1]._timestamp
    assert theirs[-1].get_type() == "STATUSTEXT" and theirs[-1].text.startswith("official ")


def test_a_listener_receives_the_stream():
    received = []
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="common")
    port = listener.port.getsockname()[1]
    from pymavlink.dialects.v20 import common as mav

    messages = [(0.01 * i, mav.MAVLink_named_value_float_message(i, b"brake_cmd", float(i))) for i in range(50)]

    def receive():
        while len(received) < 50:
            msg = listener.recv_match(blocking=True, timeout=5)
            if msg is None:
                return
            received.append(msg)

    thread = threading.Thread(target=receive)
    thread.start()
    report = stream(messages, f"udpout:127.0.0.1:{port}", speed=None)
    thread.join(10)
    assert report.sent == 50 and [m.value for m in received] == [float(i) for i in range(50)]


@pytest.mark.parametrize("text", ["udpout:127.0.0.1", "http://x:80", "udpout:host:99999", "tcp:"])
def test_bad_connection_strings_are_clear_errors(text):
    with pytest.raises(TellsimError, match="--mavlink"):
        check_connection(text)


def test_unreadable_tlog_is_one_line(tmp_path):
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(b"\x00" * 8 + b"not mavlink at all")
    result = subprocess.run(
        [sys.executable, "-m", "sim.cli", "replay", str(bad), "--mavlink", "udpout:127.0.0.1:14550"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "not a MAVLink tlog" in result.stderr


@pytest.mark.parametrize("receiver_key, expected", [(b"k" * 32, 30), (b"w" * 32, 0)])
def test_signed_stream_is_accepted_with_the_right_key_only(receiver_key, expected, monkeypatch):
    from pymavlink.dialects.v20 import common as mav

    # a listener opened as MAVLink 1 forgets its key when the first MAVLink 2 packet switches it (it
    # then took the wrong key's messages, when this test ran first in its process)
    monkeypatch.setenv("MAVLINK20", "1")
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="common")
    listener.setup_signing(receiver_key, sign_outgoing=False)
    port = listener.port.getsockname()[1]
    messages = [(0.01 * i, mav.MAVLink_named_value_float_message(i, b"apo_pred", float(i))) for i in range(30)]
    received = []

    def receive():
        import time

        deadline = time.monotonic() + 5.0  # the wrong key waits this long for nothing
        while len(received) < 30 and time.monotonic() < deadline:
            try:
                msg = listener.recv_match(blocking=True, timeout=0.1)
            except Exception:  # noqa: BLE001 - pymavlink raises on a bad signature
                continue
            if msg is not None and msg.get_type() == "NAMED_VALUE_FLOAT":
                received.append(msg)

    thread = threading.Thread(target=receive)
    thread.start()
    report = stream(messages, f"udpout:127.0.0.1:{port}", speed=None, signing_key=b"k" * 32)
    thread.join(10)
    assert report.sent == 30 and len(received) == expected


def test_a_signed_stream_stays_signed_after_the_ground_station_answers(monkeypatch):
    """A ground station that talks back (here a heartbeat after the first messages) must not turn the
    stream's signing off: a link opened as MAVLink 1 re-made its parser on the first MAVLink 2 packet it
    received and sent the rest unsigned. The receiver holds the key and takes signed messages only."""
    import time

    from pymavlink.dialects.v20 import common as mav

    from sim.telemetry.link import Streamer

    key = b"k" * 32
    monkeypatch.setenv("MAVLINK20", "1")
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="common")
    listener.setup_signing(key, sign_outgoing=True)
    port = listener.port.getsockname()[1]
    monkeypatch.delenv("MAVLINK20", raising=False)  # the streamer's process as a fresh one: no MAVLink 2 seen yet
    streamer = Streamer(f"udpout:127.0.0.1:{port}", speed=None, signing_key=key)
    received = []

    def drain(seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                msg = listener.recv_match(blocking=True, timeout=0.05)
            except Exception:  # noqa: BLE001 - pymavlink raises on a bad or missing signature
                continue
            if msg is not None and msg.get_type() == "NAMED_VALUE_FLOAT":
                received.append(msg)

    for i in range(10):
        streamer.send(0.01 * i, mav.MAVLink_named_value_float_message(i, b"apo_pred", float(i)))
    drain(0.5)
    listener.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # the GCS answers
    time.sleep(0.2)
    for i in range(10, 20):
        streamer.send(0.01 * i, mav.MAVLink_named_value_float_message(i, b"apo_pred", float(i)))
    drain(0.5)
    streamer.close()
    assert [m.time_boot_ms for m in received] == list(range(20))


def test_signing_keys_from_file_and_passphrase(tmp_path):
    from sim.telemetry.signing import key_from_file, key_from_passphrase

    hexfile = tmp_path / "key.hex"
    hexfile.write_text("ab" * 32 + "\n")
    assert key_from_file(hexfile) == bytes.fromhex("ab" * 32)
    assert len(key_from_passphrase("tell")) == 32 and key_from_passphrase("tell") != key_from_passphrase("Tell")
    short = tmp_path / "short.key"
    short.write_text("1234")
    with pytest.raises(TellsimError, match="32 raw bytes or 64 hex"):
        key_from_file(short)


def _read_tlog(path) -> list:
    """Every message in a tlog (possibly still being written); [] while it does not exist."""
    if not Path(path).exists():
        return []
    reader = mavutil.mavlink_connection(str(path), dialect="common")
    got = []
    while (msg := reader.recv_match()) is not None:
        got.append(msg)
    reader.close()
    return got


def _wait_until_bound(port: int, proc, timeout_s: float = 60.0) -> None:
    """Until a process holds UDP `port` on loopback (binding it ourselves fails), or fail."""
    import errno
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"MAVProxy exited with {proc.returncode} before it listened")
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError as error:
                if error.errno == errno.EADDRINUSE:
                    return
                raise
        time.sleep(0.2)
    pytest.fail(f"MAVProxy did not listen on port {port} within {timeout_s:.0f} s")


def test_mavproxy_records_the_flight_as_a_ground_station_would(streamed, tmp_path):
    """MAVProxy headless on a loopback port receives a flight streamed live at --speed 5, and it
    lands in MAVProxy's own log. (Faster, at 10x with the fast messages at 10 Hz or at 20x,
    MAVProxy no longer drains its UDP socket and drops heartbeats.)"""
    import shutil
    import time

    mavproxy = shutil.which("mavproxy.py") or str(REPO / ".venv" / "bin" / "mavproxy.py")
    if not (REPO / ".venv" / "bin" / "mavproxy.py").exists() and shutil.which("mavproxy.py") is None:
        pytest.skip("MAVProxy is not installed (./tellsim installs it)")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    log = tmp_path / "mavproxy.tlog"
    proc = subprocess.Popen(
        [
            sys.executable,
            mavproxy,
            f"--master=udpin:127.0.0.1:{port}",
            "--daemon",
            "--non-interactive",
            "--default-modules=log",
            f"--state-basedir={tmp_path}",
            f"--logfile={log}",
            # every packet written through to the file as it is logged: the file shows how far
            # MAVProxy has got (buffered, it grows in 8 KB steps and a stop loses what was queued)
            "--cmd=set flushlogs True",
        ],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _wait_until_bound(port, proc)  # a loaded machine starts MAVProxy in more than a fixed pause
        time.sleep(1.0)  # its log module
        live = subprocess.run(
            [
                sys.executable,
                "-m",
                "sim.cli",
                "fly",
                "--no-compare",
                "--no-plots",
                "--out",
                str(tmp_path / "live"),
                "--mavlink",
                f"udpout:127.0.0.1:{port}",
                "--speed",
                "5",
                "--fail-drogue",  # it falls to the main: 65 s of descent, not 160 (at 5x, 18 s of wall time)
                "--tlog",
                str(tmp_path / "sent.tlog"),  # what was sent, to compare with what MAVProxy logged
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert live.returncode == 0, live.stderr
        # a loaded machine's MAVProxy can be seconds behind the stream: stop it only once it has
        # logged the last messages sent (the official reading), or once its log has stood still
        # for 10 s
        deadline, last, still_since = time.monotonic() + 60.0, -1, time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - still_since < 10.0:
            size = log.stat().st_size if log.exists() else 0
            if size != last:
                last, still_since = size, time.monotonic()
                names = {m.name for m in _read_tlog(log) if m.get_type() == "NAMED_VALUE_FLOAT"}
                if {"apo_offic", "apo_geo"} <= names:
                    break
            time.sleep(0.5)
    finally:
        proc.terminate()
        proc.wait(10)
    got = _read_tlog(log)
    heartbeats = [m for m in got if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
    assert heartbeats and all(m.type == mavutil.mavlink.MAV_TYPE_ROCKET for m in heartbeats)
    # about 1 Hz of simulation time: as many heartbeats sent as the flight lasted in seconds, to
    # touchdown; MAVProxy logged nearly all (on a loaded machine it drops some of the UDP stream:
    # 83 of 96 once, with the whole suite running on both cores)
    truth = read_columns_csv(tmp_path / "live" / "truth.csv")
    descent = read_columns_csv(tmp_path / "live" / "descent.csv")
    duration = descent["time_s"][-1] - truth["time_s"][0]
    sent = [m for m in _read_tlog(tmp_path / "sent.tlog") if m.get_type() == "HEARTBEAT"]
    assert abs(len(sent) - (duration + LANDED_BEACON_S)) <= 3.0
    assert 0.8 * len(sent) <= len(heartbeats) <= len(sent)
    assert heartbeats[-1].custom_mode == 4  # landed
    assert {"apo_offic", "apo_geo"} <= {m.name for m in got if m.get_type() == "NAMED_VALUE_FLOAT"}
    estimate = read_columns_csv(tmp_path / "live" / "estimate.csv")
    peak = max(m.altitude_relative for m in got if m.get_type() == "ALTITUDE")
    assert peak == pytest.approx(estimate["h_m"].max(), abs=0.5)
    control = read_columns_csv(tmp_path / "live" / "control.csv")
    commands = {round(m.value, 4) for m in got if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "brake_cmd"}
    assert commands and commands <= {round(v, 4) for v in control["command"]} | {0.0}


def test_replay_re_streams_a_recorded_flight(streamed):
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="common")
    port = listener.port.getsockname()[1]
    heartbeats = []

    def receive():
        import time

        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            msg = listener.recv_match(type="STATUSTEXT", blocking=True, timeout=5)
            if msg is None:
                return
            heartbeats.append(msg.text)
            if msg.text.startswith("apogee"):
                return

    thread = threading.Thread(target=receive)
    thread.start()
    # 10x real time: unpaced, 10 k datagrams in a burst can overrun a loaded machine's socket buffer
    replay = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "replay",
            str(streamed / "link" / "flight.tlog"),
            "--mavlink",
            f"udpout:127.0.0.1:{port}",
            "--speed",
            "10",
        ],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    thread.join(70)
    assert "lift-off detected" in heartbeats and any(t.startswith("apogee") for t in heartbeats)
    # the descent after apogee would take as long again: Ctrl-C ends the replay, cleanly
    if replay.poll() is None:
        replay.send_signal(signal.SIGINT)
    _, err = replay.communicate(timeout=60)
    assert replay.returncode in (0, 130) and "Traceback" not in err, err
