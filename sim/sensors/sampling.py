"""Sampling a whole suite from one truth record, one independent random stream per sensor.

Each sensor's Generator comes from SeedSequence([seed, crc32(sensor id)]), so the same seed gives
the same samples, and adding, removing or changing one sensor leaves every other stream unchanged.
"""

from __future__ import annotations

import zlib

import numpy as np

from sim.sensors.suite import SensorSuite
from sim.truth import TruthRecord


def sensor_rng(seed: int, sensor_id: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(sensor_id.encode())]))


def realised_faults(suite: SensorSuite, seed: int) -> dict[str, list]:
    """The faults each sensor has in the flight with this seed (random ones drawn as sample_suite does)."""
    return {s.spec.id: s.faults_for_flight(sensor_rng(seed, s.spec.id)) for s in suite.sensors}


def sample_suite(suite: SensorSuite, record: TruthRecord, seed: int) -> dict[str, dict[str, np.ndarray]]:
    return {s.spec.id: s.sample(record, sensor_rng(seed, s.spec.id)) for s in suite.sensors}
