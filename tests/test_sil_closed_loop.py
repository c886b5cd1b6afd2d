"""Back-to-back, closed loop on the plant: the firmware (SIL) and the float reference (MIL) each
run the default set (PABESO + DBLF-CFBC) on the step and compound scenarios (6 s, ideal sensors,
ideal sampling).

Checked: both keep |xi1| < k(t) at every sample (k as each ECU computed it); the tracking-error
trajectories xi1(t) = x_L(t) - x_d(t) of the two runs differ by less than ``TRAJ_BOUND`` = 1 um at
every sample; RMSE(xi1) of the SIL is within 10 % of the MIL's; the SIL run is deterministic.

Where the bound comes from: the two loops differ by the quantization at the firmware's boundary
(x_L to 1 nm, pressures to 1 Pa, the reference to its Q formats, u to 1 nA) and by the firmware's
arithmetic, whose effect on u is bounded by the open-loop budget (test_sil_open_loop.py: below
0.1 uA, measured <= 6 nA). The plant sees these as sensor noise and as a jerk-channel input
gamma_u du <= 1.7e6 (m/s^3)/A x 0.1 uA = 0.17 m/s^3. The MIL's own response to the paper's 10 m/s^3
jerk step is 19 um of xi1 (max), so 0.17 m/s^3 accounts for at most ~0.33 um; and quantizing the
position 200 times coarser than the SIL does (0.2 um, the CAN resolution, with 400 Pa pressures)
moves the MIL's trajectory by 0.25-0.37 um. 1 um therefore bounds the SIL-vs-MIL difference with
margin, and stays two orders of magnitude below the 8 mm barrier k_inf and 5x below RMSE(xi1).
The measured difference (printed) is about 1.5 nm.
"""

from __future__ import annotations

import numpy as np
import pytest
import sil_support as sup

from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.config import DEFAULT
from ecu_emulator.scenario import BUILTIN

TRAJ_BOUND = 1e-6  # m


@pytest.mark.parametrize("scenario", ["step", "compound"])
def test_sil_matches_mil_in_closed_loop(scenario: str) -> None:
    sup.firmware()  # skip / fail (CI) without a C toolchain
    sc = BUILTIN[scenario]
    mil = run_closed_loop(sc, DEFAULT, backend="mil")
    sil = run_closed_loop(sc, DEFAULT, backend="sil")
    assert mil.diverged is None and sil.diverged is None
    assert sil.backend == "sil" and len(sil.trace.t) == len(mil.trace.t) == round(sc.duration / DEFAULT.ecu.T)
    for r in (mil, sil):
        assert np.all(np.abs(r.trace.xi1) < r.trace.k), f"{r.backend}: barrier violated"
        assert r.metrics["violations"] == 0
    d = float(np.max(np.abs(sil.trace.xi1 - mil.trace.xi1)))
    rm, rs = mil.metrics["rmse_xi1_m"], sil.metrics["rmse_xi1_m"]
    du = float(np.max(np.abs(sil.trace.u - mil.trace.u)))
    print(
        f"\n  {scenario}: max |xi1_SIL - xi1_MIL| = {d:.3g} m (bound {TRAJ_BOUND:g}), "
        f"RMSE(xi1) MIL {rm:.4g} m, SIL {rs:.4g} m ({100 * (rs / rm - 1):+.2f} %), max |du| {du:.3g} A"
    )
    assert d < TRAJ_BOUND
    assert abs(rs / rm - 1.0) <= 0.10
    # the same barrier (k) within its open-loop budget (< 1 nm) and the same flags of trouble
    assert float(np.max(np.abs(sil.trace.k - mil.trace.k))) < 1e-9
    assert sil.metrics["barrier_clamps"] == mil.metrics["barrier_clamps"] == 0


def test_sil_run_is_deterministic() -> None:
    sup.firmware()
    sc = BUILTIN["compound"]
    import dataclasses

    sc = dataclasses.replace(sc, duration=1.0)
    a = run_closed_loop(sc, DEFAULT, backend="sil").trace.as_matrix()
    b = run_closed_loop(sc, DEFAULT, backend="sil").trace.as_matrix()
    assert np.array_equal(a, b)
