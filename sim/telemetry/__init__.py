"""MAVLink telemetry of a flight: messages, .tlog files, streaming and replay (pymavlink, MAVLink 2)."""
