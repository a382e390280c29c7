"""One table of fault kinds (mjbench/adverse/kinds.py): the schema, the reference injector,
the compiled controller's tables and kernel.c all agree with it; the kernel refuses a kind it
does not implement; the ABI number has one home (kernel.c's MJB_ABI)."""

import re
from pathlib import Path

import pytest
from fast_path import fast_path_or_skip

from mjbench.adverse import faults as reference_faults
from mjbench.adverse.kinds import FAILURE_KINDS, FAULT_KIND, FAULT_KINDS, TARGET_FIELDS
from mjbench.scenario import load_scenario
from mjbench.scenario.adverse_schema import FAULT_MODELS, SafetyConfig, _check_models

REPO = Path(__file__).resolve().parents[1]
KERNEL = REPO / "mjbench" / "fast" / "kernel.c"


def kernel_fault_enum() -> dict[str, int]:
    """kernel.c's ``F_*`` enum, name -> value (every value written out)."""
    text = KERNEL.read_text()
    block = re.search(r"enum\s*\{([^}]*\bF_SENSOR_BIAS\b[^}]*)\}", text).group(1)
    block = re.sub(r"/\*.*?\*/", "", block, flags=re.S)
    entries = [item.strip() for item in block.split(",") if item.strip()]
    enum = {}
    for entry in entries:
        name, value = (part.strip() for part in entry.split("="))
        enum[name] = int(value)
    return enum


def test_the_kernel_enum_is_the_table():
    assert kernel_fault_enum() == {f"F_{kind.name.upper()}": kind.id for kind in FAULT_KINDS}


def test_ids_and_names_are_unique_and_targets_known():
    assert len({kind.id for kind in FAULT_KINDS}) == len(FAULT_KINDS) == len(FAULT_KIND)
    for kind in FAULT_KINDS:
        assert kind.target in TARGET_FIELDS
        assert kind.kernel_value is None or kind.kernel_value in kind.parameters
        assert kind.draws in (None, "normal", "uniform")
        # kernel.c tells sensor (0-9) and actuator (10-19) kinds by their range
        if kind.target == "sensor":
            assert 0 <= kind.id < 10
        if kind.target == "actuator":
            assert 10 <= kind.id < 20


def test_the_schema_has_one_model_per_kind_with_the_table_fields():
    assert tuple(FAULT_MODELS) == tuple(kind.name for kind in FAULT_KINDS)
    models = list(FAULT_MODELS.values())
    with pytest.raises(ImportError, match="not the table's kinds"):
        _check_models(models[:-1])
    assert SafetyConfig().failures and set(SafetyConfig().failures) <= set(FAILURE_KINDS)


def test_the_reference_injector_has_one_handler_per_kind():
    for target, handlers in reference_faults.HANDLERS.items():
        assert set(handlers) == {kind.name for kind in FAULT_KINDS if kind.target == target}
    reference_faults._check_handlers()


def test_every_kind_is_staged_and_tested():
    fast_tests = (REPO / "tests" / "test_fast_faults.py").read_text()
    for kind in FAULT_KINDS:
        assert (REPO / "scenarios" / "adverse" / f"{kind.name}.yaml").is_file(), kind.name
        assert f"kind: {kind.name}," in fast_tests, f"tests/test_fast_faults.py does not run {kind.name}"


def test_the_abi_number_lives_in_kernel_c_only():
    from mjbench.fast import build

    match = re.search(r"^#define MJB_ABI (\d+)\b", KERNEL.read_text(), re.M)
    assert build.ABI == int(match.group(1)) == build.source_abi(KERNEL.read_text())
    assert build.source_abi("#define MJB_MAGIC 1\n#define MJB_ABI 42  /* x */\n") == 42
    with pytest.raises(build.FastPathUnavailable, match="MJB_ABI"):
        build.source_abi("int x;\n")
    assert not re.search(r"^ABI\s*=\s*\d", (REPO / "mjbench" / "fast" / "build.py").read_text(), re.M)


# --- the compiled kernel ------------------------------------------------------------------


@pytest.fixture(scope="module")
def lib():
    from mjbench.fast.build import load_kernel

    fast_path_or_skip("the compiled controller needs a C compiler")
    return load_kernel()


def test_the_kernel_knows_every_kind_and_no_other(lib):
    from mjbench.fast.build import ABI
    from mjbench.fast.layout import check_mirrors

    assert lib.mjb_abi() == ABI
    check_mirrors(lib)  # the ctypes structs have the C structs' sizes
    ids = {kind.id for kind in FAULT_KINDS}
    assert all(lib.mjb_fault_kind_known(i) == 1 for i in ids)
    assert not any(lib.mjb_fault_kind_known(i) for i in set(range(-2, 64)) - ids)


def test_a_kind_the_kernel_lacks_is_refused_with_a_clear_error(lib, monkeypatch):
    from mjbench.fast import faults as fast_faults
    from mjbench.runner import run_scenario

    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", [
        "duration=0.2", "analysis.window_start_s=0.1", "controller.implementation=fast",
        "faults=[{kind: actuator_gain, agent: agent1, gain: 0.5, start_s: 0.05}]",
    ])
    monkeypatch.setitem(fast_faults.KINDS, "actuator_gain", 19)  # as if kernel.c had no case for it
    with pytest.raises(fast_faults.UnknownFaultKind, match="actuator_gain.*kernel.c"):
        run_scenario(scenario, progress=False)
    monkeypatch.undo()
    assert run_scenario(scenario, progress=False).implementation == "fast"


def _switch_cases(function: str) -> set[str]:
    """The F_* case labels of one of kernel.c's switch predicates."""
    text = KERNEL.read_text()
    body = re.search(r"static int " + function + r"\(int kind\) \{(.*?)\n\}", text, re.S).group(1)
    return set(re.findall(r"case (F_[A-Z_]+):", body))


def test_the_kernel_picks_sensor_and_actuator_faults_by_the_table_s_targets():
    """kernel.c's is_sensor_fault / is_actuator_fault name exactly the table's kinds of that target
    (by id; a new kind numbered inside an old range is not taken for one of them)."""
    for function, target in (("is_sensor_fault", "sensor"), ("is_actuator_fault", "actuator")):
        assert _switch_cases(function) == {f"F_{k.name.upper()}" for k in FAULT_KINDS if k.target == target}
    text = KERNEL.read_text()
    assert re.search(r"kind\s*[<>]=?\s*F_", text) is None, "a fault kind compared by range"
