"""The SIL's boundary conversion in C (``bench_ecu_step_si``, firmware/host/bench_ecu.c), which
``SilEcu.task`` calls, against its Python reference (``SilEcu.quantize_inputs``, ``ecu_step``,
``SilEcu.output``): the same int32 for every input double (ties, the int32 edges, beyond them,
infinities, NaN), the same ``ecu_in_t`` and the same output doubles, bit for bit, over a run of
random releases (samples, bridged slots, echoes, slot and time wrap)."""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest
from conftest import host_firmware
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu_emulator.config import DEFAULT
from ecu_emulator.ecu.interface import Echo, EcuOutput, Reference, TaskInput
from ecu_emulator.ecu.sil.ffi import Firmware
from ecu_emulator.ecu.sil.task import Q_A, Q_J, Q_V, Q_X, SilEcu, q
from plant_sim.sensors import Measurement

FRACS = (0, Q_J, Q_A, Q_V, Q_X)


@pytest.fixture(scope="module")
def fw() -> Firmware:
    return host_firmware()


def _edges(frac: int) -> st.SearchStrategy[float]:
    """Values whose scaled product sits on a tie, on or next to the int32 edges, or beyond."""
    s = 2.0**-frac
    ties = st.integers(-(2**31), 2**31 - 1).map(lambda n: (n + 0.5) * s)
    edges = st.sampled_from([x * s for x in (2147483647.5, -2147483648.5, 2147483647.49, -2147483648.49, 2.0**40)])
    return st.one_of(ties, edges, st.sampled_from([math.inf, -math.inf, math.nan, 0.0, -0.0]))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(FRACS), st.data())
def test_c_rounding_is_the_sil_rounding(fw: Firmware, frac: int, data: st.DataObject) -> None:
    v = data.draw(st.one_of(st.floats(), _edges(frac)))
    assert fw.lib.bench_ecu_q(v, frac) == q(v, frac)


def _bits(out: EcuOutput) -> bytes:
    floats = (out.u, out.k, out.xi1, *out.z, out.w, out.w_d, out.P_L)
    return struct.pack("<10d", *floats) + struct.pack("<2?2I", out.clamped, out.saturated, out.mode, out.horizon_us)


def _inputs(ecu: SilEcu) -> bytes:
    return bytes(ecu.fw.ffi.buffer(ecu.inp))


RELEASES = st.lists(
    st.tuples(
        st.one_of(st.none(), st.tuples(st.floats(-0.12, 0.12), st.floats(-1e6, 2.2e7), st.floats(-1e6, 2.2e7))),
        st.tuples(st.floats(-0.2, 0.2), st.floats(-2.0, 2.0), st.floats(-50.0, 50.0), st.floats(-2e3, 2e3)),
        st.one_of(st.none(), st.tuples(st.integers(-3, 40), st.one_of(st.none(), st.integers(-5, 5000)))),
        st.integers(1, 3),  # slots advanced
    ),
    min_size=1,
    max_size=40,
)


@settings(max_examples=40, deadline=None)
@given(RELEASES, st.sampled_from([0, 2**32 - 20]))
def test_c_boundary_gives_the_python_references_inputs_and_outputs(
    fw: Firmware, releases: list[tuple[Any, ...]], k0: int
) -> None:
    fast, ref = SilEcu(DEFAULT, "PABESO", "DBLF-CFBC", fw=fw), SilEcu(DEFAULT, "PABESO", "DBLF-CFBC", fw=fw)
    for e in (fast, ref):
        e.reset((0.0, 0.0, 0.0, 0.0))
    k = k0
    for meas, r, echo, dk in releases:
        k += dk
        m = None if meas is None else Measurement(*meas)
        ec = None if echo is None else Echo(k - 1 - echo[0], echo[1])
        inp = TaskInput(k, Reference(*r), k * 1000 + 470, m, ec)
        got = fast.task(inp)
        ref.quantize_inputs(inp)
        fw.lib.ecu_step(ref.ecu, ref.inp, ref.out)
        want = ref.output()
        assert _inputs(fast) == _inputs(ref)
        assert _bits(got) == _bits(want)
