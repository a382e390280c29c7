"""The kernel's law kinds are the Python table's: kernel.c's L_* enum against mjbench/fast/laws.py
LAW_KINDS (read from the C source; no compiler needed)."""

import re
from pathlib import Path

KERNEL = Path(__file__).resolve().parents[1] / "mjbench" / "fast" / "kernel.c"


def _kernel_law_enum() -> dict[str, int]:
    """kernel.c's ``L_*`` enum, name -> value (every value written out)."""
    text = KERNEL.read_text()
    block = re.search(r"enum\s*\{([^}]*\bL_THESIS\b[^}]*)\}", text).group(1)
    block = re.sub(r"/\*.*?\*/", "", block, flags=re.S)
    return {name.strip(): int(value) for name, value in
            (item.split("=") for item in block.split(",") if item.strip())}


def test_the_law_kind_table_is_kernel_c_s_enum_and_every_kind_is_dispatched():
    """fast/laws.py LAW_KINDS = kernel.c's L_* enum, name for name; every kind but external (a
    vectorized Python law, stepped between the kernel's lockstep phases) has a Python class the
    kernel runs, and every kind a branch in the kernel that names it (a kind the table adds
    without the C side would run as a no-op)."""
    from mjbench.fast.laws import EXTERNAL, LAW_KINDS, kernel_law_classes

    text = KERNEL.read_text()
    assert _kernel_law_enum() == {f"L_{name.upper()}": kind for name, kind in LAW_KINDS.items()}
    assert EXTERNAL not in kernel_law_classes().values()
    assert set(kernel_law_classes().values()) | {EXTERNAL} == set(LAW_KINDS.values())
    for name in LAW_KINDS:
        if name != "thesis":  # the default branch: thesis_step
            assert f"a->law == L_{name.upper()}" in text, name
