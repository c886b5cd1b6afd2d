"""The delay-aware ECU over the bus: compensation, loss bridging, the mode machine and the safe state.

Criteria (docs/delay-compensation.md): a run "oscillates" when the RMS of xi1 in 130-180 rad/s
(``osc_rms_m``) is more than 3x that of the same scenario without a bus; the compensated loop must
stay within the stated factors of the bus-free run in RMSE(xi1) and std(u).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from pathlib import Path

import can
import numpy as np
import pytest

from ecu_emulator.bench.common import RunResult
from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.canbus import codec
from ecu_emulator.config import DEFAULT, ParamSet
from ecu_emulator.ecu.interface import EcuMode
from ecu_emulator.scenario import load_scenario

BACKEND = "sil"


def _scenario(duration: float, seed: int = 0):  # type: ignore[no-untyped-def]
    return dataclasses.replace(load_scenario("step"), duration=duration, seed=seed)


def _ps(comp: bool = True) -> ParamSet:
    return dataclasses.replace(DEFAULT, ecu=dataclasses.replace(DEFAULT.ecu, delay_comp=comp))


@functools.cache
def no_bus(duration: float) -> RunResult:
    return run_closed_loop(_scenario(duration), DEFAULT, backend=BACKEND)


@functools.cache
def over_bus(
    duration: float, latency_ms: float = 0.0, loss: float = 0.0, seed: int = 0, comp: bool = True
) -> RunResult:
    o = BusOptions(latency_ms=latency_ms, loss=loss)
    return run_over_bus(_scenario(duration, seed), _ps(comp), backend=BACKEND, opts=o)


def _oscillates(r: RunResult, ref: RunResult) -> bool:
    return bool(r.metrics["osc_rms_m"] > 3.0 * ref.metrics["osc_rms_m"])


def test_default_bus_run_is_compensated() -> None:
    ref, r = no_bus(6.0), over_bus(6.0)
    m, m0 = r.metrics, ref.metrics
    assert r.diverged is None
    assert m["rmse_xi1_m"] <= 1.5 * m0["rmse_xi1_m"]
    assert not _oscillates(r, ref)
    assert abs(m["std_u_A"] - m0["std_u_A"]) <= 0.10 * m0["std_u_A"]
    assert m["violations"] == 0
    # the echo measured two frames' worth of delay and the ECU predicted it
    act, pred = r.extra["delay_us"]["actuation"], r.extra["delay_us"]["predicted"]
    assert 400.0 <= act["median"] <= 600.0
    assert abs(pred["median"] - act["median"]) <= 64.0  # half a CmdAge step


def test_two_ms_latency_held_with_compensation_and_not_without() -> None:
    ref = no_bus(6.0)
    on, off = over_bus(6.0, latency_ms=2.0), over_bus(6.0, latency_ms=2.0, comp=False)
    m, m0 = on.metrics, ref.metrics
    assert 4000.0 <= on.extra["delay_us"]["actuation"]["median"] <= 5000.0  # about 4.5 ms
    assert not _oscillates(on, ref)
    assert m["std_u_A"] <= 1.2 * m0["std_u_A"]
    assert m["rmse_xi1_m"] <= 2.0 * m0["rmse_xi1_m"]
    assert m["violations"] == 0
    assert off.diverged is not None or _oscillates(off, ref)
    assert off.metrics["rmse_xi1_m"] > 10.0 * m["rmse_xi1_m"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_five_percent_sensor_loss_is_bridged(seed: int) -> None:
    lossless, lossy = over_bus(3.0, seed=seed), over_bus(3.0, loss=0.05, seed=seed)
    assert lossy.extra["tasks"]["bridged"] > 0.03 * 3000  # the losses did happen
    assert lossy.metrics["rmse_xi1_m"] <= 2.0 * lossless.metrics["rmse_xi1_m"]
    assert lossy.metrics["violations"] == 0
    assert lossy.metrics["fault_s"] == 0.0


def _status_modes(log: Path) -> list[tuple[float, int]]:
    s1 = codec.message(codec.ECU_STATUS1).frame_id
    out = []
    for msg in can.LogReader(str(log)):
        if msg.arbitration_id == s1:
            out.append((msg.timestamp, int(codec.DB.decode_message(s1, bytes(msg.data), decode_choices=False)["mode"])))
    return out


def test_sensor_dropout_degrades_faults_and_recovers(tmp_path: Path) -> None:
    ps = DEFAULT
    e = ps.ecu
    o = BusOptions(sensor_dropout=(3.0, 3.2), log_dir=tmp_path)
    r = run_over_bus(_scenario(4.0), ps, backend=BACKEND, opts=o)
    tr, T = r.trace, ps.ecu.T
    trans = [(t, k, mode) for t, k, mode in r.extra["modes"]["transitions"]]
    names = [mode for _, _, mode in trans]
    assert names[:4] == ["RUN", "DEGRADED", "FAULT", "RUN"]
    (_, k_deg, _), (_, k_fault, _), (t_run, k_run, _) = trans[1], trans[2], trans[3]
    assert k_deg == 3000  # the first slot without its sample: DEGRADED within one period
    assert k_fault == k_deg + e.n_fault - 1  # the n_fault-th missed slot
    first_back = math.ceil(3.2 / T)
    assert first_back + e.m_recover - 1 <= k_run <= first_back + e.m_recover + 2  # M good samples (E2E refuses one)
    # the safe command was applied by the plant while in FAULT (u is the plant's applied current)
    fault = tr.mode == int(EcuMode.FAULT)
    lag = 10  # rows after entering FAULT, covering the command's delay
    idx = np.nonzero(fault)[0][lag:]
    assert idx.size > 100
    assert np.allclose(tr.u[idx], e.u_safe, atol=1e-9)
    # no violation in RUN or DEGRADED (FAULT time reported apart)
    assert r.metrics["violations"] == 0
    assert r.metrics["fault_s"] == pytest.approx((k_run - k_fault) * T, abs=3 * T)
    # the same sequence in the logged EcuStatus1 frames
    logged = [m for _, m in _status_modes(Path(r.extra["log"]))]
    seq = [logged[0]] + [b for a, b in itertools.pairwise(logged) if a != b]
    assert seq[:4] == [int(EcuMode.RUN), int(EcuMode.DEGRADED), int(EcuMode.FAULT), int(EcuMode.RUN)]
    assert t_run > 3.2


def test_plant_holds_a_command_then_its_fail_safe() -> None:
    from ecu_emulator.bench.plant_node import HOLD_US

    # from 2 s on no frame reaches the plant (the ECU's commands stop)
    sc, T = _scenario(2.1), DEFAULT.ecu.T
    r = run_over_bus(sc, DEFAULT, backend=BACKEND, opts=BusOptions(plant_rx_faults={"busoff_window_s": (2.0, 9.0)}))
    u = r.trace.u  # the current the plant applies at each sample
    i_cut = round(2.0 / T)
    hold = HOLD_US // round(T * 1e6)
    held = u[i_cut + 1 : i_cut + hold]  # the command that arrived last, before 2 s
    assert held[0] != 0.0 and np.all(held == held[0])
    assert np.all(u[i_cut + hold + 1 :] == 0.0)  # then the valve's own fail-safe
    assert r.extra["plant_failsafe"]["count"] == 1
    assert r.extra["plant_failsafe"]["time_s"] == pytest.approx(0.1 - HOLD_US * 1e-6, abs=2 * T)
