"""The ECU node's C path (``bench/ecu_node_c.py``, firmware/host/bench_ecu_node.c) against its
Python reference (``EcuNode``'s own code, ``ASEHA_ECU_NODE=py``): seeded runs over the bus with
losses, reordering, duplicates, corruption, foreign traffic, latency and a window of the
reference a few slots long give the same bus log byte for byte, the same trace bit for bit and
the same figures, and the C path did release most slots. Where the C path does not apply
(MIL, timer release, compute time, PIL's recording stand-ins) the node does not take it."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import host_firmware, run_sanitized_c

from ecu_emulator.bench import ecu_node, ecu_node_c, slot_reference
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.canbus import codec
from ecu_emulator.config import DEFAULT
from ecu_emulator.ecu.factory import make_can_layer, make_ecu
from ecu_emulator.ecu.sil.can_layer import CCanLayer
from ecu_emulator.ecu.sil.task import SilEcu
from ecu_emulator.report.metrics import Trace
from ecu_emulator.scenario import BUILTIN

pytestmark = pytest.mark.usefixtures("need_host")


@pytest.fixture
def need_host() -> None:
    host_firmware()  # fails under CI=true, skips with the reason elsewhere


CASES: dict[str, dict[str, Any]] = {
    "clean": {},
    "loss": {"loss": 0.2},
    "dropout": {"sensor_dropout": (0.2, 0.23)},  # bridged releases, then the C path again
    "ecu_faults": {"ecu_rx_faults": {"reorder": 0.1, "duplicate": 0.1, "corrupt": 0.05, "latency_sigma_ms": 0.2}},
    # a third node: its events share the ECU's instants, so a release never sends at once and
    # the C path never applies (the runs must still be equal)
    "foreign": {"ecu_rx_faults": {"foreign_load": 0.2}},
    "latency": {"latency_ms": 0.3},
    "late_valve": {"latency_us": {"ValveCommand": 3300}},  # echoes of commands 3 and 4 slots back
    "plant_faults": {"plant_rx_faults": {"loss": 0.3, "duplicate": 0.1, "reorder": 0.1}},
    "status_every_release": {"status_every": 1},
    "ideal": {"timing": "ideal"},
}


def _run(
    kw: dict[str, Any], tmp: Path, scenario: str = "step"
) -> tuple[bytes, Trace, dict[str, Any], dict[str, Any], bytes]:
    """The run's bus log, trace, metrics, figures, and the firmware's state at its end (the CAN
    layer's and the task's structs: every call the two paths make leaves its mark there)."""
    nodes: list[ecu_node.EcuNode] = []
    init = ecu_node.EcuNode.__init__

    def recording_init(self: ecu_node.EcuNode, *a: Any, **k: Any) -> None:
        init(self, *a, **k)
        nodes.append(self)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ecu_node.EcuNode, "__init__", recording_init)
        sc = dataclasses.replace(BUILTIN[scenario], duration=0.4)
        r = run_over_bus(sc, DEFAULT, backend="sil", opts=BusOptions(log_dir=tmp, **kw))
    (node,) = nodes
    can, algo = node.can, node.algo
    assert isinstance(can, CCanLayer) and isinstance(algo, SilEcu)
    state = b"".join(_values(can.ffi, x) for x in (can.ecu, algo.ecu, algo.inp))
    metrics = {k: v for k, v in r.metrics.items() if k not in ("wall_s", "rtf")}
    extra = {k: v for k, v in r.extra.items() if k != "log"}
    return (tmp / "bus.log").read_bytes(), r.trace, metrics, extra, state


def _values(ffi: Any, cdata: Any) -> bytes:
    """The bytes of every field of the struct ``cdata`` points to, nested structs and arrays
    included, except pointers (the addresses of configurations differ from run to run)."""
    out = bytearray()

    def walk(t: Any, base: int) -> None:
        if t.kind == "struct":
            for _, f in t.fields:
                walk(f.type, base + f.offset)
        elif t.kind == "array":
            for i in range(t.length):
                walk(t.item, base + i * ffi.sizeof(t.item))
        elif t.kind != "pointer":
            out.extend(raw[base : base + ffi.sizeof(t)])

    raw = bytes(ffi.buffer(cdata))
    walk(ffi.typeof(cdata).item, 0)
    return bytes(out)


def _count_c_releases(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts, per C path made, the frames its C function released a slot for."""
    made: list[int] = []
    init = ecu_node_c.CNodePath.__init__

    def counting_init(self: ecu_node_c.CNodePath, *a: Any) -> None:
        init(self, *a)
        i = len(made)
        made.append(0)
        rx = self.rx

        def rx_counted(*args: Any) -> int:
            k: int = rx(*args)
            if k >= 0:
                made[i] += 1
            return k

        self.rx = rx_counted

    monkeypatch.setattr(ecu_node_c.CNodePath, "__init__", counting_init)
    return made


@pytest.mark.parametrize("chunk", [slot_reference.CHUNK, 3])
@pytest.mark.parametrize("case", sorted(CASES))
def test_the_c_path_gives_the_python_nodes_run(
    case: str, chunk: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(slot_reference.SlotReference.__init__, "__defaults__", (chunk,))
    monkeypatch.setenv(ecu_node_c.ENV, "py")
    log_py, tr_py, m_py, x_py, fw_py = _run(CASES[case], tmp_path / "py")
    monkeypatch.setenv(ecu_node_c.ENV, "auto")
    made = _count_c_releases(monkeypatch)
    log_c, tr_c, m_c, x_c, fw_c = _run(CASES[case], tmp_path / "c")
    assert log_c == log_py
    assert fw_c == fw_py
    for col in Trace.COLUMNS:
        np.testing.assert_array_equal(getattr(tr_c, col), getattr(tr_py, col), err_msg=col)
    assert json.dumps(m_c, sort_keys=True, default=str) == json.dumps(m_py, sort_keys=True, default=str)
    assert json.dumps(x_c, sort_keys=True, default=str) == json.dumps(x_py, sort_keys=True, default=str)
    # the C path ran: all releases but the first, those at a move of the reference window
    # (one per chunk) and the bridged ones
    assert len(made) == 1
    if case == "foreign":
        assert made[0] == 0
        return
    tasks = x_c["tasks"]
    windows = tasks["releases"] // chunk + 1
    assert made[0] >= tasks["releases"] - tasks["bridged"] - 1 - windows - x_c["frames"]["rejected"] - tasks["late"]
    assert made[0] >= tasks["releases"] // 3


def test_the_compound_scenario_too(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    kw = CASES["ecu_faults"]
    monkeypatch.setenv(ecu_node_c.ENV, "py")
    py = _run(kw, tmp_path / "py", "compound")
    monkeypatch.setenv(ecu_node_c.ENV, "auto")
    c = _run(kw, tmp_path / "c", "compound")
    assert c[0] == py[0] and c[4] == py[4]
    for col in Trace.COLUMNS:
        np.testing.assert_array_equal(getattr(c[1], col), getattr(py[1], col), err_msg=col)


def _refs() -> slot_reference.SlotReference:
    return slot_reference.SlotReference(lambda t: None, 0, 1000)  # type: ignore[arg-type,return-value]


def test_the_c_path_applies_only_where_it_runs_as_the_python_code() -> None:
    can, algo = make_can_layer("sil"), make_ecu("sil", DEFAULT, "PABESO", "DBLF-CFBC")
    assert ecu_node_c.c_path(can, algo, _refs(), "arrival", 0) is not None
    assert ecu_node_c.c_path(can, algo, _refs(), "timer", 0) is None
    assert ecu_node_c.c_path(can, algo, _refs(), "arrival", 200) is None
    assert ecu_node_c.c_path(make_can_layer("mil"), algo, _refs(), "arrival", 0) is None
    assert ecu_node_c.c_path(can, make_ecu("mil", DEFAULT, "PABESO", "DBLF-CFBC"), _refs(), "arrival", 0) is None
    # PIL's recording stand-in in front of the CAN layer's lib: the calls must go through it
    can.lib = object()
    assert ecu_node_c.c_path(can, algo, _refs(), "arrival", 0) is None


def test_a_bad_aseha_ecu_node_is_one_line_from_the_cli(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from ecu_emulator.cli import main

    monkeypatch.setenv(ecu_node_c.ENV, "fast")
    rc = main(["run", "--duration", "0.05", "--backend", "sil"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and ecu_node_c.ENV in err[0], err


def test_the_slot_reference_is_the_function_at_each_slot_instant() -> None:
    seen: list[float] = []

    def f(t: float) -> Any:
        seen.append(t)
        return codec  # any object: the table keeps what the function gave

    refs = slot_reference.SlotReference(f, 500, 1000, chunk=4)
    assert refs.at(5) is codec and len(refs) == 8
    assert seen == [(500 + j * 1000) * 1e-6 for j in range(8)]
    refs.at(7)
    assert len(seen) == 8  # computed once
    with pytest.raises(ValueError, match="slot -1"):
        refs.at(-1)
    with pytest.raises(ValueError, match="positive"):
        slot_reference.SlotReference(f, 0, 0)


def test_both_node_paths_under_sanitizers(tmp_path: Path) -> None:
    """firmware/tests/host_bench_nodes.c with the firmware, the generated codec and the host
    helpers under ASan and UBSan: seeded random frames, times, windows and histories through
    bench_ecu_node_rx and bench_plant_command, every answer one of the documented ones and
    within its contract, each many times."""
    fw = Path(__file__).resolve().parents[1] / "firmware"
    sources = [fw / "tests" / "host_bench_nodes.c", *sorted((fw / "src").glob("*.c"))]
    sources += sorted((fw / "generated").glob("*.c")) + sorted((fw / "host").glob("*.c"))
    includes = [fw / d for d in ("src", "generated", "host", "tests")]
    assert run_sanitized_c(tmp_path, "host_bench_nodes", sources, includes, []) > 20000
