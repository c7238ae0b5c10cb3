"""target-bench: the cycle model against instructions assembled here, and the emulated Cortex-M4F
double build deciding exactly as the host build does (IEEE doubles on both: the same bits)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from tests.conftest import REPO

pytest.importorskip("unicorn")
pytest.importorskip("capstone")
pytest.importorskip("elftools")
pytestmark = pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="needs gcc-arm-none-eabi")

CYCLES = [  # (Thumb-2 / FPv4 instruction, cycles by the model in sim/target_bench.py)
    ("adds r0, r1, r2", 1),
    ("mul r0, r1, r2", 1),
    ("mla r0, r1, r2, r3", 2),
    ("sdiv r0, r1, r2", 12),
    ("ldr r0, [r1]", 2),
    ("str r0, [r1, #4]", 2),
    ("ldrd r0, r1, [r2]", 3),
    ("push {r4, r5, lr}", 4),
    ("pop {r4, pc}", 6),
    ("vadd.f32 s0, s1, s2", 1),
    ("vmul.f32 s0, s1, s2", 1),
    ("vmla.f32 s0, s1, s2", 3),
    ("vdiv.f32 s0, s1, s2", 14),
    ("vsqrt.f32 s0, s1", 14),
    ("vldr s0, [r0]", 2),
    ("vpush {s16, s17}", 3),
    ("bl 0", 2),
]


def test_the_cycle_model_by_instruction_class(tmp_path):
    from capstone import CS_ARCH_ARM, CS_MODE_MCLASS, CS_MODE_THUMB, Cs

    from sim.target_bench import _cycles

    source = tmp_path / "k.s"
    source.write_text(".syntax unified\n.thumb\n.fpu fpv4-sp-d16\n.text\n" + "\n".join(i for i, _ in CYCLES) + "\n")
    obj, binary = tmp_path / "k.o", tmp_path / "k.bin"
    subprocess.run(["arm-none-eabi-as", "-mcpu=cortex-m4", "-o", obj, source], check=True)
    subprocess.run(["arm-none-eabi-objcopy", "-O", "binary", "-j", ".text", obj, binary], check=True)
    insns = list(Cs(CS_ARCH_ARM, CS_MODE_THUMB | CS_MODE_MCLASS).disasm(binary.read_bytes(), 0))
    assert len(insns) == len(CYCLES)
    for insn, (text, cycles) in zip(insns, CYCLES):
        assert _cycles(insn) == cycles, (text, insn.mnemonic, insn.op_str)


def test_the_emulated_double_build_decides_as_the_host_build(tmp_path):
    out = tmp_path / "tb"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "target-bench",
            "--flight-code",
            "airbrake/c/examples/bang_bang.c",
            "--seconds",
            "7",
            "--out",
            out,
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    builds = {b["real"]: b for b in json.loads((out / "target_bench.json").read_text())["builds"]}
    assert builds["double"]["commands_differing_from_host"] == 0  # bit for bit, emulated
    assert builds["float"]["cycles_mean"] < builds["double"]["cycles_mean"] / 3  # no software doubles
    assert builds["float"]["code_bytes"] < builds["double"]["code_bytes"]
    assert 0 < builds["float"]["budget_fraction_worst"] < 0.1
    assert "instr mean" in result.stdout and (out / "bang_bang-float.elf").is_file()
