"""Co-tuning of the estimator's noise and the controller together, for expected points.

Parameters (a vector, searched in log space where they are scales):

    baro_scale      the barometer measurement std, every phase, x this       (estimator R)
    jerk_scale      the jerk process-noise density, every phase, x this      (estimator Q)
    lapse_rate      the lapse rate the estimator assumes (K/m)               (estimator model)
    mach_limit      brakes closed above this estimated Mach                  (controller)
    hold_deadband   the predictive controller's hold deadband (m)            (controller)
    kp, ki          PID gains, when the controller is the PID                (controller)

With `--flight-code` (a team's library, sim/flight_code.py) the parameters are instead numbers in
the library's config text, KEY=VALUE words (`--tune-param NAME=LOW:HIGH[:START]`): each candidate
is flown with the base `--flight-code-config` and its values in place of the same keys, searched
in [LOW, HIGH] scaled to [0, 1] (tune_flight_code).

Objective: the mean points (or a quantile), less `travel_weight` points per stroke of the
airbrake's mean travel (the servo's wear, at a weight the team states), over a fixed training
set of dispersed flights:
common random numbers, so every candidate meets the same launch days. scipy.optimize.minimize
(Nelder-Mead, bounded by clipping) searches; the result is then flown on a held-out set of
other flight indices, next to the untuned default.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from estimator import precision
from estimator.config import PHASES
from estimator.presets import preset
from sim.campaign import CampaignSpec, numeric, run_campaign
from sim.errors import TellsimError


@dataclass(frozen=True)
class TuneResult:
    parameters: dict[str, float]
    train_default: float
    train_tuned: float
    holdout_default: float
    holdout_tuned: float
    evaluations: int


def _names(controller: str) -> list[str]:
    extra = ["kp", "ki"] if controller == "pid" else ["hold_deadband"] if controller == "predictive" else []
    return ["baro_scale", "jerk_scale", "lapse_rate", "mach_limit"] + extra


def _decode(x: np.ndarray, names: list[str]) -> dict[str, float]:
    out = {}
    for name, value in zip(names, x):
        if name == "mach_limit":
            out[name] = float(np.clip(value, 0.4, 0.95))
        elif name == "lapse_rate":
            out[name] = float(np.clip(value, 0.0, 0.0095))
        elif name == "hold_deadband":
            out[name] = float(np.clip(value, 0.0, 5.0))
        else:
            out[name] = float(math.exp(np.clip(value, -5.0, 5.0)))
    return out


def estimator_config_text(base_name: str, params: dict[str, float]) -> str:
    """A TOML over the named preset with the scaled noise (loads with estimator.config.load_config)."""
    base = preset(base_name)
    lines = [
        f"# tuned by `tellsim tune` over preset {base_name}",
        "",
        "[estimator]",
        f"lapse_rate_k_per_m = {params.get('lapse_rate', base.lapse_rate_k_per_m):.6g}",
        "",
    ]
    for phase in PHASES:
        lines.append(f"[measurement_std.{phase}]")
        lines.append(f"baro_pa = {base.measurement_std[phase]['baro_pa'] * params['baro_scale']:.6g}")
        lines.append("")
        lines.append(f"[process_noise.{phase}]")
        lines.append(f"jerk = {base.process_noise[phase]['jerk'] * params['jerk_scale']:.6g}")
        lines.append("")
    return "\n".join(lines)


def run_config_text(spec: CampaignSpec, estimator_file: Path, params: dict[str, float]) -> str:
    lines = [
        "# tuned by `tellsim tune`: fly it with `tellsim fly --config THIS_FILE`",
        "[fly]",
        f'estimator = "{spec.estimator}"',
        f'estimator_config = "{estimator_file.name}"',
        f'controller = "{spec.controller}"',
        f"mach_limit = {params['mach_limit']:.4f}",
    ]
    if "hold_deadband" in params:
        lines.append(f"hold_deadband = {params['hold_deadband']:.3f}")
    if "kp" in params:
        lines += [f"# PID gains: kp = {params['kp']:.6g} /m, ki = {params['ki']:.6g} /(m s) (campaign option)"]
    if precision.requested() == "float":  # tuned on the float build: fly it
        lines.append('flight_precision = "float"')
    return "\n".join(lines) + "\n"


def _score(
    spec: CampaignSpec, indices: list[int], workers: int, quantile: float | None, travel_weight: float = 0.0
) -> float:
    rows = list(run_campaign(spec, indices, workers=workers))
    points = numeric(rows, "points")
    points = np.where(np.isfinite(points), points, 0.0)  # a failed flight scores nothing
    score = float(np.percentile(points, quantile) if quantile is not None else np.mean(points))
    if travel_weight:
        travel = numeric(rows, "brake_travel_strokes")
        score -= travel_weight * float(np.nanmean(travel)) if np.isfinite(travel).any() else 0.0
    return score


def tune(
    spec: CampaignSpec,
    train: list[int],
    holdout: list[int],
    work_dir: Path,
    workers: int = 1,
    max_evaluations: int = 30,
    quantile: float | None = None,
    progress=None,
    travel_weight: float = 0.0,
) -> TuneResult:
    names = _names(spec.controller)
    extra = {"pid": [math.log(0.01), math.log(0.002)], "predictive": [spec.hold_deadband_m]}.get(spec.controller, [])
    x0 = np.array([0.0, 0.0, spec.dispersions.mean_day()[2], spec.mach_limit] + extra)
    work_dir.mkdir(parents=True, exist_ok=True)

    def candidate(params: dict[str, float], tag: str) -> CampaignSpec:
        path = work_dir / f"estimator_{tag}.toml"
        path.write_text(estimator_config_text(spec.estimator, params))
        return replace(
            spec,
            estimator_config_path=str(path),
            mach_limit=params["mach_limit"],
            with_oracle=False,
            label=f"tune-{tag}",
            kp_per_m=params.get("kp", spec.kp_per_m),
            ki_per_m_s=params.get("ki", spec.ki_per_m_s),
            hold_deadband_m=params.get("hold_deadband", spec.hold_deadband_m),
        )

    def score(params: dict[str, float], tag: str, indices: list[int]) -> float:
        return _score(candidate(params, tag), indices, workers, quantile, travel_weight)

    return _search(
        score, lambda x: _decode(x, names), x0, _simplex(x0), train, holdout, max_evaluations, 0.02, 6, progress
    )


def _search(score, decode, x0, simplex, train, holdout, max_evaluations, xatol, key_digits, progress) -> TuneResult:
    """Nelder-Mead over x from x0 (scipy.optimize.minimize, its first simplex given) for the best
    score(decode(x), tag, train); a point met again is not flown again (its decoded values rounded
    to key_digits). The result is the best point flown, the default (x0) if nothing beats it
    (not minimize's x: stopped by maxfev, Nelder-Mead returns its simplex's best vertex, which
    leaves out a better point the last evaluation found); both are then scored on holdout."""
    cache: dict[tuple, float] = {}
    flown: dict[tuple, dict] = {}
    count = 0

    def objective(x: np.ndarray) -> float:
        nonlocal count
        params = decode(x)
        key = tuple(round(v, key_digits) for v in params.values())
        if key not in cache:
            count += 1
            cache[key] = score(params, "trial", train)
            flown[key] = params
            if progress is not None:
                progress(count, params, cache[key])
        return -cache[key]

    default = decode(x0)
    train_default = -objective(x0)
    minimize(
        objective,
        x0,
        method="Nelder-Mead",
        options={"maxfev": max_evaluations, "xatol": xatol, "fatol": 0.05, "initial_simplex": simplex},
    )
    best_key = max(cache, key=cache.__getitem__)  # the first of the best: the default on a tie
    best, train_tuned = flown[best_key], cache[best_key]
    holdout_default = score(default, "default", holdout)
    holdout_tuned = score(best, "tuned", holdout)
    return TuneResult(best, train_default, train_tuned, holdout_default, holdout_tuned, count)


def _simplex(x0: np.ndarray) -> np.ndarray:
    """Steps of a factor 2 in the scales, 0.001 K/m in the lapse rate, 0.05 in the Mach limit."""
    steps = np.array([math.log(2.0), math.log(2.0), 0.001, 0.05] + [math.log(2.0)] * (len(x0) - 4))
    if len(x0) == 5:  # the predictive controller's hold deadband: 0.5 m
        steps[4] = 0.5
    return np.vstack([x0] + [x0 + np.eye(len(x0))[i] * steps[i] for i in range(len(x0))])


@dataclass(frozen=True)
class ConfigParameter:
    """A number in a flight code's config text, `name=value`, searched within [low, high]."""

    name: str
    low: float
    high: float
    start: float

    def value(self, u: float) -> float:
        return self.low + (self.high - self.low) * float(np.clip(u, 0.0, 1.0))

    def unit(self) -> float:
        return (self.start - self.low) / (self.high - self.low)


_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_.]*")


def parse_config_parameter(text: str) -> ConfigParameter:
    """`NAME=LOW:HIGH[:START]` (START defaults to the middle); a bad one is a TellsimError."""
    usage = f"--tune-param {text!r}: expected NAME=LOW:HIGH[:START], e.g. target=2900:3200"
    name, sep, span = text.partition("=")
    if not sep or not _KEY.fullmatch(name):
        raise TellsimError(usage)
    try:
        numbers = [float(v) for v in span.split(":")]
    except ValueError:
        raise TellsimError(usage) from None
    if len(numbers) not in (2, 3) or not all(math.isfinite(v) for v in numbers):
        raise TellsimError(usage)
    low, high = numbers[0], numbers[1]
    start = numbers[2] if len(numbers) == 3 else 0.5 * (low + high)
    if not low < high:
        raise TellsimError(f"--tune-param {name}: LOW must be below HIGH, got {low:g}:{high:g}")
    if not low <= start <= high:
        raise TellsimError(f"--tune-param {name}: START {start:g} is outside {low:g}:{high:g}")
    return ConfigParameter(name, low, high, start)


def parse_config_parameters(texts: list[str]) -> list[ConfigParameter]:
    """Each `--tune-param`, checked, and no key twice."""
    parameters = [parse_config_parameter(text) for text in texts]
    names = [p.name for p in parameters]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise TellsimError(f"--tune-param names {', '.join(twice)} more than once")
    return parameters


def config_with(base: str, values: dict[str, float]) -> str:
    """The config text `base` with each `name=value` of `values` in place of the word setting the
    same key (words are separated by spaces or commas), or added after it."""
    words = [w for w in re.split(r"[\s,]+", base.strip()) if w]
    kept = [w for w in words if w.partition("=")[0] not in values]
    return " ".join(kept + [f"{name}={value:.6g}" for name, value in values.items()])


def tune_flight_code(
    spec: CampaignSpec,
    parameters: list[ConfigParameter],
    train: list[int],
    holdout: list[int],
    workers: int = 1,
    max_evaluations: int = 30,
    quantile: float | None = None,
    progress=None,
    travel_weight: float = 0.0,
) -> TuneResult:
    """Nelder-Mead over a team's flight-code config numbers (module docstring); the default is the
    base config with each parameter at its START."""
    if spec.flight_code is None:
        raise TellsimError("--tune-param tunes a flight code's config: give --flight-code")

    def decode(u: np.ndarray) -> dict[str, float]:
        return {p.name: p.value(v) for p, v in zip(parameters, u)}

    def score(values: dict[str, float], tag: str, indices: list[int]) -> float:
        candidate = replace(
            spec,
            flight_code_config=config_with(spec.flight_code_config, values),
            with_oracle=False,
            label=f"tune-{tag}",
        )
        return _score(candidate, indices, workers, quantile, travel_weight)

    u0 = np.array([p.unit() for p in parameters])
    # a quarter of each range, inwards from the start
    simplex = np.vstack([u0] + [u0 + np.eye(len(u0))[i] * (0.25 if u0[i] <= 0.75 else -0.25) for i in range(len(u0))])
    return _search(score, decode, u0, simplex, train, holdout, max_evaluations, 1e-3, 9, progress)
