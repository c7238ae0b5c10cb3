"""tellsim's own flight code measured on the target: the C estimator steps and the predictive decision
(estimator/c/, airbrake/c/) cross-compiled for the Cortex-M4F and run on the emulator of
sim.target_bench, call by call, on the inputs they had in a closed-loop flight on the host.

1. Record: one closed-loop flight flies with its periods from Python (the same flight, bit for bit:
   tests/test_compiled_periods.py), and every call into the C flight code (the pad steps, the flight
   steps, the decisions) is recorded with its inputs and its results.
2. Replay on the target: before each recorded call the target's state is set to the host's (x, P, the
   flight or pad state), converted to the build's precision; then each of its 1 ms steps runs as one
   call, and each decision as one call, counted by the emulator (instructions, cycles: the cycle model
   of sim.target_bench).
3. Check: the double build's results are compared with the host's: they agree except in the last
   bits where newlib's pow differs from glibc's (the emulation, the calling convention and the build
   are right; tests/test_target_bench_computer.py); the float build's differences are reported.

A step's cost is its estimator step plus, at the end of a controller period, the decision. Steps the
host ran in Python (on the pad: a sample that failed its checks or its gate) are not
measured; the decision of a period whose steps all ran in Python is measured but added to no step.
The counts of what was measured are in the result. A pad call that lifts off goes on as flight
steps on the flight state after the pad's (ts_estimator.h), as the host's call does.
"""

from __future__ import annotations

import math
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from unittest import mock

import numpy as np

from estimator import flight_layout
from sim.errors import TellsimError
from sim.target_bench import BUDGET_CYCLES, STACK_TOP, STOP, Emulator, TargetBuild, link_for_target

FUNCTIONS = ("ts_flight_steps", "ts_pad_steps", "ts_predictive_decision")
DATA = 0x3010_0000  # where the replay's arrays live in the emulator
DATA_SIZE = 0x0020_0000


@dataclass
class Recording:
    """The flight's calls into the C flight code, in order: ("pad" | "flight", inputs, outputs) with
    inputs (times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t, x, P, memory, constants) and
    outputs (done, x, P, memory); ("decision", (state, inputs, tables), (code, out, state))."""

    calls: list = field(default_factory=list)


@contextmanager
def recording():
    """Fly inside this to record the calls (periods from Python, the estimator's calls wrapped)."""
    import airbrake.c_calls as ac
    import estimator.c_calls as ec
    import sim.sensor_feed_kernels as feed
    from sim.compiled_periods import CompiledPeriods

    rec = Recording()

    def steps_recorder(kind, function):
        def recorded(samples, x, P, memory, constants, log, row):
            inputs = tuple(np.array(a) for a in (*samples, x, P, memory, constants))
            done, x_out, P_out = function(samples, x, P, memory, constants, log, row)
            rec.calls.append((kind, inputs, (done, x_out.copy(), P_out.copy(), memory.copy())))
            return done, x_out, P_out

        return recorded

    decide = ac.predictive_decision

    def decision_recorder(state, inputs, tables, out):
        before = (state.copy(), inputs.copy(), tables)
        code = decide(state, inputs, tables, out)
        rec.calls.append(("decision", before, (code, out.copy(), state.copy())))
        return code

    with ExitStack() as patches:
        patch = patches.enter_context
        patch(mock.patch.object(CompiledPeriods, "enabled", False))
        # the same kernel as Python: its calls go through ours
        patch(mock.patch.object(feed, "period_kernel", feed.period_kernel.py_func))
        for module in (feed, ec):  # the arrays' path, and the Sample lists' (a period with a GPS fix or a fault)
            patch(mock.patch.object(module, "flight_steps", steps_recorder("flight", module.flight_steps)))
            patch(mock.patch.object(module, "pad_steps", steps_recorder("pad", module.pad_steps)))
        patch(mock.patch.object(ac, "predictive_decision", decision_recorder))
        yield rec


def cross_compile_computer(real: str, out_dir: Path) -> TargetBuild:
    """estimator/c and airbrake/c as one Cortex-M4F ELF keeping FUNCTIONS, built as strictly as the host's."""
    from estimator import c_library

    return link_for_target(
        c_library.SOURCES,
        real,
        out_dir / f"tellsim_computer-{real}.elf",
        sorted({h.parent for h in c_library.HEADERS}),
        FUNCTIONS,
        "tellsim's flight code",
        ("-Werror", "-ffp-contract=off"),
    )


class _Target:
    """The build in the emulator, with a bump allocator for the replay's arrays and calls of any
    number of word arguments (AAPCS: r0-r3, then the stack)."""

    def __init__(self, build: TargetBuild):
        self.emu = Emulator(build)
        self.emu._map(DATA, DATA_SIZE)
        self.dtype = np.dtype("<f4") if build.real == "float" else np.dtype("<f8")
        self.top = DATA

    def reset(self) -> None:
        self.top = DATA

    def put(self, array, dtype=None) -> int:
        data = np.ascontiguousarray(array, dtype=dtype or self.dtype).tobytes()
        address = self.top
        self.top = (self.top + len(data) + 15) & ~15
        if self.top > DATA + DATA_SIZE:
            raise TellsimError("target-bench: the replay's arrays do not fit the emulator's data region")
        self.emu.write_bytes(address, data)
        return address

    def get(self, address: int, count: int, dtype=None) -> np.ndarray:
        dtype = np.dtype(dtype or self.dtype)
        return np.frombuffer(bytes(self.emu.uc.mem_read(address, count * dtype.itemsize)), dtype=dtype).astype(float)

    def call(self, name: str, words) -> tuple[int, int, int]:
        """(r0, instructions, cycles) of one call."""
        from unicorn.arm_const import (
            UC_ARM_REG_LR,
            UC_ARM_REG_R0,
            UC_ARM_REG_R1,
            UC_ARM_REG_R2,
            UC_ARM_REG_R3,
            UC_ARM_REG_SP,
        )

        words = [int(w) & 0xFFFFFFFF for w in words]
        for reg, value in zip((UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3), words):
            self.emu.uc.reg_write(reg, value)
        stacked = words[4:]
        sp = (STACK_TOP - 64 - 4 * len(stacked)) & ~7
        if stacked:
            self.emu.uc.mem_write(sp, np.array(stacked, dtype="<u4").tobytes())
        self.emu.uc.reg_write(UC_ARM_REG_SP, sp)
        self.emu.uc.reg_write(UC_ARM_REG_LR, STOP | 1)
        self.emu.instructions = self.emu.cycles = 0
        self.emu.uc.emu_start(self.emu.build.symbols[name] | 1, STOP, count=50_000_000)
        r0 = self.emu.uc.reg_read(UC_ARM_REG_R0)
        return (r0 - (1 << 32) if r0 & 0x8000_0000 else r0), self.emu.instructions, self.emu.cycles


def replay(build: TargetBuild, rec: Recording) -> dict:
    """Per-step instructions and cycles of the recorded calls on the target, and how its results
    compare with the host's (module docstring)."""
    target = _Target(build)
    step_instructions, step_cycles, step_kind, step_times = [], [], [], []
    decision_cycles, step_only_cycles = [], []
    differing = {"pad": 0, "flight": 0, "decision": 0}
    compared = {"pad": 0, "flight": 0, "decision": 0}
    worst_state_error = worst_command_error = 0.0
    decided = False
    for kind, inputs, outputs in rec.calls:
        target.reset()
        if kind == "decision":
            state, d_in, tables = inputs
            code_host, out_host, state_host = outputs
            tables_address = target.put(tables)
            a_state, a_in, a_out = target.put(state), target.put(d_in), target.put(np.zeros(2))
            code, n_insn, n_cyc = target.call("ts_predictive_decision", (a_state, a_in, tables_address, a_out))
            out = target.get(a_out, 2)
            compared["decision"] += 1
            same = code == code_host and np.array_equal(out, out_host, equal_nan=True)
            differing["decision"] += 0 if same else 1
            worst_command_error = max(worst_command_error, abs(float(out[0]) - float(out_host[0])))
            decision_cycles.append(n_cyc)
            if step_cycles and not decided:  # a period's decision comes after its last step
                step_instructions[-1] += n_insn
                step_cycles[-1] += n_cyc
            decided = True  # (a period flown in Python has no measured step)
            continue
        times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t, x, P, memory, constants = inputs
        done_host, x_host, P_host, memory_host = outputs
        n, n_baro = len(x), baro.shape[1]
        f8 = "<f8"  # the times, the state memory and the log are double in both builds
        a_x, a_P, a_mem, a_k = target.put(x), target.put(P), target.put(memory, f8), target.put(constants)
        width = flight_layout.log_width(n, n_baro)
        a_log = target.put(np.zeros(width), f8)
        function = "ts_flight_steps" if kind == "flight" else "ts_pad_steps"
        a_state, a_constants, step_kind_now = a_mem, a_k, kind
        done = 0
        decided = decided and done_host == 0  # the next decision ends a period with a measured step
        for k in range(done_host):
            start = target.top
            args = [
                target.put(times[k : k + 1], f8),
                target.put(accel[k : k + 1]),
                target.put(accel_t[k : k + 1], f8),
                target.put(gyro[k : k + 1]),
                target.put(gyro_t[k : k + 1], f8),
                target.put(baro[k : k + 1]),
                target.put(baro_t[k : k + 1], f8),
                target.put(present[k : k + 1], dtype=np.uint8),
                target.put(gps[k : k + 1]),
                target.put(gps_t[k : k + 1], f8),
            ]
            ran, n_insn, n_cyc = target.call(function, (1, n, n_baro, *args, a_x, a_P, a_state, a_constants, a_log, 0))
            target.top = start
            done += ran
            step_instructions.append(n_insn)
            step_cycles.append(n_cyc)
            step_only_cycles.append(n_cyc)
            step_kind.append(step_kind_now)
            step_times.append(float(times[k]))
            if function == "ts_pad_steps" and target.get(a_mem + 8 * flight_layout.PAD_LIFTED_OFF, 1, f8)[0]:
                # lifted off in this step: the rest of the call is flight steps on the flight state
                # after the pad state, with the flight constants after the pad's
                pad_size = flight_layout.pad_memory_layout(n_baro)[-1]
                pad_constants = flight_layout.N_PAD_CONSTANTS + 2 * n * n + n
                function, step_kind_now = "ts_flight_steps", "flight"
                a_state, a_constants = a_mem + 8 * pad_size, a_k + target.dtype.itemsize * pad_constants
                step_kind[-1] = "flight"
        compared[kind] += 1
        x_t, P_t = target.get(a_x, n), target.get(a_P, n * n)
        mem_t = target.get(a_mem, len(memory), f8)
        same = (
            done == done_host
            and np.array_equal(x_t, x_host)
            and np.array_equal(P_t, P_host.ravel())
            and np.array_equal(mem_t, memory_host, equal_nan=True)
        )
        differing[kind] += 0 if same else 1
        if done_host:
            worst_state_error = max(worst_state_error, float(abs(x_t[0] - x_host[0])))
    instructions, cycles = np.array(step_instructions, dtype=float), np.array(step_cycles, dtype=float)
    estimator, decisions = np.array(step_only_cycles, dtype=float), np.array(decision_cycles, dtype=float)
    flying = np.array([k == "flight" for k in step_kind])
    if not flying.any() or not len(decisions):
        raise TellsimError("target-bench: the recorded calls hold no flight step or no decision")
    return {
        "real": build.real,
        "steps_measured": int(len(cycles)),
        "flight_steps": int(flying.sum()),
        "decisions": int(len(decisions)),
        "instructions_mean": float(instructions[flying].mean()),
        "instructions_worst": float(instructions.max()),
        "cycles_mean": float(cycles[flying].mean()),
        "cycles_worst": float(cycles.max()),
        "estimator_step_cycles_mean": float(estimator[flying].mean()),
        "estimator_step_cycles_worst": float(estimator.max()),
        "pad_step_cycles_mean": float(estimator[~flying].mean()) if (~flying).any() else None,
        "decision_cycles_median": float(np.median(decisions)),
        "decision_cycles_worst": float(decisions.max()),
        "decisions_over_budget": int(np.count_nonzero(decisions > BUDGET_CYCLES)),
        "budget_fraction_mean": float(cycles[flying].mean() / BUDGET_CYCLES),
        "budget_fraction_worst": float(cycles.max() / BUDGET_CYCLES),
        "code_bytes": build.sizes["text"] + build.sizes["rodata"],
        "ram_bytes": build.sizes["data"] + build.sizes["bss"],
        "sizes": build.sizes,
        "calls_compared": compared,
        "calls_unlike_host": differing,
        "worst_height_error_m": worst_state_error if math.isfinite(worst_state_error) else None,
        "worst_command_error": worst_command_error,
        # per measured step, for the plot (not written to the JSON)
        "per_step": {"time_s": np.array(step_times), "cycles": cycles},
    }


def plot_cycles(results: list[dict], path: Path) -> None:
    """Cycles per 1 ms step over the flight, per build, against the budget."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 5))
    colours = {"float": "tab:blue", "double": "tab:red"}
    for r in results:
        t, c = r["per_step"]["time_s"], r["per_step"]["cycles"]
        ax.plot(
            t,
            c,
            ".",
            ms=1.5,
            color=colours.get(r["real"], "k"),
            label=f"{r['real']}: mean {r['cycles_mean']:,.0f}, worst {r['cycles_worst']:,.0f}",
        )
    budget = f"budget {BUDGET_CYCLES:,} cycles (half of 1 ms at 168 MHz)"
    ax.axhline(BUDGET_CYCLES, color="k", lw=1.0, ls="--", label=budget)
    ax.set_yscale("log")
    ax.set_xlabel("time since ignition [s] (negative: on the pad)")
    ax.set_ylabel("cycles per 1 ms step (estimator step + decision)")
    ax.set_title(
        "tellsim's C flight code on an emulated Cortex-M4F: cycles per 1 ms step\n"
        "(peaks: the RK4 refresh of the prediction; bands: steps with and without barometers, GPS fixes, decisions)",
        fontsize=10,
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper right", fontsize=8, markerscale=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
