"""Flight code measured on the target: cross-compiled for the Cortex-M4F and run on an instruction
emulator over a recorded flight's sample stream.

1. The source is compiled with `arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16
   -mfloat-abi=hard -O2` (Debian's gcc-arm-none-eabi and libnewlib-arm-none-eabi), once with
   `-DTS_REAL=float` and once with `-DTS_REAL=double` (the FPU has no double precision: doubles run
   in libgcc's software routines).
2. Unicorn (https://www.unicorn-engine.org) loads the ELF's segments and calls the ABI's functions
   (airbrake/c/tellsim_flight.h) with the AAPCS hard-float convention: doubles in d0.., integers
   and pointers in r0-r3, the return address a stop address.
3. Every 1 ms step (the step's `ts_feed` calls, `ts_step`, and every controller period
   `ts_airbrake_command` and `ts_telemetry`) is counted: instructions, from the basic blocks Unicorn
   runs, each block decoded once with Capstone; and estimated cycles with the cycle model below.

Cycle model (Cortex-M4 Technical Reference Manual, ARM DDI 0439, "Processor instruction timings"
and the FPU's "FPU instruction set" table), no wait states, no cache effects:

    data processing, moves, compares, MUL           1
    MLA, MLS                                         2
    SDIV, UDIV                                       12    (2-12: the worst case)
    LDR/STR (and byte, half, signed forms)           2
    LDRD/STRD                                        3
    LDM/STM/PUSH/POP of N registers                  1 + N  (+3 when POP loads the PC)
    branches (B, BL, BX, BLX, CBZ, CBNZ, TBB, TBH)   2     (1 + P, P between 1 and 3)
    VADD, VSUB, VMUL, VNEG, VABS, VCMP, VCVT, VMOV   1
    VMLA, VMLS, VFMA, VFMS, VNMLA, VNMLS             3
    VDIV, VSQRT                                      14
    VLDR, VSTR                                       2
    VLDM, VSTM, VPUSH, VPOP of N registers           1 + N
    anything else                                    1
"""

from __future__ import annotations

import math
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.errors import TellsimError

CROSS_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-O2", "-std=c99")
ABI_FUNCTIONS = ("ts_abi_version", "ts_init", "ts_feed", "ts_step", "ts_airbrake_command", "ts_telemetry")
BUDGET_CYCLES = 84_000  # the thesis's budget: half of each 1 ms loop of a 168 MHz Cortex-M4F
CORE_HZ = 168e6
STACK_TOP = 0x2010_0000
STACK_SIZE = 0x0001_0000
SCRATCH = 0x3000_0000
STOP = 0x0F00_0000


@dataclass
class TargetBuild:
    elf: Path
    real: str
    sizes: dict[str, int]  # text, rodata, data, bss (bytes)
    symbols: dict[str, int]


def cross_compiler() -> str:
    cc = shutil.which("arm-none-eabi-gcc")
    if cc is None:
        raise TellsimError(
            "arm-none-eabi-gcc not found: install Debian's gcc-arm-none-eabi and "
            "libnewlib-arm-none-eabi (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)"
        )
    return cc


def cross_compile(source: Path, real: str, out_dir: Path, header_dir: Path) -> TargetBuild:
    """A team's flight code (one source implementing the ABI) as a Cortex-M4F ELF."""
    return link_for_target(
        [source], real, out_dir / f"{source.stem}-{real}.elf", [header_dir], ABI_FUNCTIONS, str(source)
    )


def link_for_target(sources, real: str, elf: Path, include_dirs, functions, what: str, extra_flags=()) -> TargetBuild:
    """Sources compiled and linked as one Cortex-M4F ELF without start-up files (the emulator calls
    `functions`, which the link keeps), in float (-DTS_REAL_FLOAT) or double; `what` names the code
    in errors."""
    from elftools.elf.elffile import ELFFile

    elf.parent.mkdir(parents=True, exist_ok=True)
    command = [
        cross_compiler(), *CROSS_FLAGS, *(["-DTS_REAL_FLOAT"] if real == "float" else []),
        *(f"-I{d}" for d in include_dirs), "-Wall", "-Wextra", "-Wdouble-promotion", *extra_flags,
        "-ffunction-sections", "-fdata-sections", "-nostartfiles", "--specs=nosys.specs", "-Wl,--gc-sections",
        *(f"-Wl,-u,{name}" for name in functions), f"-Wl,-e,{functions[0]}",
        "-o", str(elf), *map(str, sources), "-lm",
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        first = next((line for line in result.stderr.splitlines() if "error" in line), result.stderr.strip()[:200])
        raise TellsimError(f"{what}: does not cross-compile for the Cortex-M4F: {first}")
    sizes = {"text": 0, "rodata": 0, "data": 0, "bss": 0}
    symbols = {}
    with elf.open("rb") as handle:
        f = ELFFile(handle)
        for section in f.iter_sections():
            name = section.name
            for key in sizes:
                if name == f".{key}" or name.startswith(f".{key}."):
                    sizes[key] += section["sh_size"]
        for symbol in f.get_section_by_name(".symtab").iter_symbols():
            if symbol.name in functions:
                symbols[symbol.name] = symbol["st_value"] & ~1
    missing = [name for name in functions if name not in symbols]
    if missing:
        raise TellsimError(f"{what}: the target build lacks {', '.join(missing)}")
    return TargetBuild(elf, real, sizes, symbols)


def _cycles(insn) -> int:
    m = insn.mnemonic.split(".")[0].lower()
    ops = insn.op_str
    if m.startswith(("vdiv", "vsqrt")):
        return 14
    if m.startswith(("vmla", "vmls", "vfma", "vfms", "vnmla", "vnmls")):
        return 3
    if m.startswith(("vldm", "vstm", "vpush", "vpop")):
        return 1 + max(1, ops.count(",") + 1)
    if m.startswith(("vldr", "vstr")):
        return 2
    if m.startswith("v"):
        return 1
    if m in ("sdiv", "udiv"):
        return 12
    if m in ("mla", "mls"):
        return 2
    if m in ("ldrd", "strd"):
        return 3
    if m.startswith(("ldm", "stm", "push", "pop")):
        registers = ops.count(",") + 1
        return 1 + registers + (3 if m.startswith(("pop", "ldm")) and "pc" in ops else 0)
    if m.startswith(("ldr", "str")):
        return 2
    if m in ("b", "bl", "bx", "blx", "cbz", "cbnz", "tbb", "tbh") or (
        m.startswith("b") and len(m) <= 3 and m not in ("bic", "bfi", "bfc")
    ):
        return 2
    return 1


class Emulator:
    """A target build in Unicorn: call its ABI functions, count what they run."""

    def __init__(self, build: TargetBuild):
        from capstone import CS_ARCH_ARM, CS_MODE_MCLASS, CS_MODE_THUMB, Cs
        from elftools.elf.elffile import ELFFile
        from unicorn import UC_ARCH_ARM, UC_HOOK_BLOCK, UC_MODE_THUMB, Uc
        from unicorn.arm_const import UC_ARM_REG_C1_C0_2, UC_ARM_REG_FPEXC

        self.build = build
        self.uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB)
        with build.elf.open("rb") as handle:
            f = ELFFile(handle)
            for segment in f.iter_segments():
                if segment["p_type"] != "PT_LOAD" or segment["p_memsz"] == 0:
                    continue
                start = segment["p_vaddr"] & ~0xFFF
                end = (segment["p_vaddr"] + segment["p_memsz"] + 0xFFF) & ~0xFFF
                self._map(start, end - start)
                self.uc.mem_write(segment["p_vaddr"], segment.data())
        self._map(STACK_TOP - STACK_SIZE, STACK_SIZE)
        self._map(SCRATCH, 0x1000)
        self._map(STOP & ~0xFFF, 0x1000)
        self.uc.reg_write(UC_ARM_REG_C1_C0_2, self.uc.reg_read(UC_ARM_REG_C1_C0_2) | (0xF << 20))  # CP10, CP11
        self.uc.reg_write(UC_ARM_REG_FPEXC, 0x40000000)  # FPU on
        self.cs = Cs(CS_ARCH_ARM, CS_MODE_THUMB | CS_MODE_MCLASS)
        self.blocks: dict[tuple[int, int], tuple[int, int]] = {}
        self.instructions = 0
        self.cycles = 0
        self.uc.hook_add(UC_HOOK_BLOCK, self._on_block)

    def _map(self, start: int, size: int) -> None:
        try:
            self.uc.mem_map(start, size)
        except Exception:  # overlapping segments of one page: already mapped
            for page in range(start, start + size, 0x1000):
                try:
                    self.uc.mem_map(page, 0x1000)
                except Exception:  # noqa: BLE001 - that page is mapped
                    pass

    def _on_block(self, uc, address, size, _user) -> None:
        key = (address, size)
        counted = self.blocks.get(key)
        if counted is None:
            code = bytes(uc.mem_read(address, size))
            insns = list(self.cs.disasm(code, address))
            counted = (len(insns), sum(_cycles(i) for i in insns))
            self.blocks[key] = counted
        self.instructions += counted[0]
        self.cycles += counted[1]

    def call(self, name: str, ints=(), doubles=(), returns_double: bool = False):
        from unicorn.arm_const import (
            UC_ARM_REG_D0,
            UC_ARM_REG_LR,
            UC_ARM_REG_R0,
            UC_ARM_REG_R1,
            UC_ARM_REG_R2,
            UC_ARM_REG_R3,
            UC_ARM_REG_SP,
        )

        for reg, value in zip((UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3), ints):
            self.uc.reg_write(reg, value & 0xFFFFFFFF)
        for i, value in enumerate(doubles):
            self.uc.reg_write(UC_ARM_REG_D0 + i, int(np.float64(value).view(np.uint64)))
        self.uc.reg_write(UC_ARM_REG_SP, STACK_TOP - 16)
        self.uc.reg_write(UC_ARM_REG_LR, STOP | 1)
        self.uc.emu_start(self.build.symbols[name] | 1, STOP, count=50_000_000)
        if returns_double:
            return float(np.uint64(self.uc.reg_read(UC_ARM_REG_D0)).view(np.float64))
        return self.uc.reg_read(UC_ARM_REG_R0)

    def write_doubles(self, address: int, values) -> None:
        self.uc.mem_write(address, np.asarray(values, dtype="<f8").tobytes())

    def write_bytes(self, address: int, data: bytes) -> None:
        self.uc.mem_write(address, data)


def sample_stream(samples: dict, suite, step_times: np.ndarray) -> list[list[tuple]]:
    """Per 1 ms step, the (time, kind, id, values) samples that arrived in it, in time order."""
    from sim.flight_code import sensor_kinds_and_ids

    events = []
    for s, kind, sid in zip(suite.sensors, *sensor_kinds_and_ids(suite.sensors)):
        cols = samples.get(s.spec.id)
        if not cols or len(cols["time_s"]) == 0:
            continue
        names = [ch.name for ch in s.spec.channels]
        for k, t in enumerate(cols["time_s"]):
            events.append((float(t), kind, sid, [float(cols[n][k]) for n in names]))
    events.sort(key=lambda e: e[0])
    per_step: list[list[tuple]] = [[] for _ in step_times]
    index = np.searchsorted(step_times + 1e-9, [e[0] for e in events])
    for e, i in zip(events, index):
        if i < len(step_times):
            per_step[i].append(e)
    return per_step


def bench(
    build: TargetBuild, site: dict, config: str, stream: list[list[tuple]], step_times: np.ndarray, period_steps: int
) -> dict:
    """Instructions and cycles per 1 ms step over the stream (module docstring)."""
    emu = Emulator(build)
    if emu.call("ts_abi_version") != 1:
        raise TellsimError(f"{build.elf}: ABI version is not 1")
    site_values = [
        site["latitude_deg"],
        site["longitude_deg"],
        site["elevation_m"],
        site["target_apogee_agl_m"],
        1000.0,
        site["controller_rate_hz"],
    ]
    emu.write_doubles(SCRATCH, site_values)
    emu.write_bytes(SCRATCH + 0x200, config.encode() + b"\0")
    if emu.call("ts_init", ints=(SCRATCH, SCRATCH + 0x200)) != 0:
        raise TellsimError(f"{build.elf}: ts_init refused")
    instructions, cycles = np.zeros(len(step_times)), np.zeros(len(step_times))
    commands = []
    for i, (t, feeds) in enumerate(zip(step_times, stream)):
        emu.instructions = emu.cycles = 0
        for t_sample, kind, sid, values in feeds:
            emu.write_doubles(SCRATCH + 0x400, values)
            emu.call("ts_feed", ints=(kind, sid, SCRATCH + 0x400, len(values)), doubles=(t_sample,))
        emu.call("ts_step", doubles=(float(t),))
        if (i + 1) % period_steps == 0:
            commands.append(emu.call("ts_airbrake_command", returns_double=True))
            emu.call("ts_telemetry", ints=(SCRATCH + 0x800,))
        instructions[i], cycles[i] = emu.instructions, emu.cycles
    flying = step_times >= 0.0
    return {
        "real": build.real,
        "steps": int(len(step_times)),
        "instructions_mean": float(instructions[flying].mean()),
        "instructions_worst": float(instructions.max()),
        "cycles_mean": float(cycles[flying].mean()),
        "cycles_worst": float(cycles.max()),
        "worst_step_time_s": float(step_times[int(np.argmax(cycles))]),
        "budget_fraction_mean": float(cycles[flying].mean() / BUDGET_CYCLES),
        "budget_fraction_worst": float(cycles.max() / BUDGET_CYCLES),
        "code_bytes": build.sizes["text"] + build.sizes["rodata"],
        "ram_bytes": build.sizes["data"] + build.sizes["bss"],
        "sizes": build.sizes,
        "commands": commands,
        "max_command": float(max(commands)) if commands else math.nan,
    }
