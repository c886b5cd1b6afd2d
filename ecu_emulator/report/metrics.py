"""The one metrics module: every figure the bench, the paper reproduction and the tests report.

Definitions (T = ECU period, sums over the N samples of the run unless said otherwise):
- ``rmse_xi1_m`` = sqrt(mean(xi1^2)), xi1 = x_L - x_d (true position);
- ``iae_xi1`` = sum |xi1| T (m s, a time integral); ``iae_xi1_samples`` = sum |xi1| (the paper's
  Table 4 values fit this plain sum over 1 kHz samples, not a time integral);
- ``max_abs_xi1_m``; ``min_margin_m`` = min (k - |xi1|) and ``violations`` = #samples with
  |xi1| >= k, both over the samples the ECU computed in RUN or DEGRADED (in FAULT the valve is
  safe-stated and no barrier is enforced: ``fault_s`` is that time, reported apart);
- ``std_u_A``; ``iae_u`` = sum |u| T (A s); ``iae_u_samples`` = sum |u|;
- ``rmse_e1_m``, ``max_e1_m`` with e1 = x_L - z1 (true position minus its estimate);
- ``rmse_e4``, ``max_e4`` with e4 = d_ext - z4 (m/s^3), d_ext the true jerk-channel residual of
  eq. 6 (plant jerk minus the model's prediction from the true state);
- ``iae_e4`` = sum |e4| T;
- step case (Table 2), on the window [t_on, t_off) of the jerk step of amplitude D:
  ``pe_m`` = max |e1| in the window; ``ct_s`` = time from t_on until |z4 - z4_before - D| stays
  within 5 % of |D| until t_off (NaN if never); ``os_pct`` = max(0, max(z4 - z4_before)/D - 1) x 100;
- force step (the companion Table 2-bis), D its jerk-channel image (``Scenario.force_step_window``),
  which varies along the stroke, so z4 is judged against the true d_ext: ``pe_m`` as above;
  ``ct_s`` = time from t_on until |e4| stays within 5 % of |D| until t_off; ``os_pct`` =
  max(0, max((z4 - d_ext)/D)) x 100, how far z4 goes beyond the truth in the step's direction;
- ``min_pressure_Pa`` = the lowest chamber pressure (P_p or P_r) of the run: below zero (the tank
  pressure P_0) the oil cavitates and the plant model (eqs. 2-3, constant bulk modulus) no longer holds;
- ``w_max`` = the highest observer bandwidth w; ``w_above_min_frac`` = share of the samples with
  w more than ``W_TOL`` above w_min (``bandwidth_metrics``; w_min is the ECU's, not the trace's);
- ``hf_frac`` = share of xi1's energy (after removing its mean) in 130-180 rad/s, the lightly damped
  hydraulic mode that delay excites (docs/reconstruction.md, section 4);
- ``osc_rms_m`` = sqrt(hf_frac) rmse_xi1_m, the RMS of xi1 in that band; a run "oscillates" when it
  is more than 3x that of the same scenario without a bus;
- ``degraded_s``, ``fault_s``: time the ECU spent bridging missing samples and in FAULT;
- ``sim_s`` simulated, ``wall_s`` wall-clock, ``rtf`` = sim_s / wall_s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

RUN, DEGRADED, FAULT = 1, 2, 3  # EcuMode values (the DBC's VAL_ table)


@dataclass
class Trace:
    """Per-sample signals of one closed-loop run, all numpy arrays of one length."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    Pp: np.ndarray
    Pr: np.ndarray
    xd: np.ndarray
    xi1: np.ndarray
    k: np.ndarray
    u: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    z3: np.ndarray
    z4: np.ndarray
    w: np.ndarray
    w_d: np.ndarray
    P_L: np.ndarray
    d_ext: np.ndarray
    clamped: np.ndarray
    mode: np.ndarray  # the ECU's mode (EcuMode) for the sample's slot, NaN before its first output

    COLUMNS = (
        "t",
        "x",
        "v",
        "a",
        "Pp",
        "Pr",
        "xd",
        "xi1",
        "k",
        "u",
        "z1",
        "z2",
        "z3",
        "z4",
        "w",
        "w_d",
        "P_L",
        "d_ext",
        "clamped",
        "mode",
    )

    def as_matrix(self) -> np.ndarray:
        return np.column_stack([getattr(self, c).astype(float) for c in self.COLUMNS])


def _rms(a: np.ndarray) -> float:
    """RMS over the finite samples (samples before the ECU's first output are NaN on the bus)."""
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a * a))) if a.size else math.nan


def _max_abs(a: np.ndarray) -> float:
    a = a[np.isfinite(a)]
    return float(np.max(np.abs(a))) if a.size else math.nan


def band_fraction(sig: np.ndarray, T: float, lo: float, hi: float) -> float:
    """Share of the energy of ``sig`` (mean removed) between lo and hi rad/s."""
    s = sig - np.mean(sig)
    if s.size < 8:
        return math.nan
    P = np.abs(np.fft.rfft(s * np.hanning(s.size))) ** 2
    w = 2.0 * math.pi * np.fft.rfftfreq(s.size, T)
    tot = float(P[1:].sum())
    if tot <= 0.0:
        return 0.0
    return float(P[(w >= lo) & (w <= hi)].sum() / tot)


StepTarget = Literal["step", "d_ext"]

# A bandwidth counts as adapted above w_min + W_TOL (rad/s): far above the firmware's Q-format
# rounding of w (~2.4e-7 rad/s), far below any adaptation that matters.
W_TOL = 1e-3


def step_metrics(
    tr: Trace, T: float, window: tuple[float, float, float], target: StepTarget = "step"
) -> dict[str, float]:
    """Table 2's pe/ct/os on ``window`` = (t_on, t_off, D); ``target`` "step": z4 against the step
    D from its value before t_on (a jerk step); "d_ext": z4 against the true d_ext (a force step)."""
    t_on, t_off, D = window
    e1 = tr.x - tr.z1
    inw = (tr.t >= t_on) & (tr.t < t_off)
    if not inw.any() or D == 0.0:
        return {"pe_m": math.nan, "ct_s": math.nan, "os_pct": math.nan}
    tw = tr.t[inw]
    if target == "d_ext":
        err = tr.z4[inw] - tr.d_ext[inw]
        bad = ~(np.abs(err) <= 0.05 * abs(D))  # NaN (no ECU output yet) counts as not converged
        over = err / D
        os_d = max(0.0, float(np.nanmax(over))) * 100.0 if np.isfinite(over).any() else math.nan
        return {"pe_m": _max_abs(e1[inw]), "ct_s": _settle(bad, tw, t_on), "os_pct": os_d}
    i0 = int(np.argmax(inw))
    base = float(tr.z4[i0 - 1]) if i0 > 0 else 0.0
    resp = tr.z4[inw] - base
    bad = np.abs(resp - D) > 0.05 * abs(D)
    os = max(0.0, float(np.max(resp / D)) - 1.0) * 100.0
    return {"pe_m": _max_abs(e1[inw]), "ct_s": _settle(bad, tw, t_on), "os_pct": os}


def _settle(bad: np.ndarray, tw: np.ndarray, t_on: float) -> float:
    """Time from t_on after which no sample is ``bad`` up to the window's end (NaN if the last is)."""
    if not bad.any():
        return 0.0
    if bad[-1]:
        return math.nan
    last_bad = int(np.nonzero(bad)[0][-1])
    return float(tw[last_bad + 1] - t_on)


def bandwidth_metrics(tr: Trace, w_min: float) -> dict[str, float]:
    """``w_max`` and ``w_above_min_frac`` of the observer bandwidth (over the samples with an ECU output)."""
    w = tr.w[np.isfinite(tr.w)]
    if not w.size:
        return {"w_max": math.nan, "w_above_min_frac": math.nan}
    return {"w_max": float(w.max()), "w_above_min_frac": float(np.mean(w > w_min + W_TOL))}


def compute(
    tr: Trace,
    T: float,
    step_window: tuple[float, float, float] | None = None,
    force_step_window: tuple[float, float, float] | None = None,
) -> dict[str, float]:
    """Every figure of the run; the step metrics on the jerk step's window if there is one, else on
    the force step's (``force_step_window``, z4 judged against the true d_ext)."""
    xi1 = tr.xi1
    e1 = tr.x - tr.z1
    e4 = tr.d_ext - tr.z4
    # NaN before the first ECU output and in FAULT; inf without a barrier
    finite_k = np.isfinite(tr.k) & ((tr.mode == RUN) | (tr.mode == DEGRADED))
    margin = tr.k - np.abs(xi1)
    m: dict[str, float] = {
        "rmse_xi1_m": _rms(xi1),
        "iae_xi1": float(np.sum(np.abs(xi1)) * T),
        "iae_xi1_samples": float(np.sum(np.abs(xi1))),
        "max_abs_xi1_m": float(np.max(np.abs(xi1))),
        "min_margin_m": float(np.min(margin[finite_k])) if finite_k.any() else math.inf,
        "violations": int(np.sum(np.abs(xi1[finite_k]) >= tr.k[finite_k])),
        "std_u_A": float(np.std(tr.u)),
        "iae_u": float(np.sum(np.abs(tr.u)) * T),
        "iae_u_samples": float(np.sum(np.abs(tr.u))),
        "rmse_e1_m": _rms(e1),
        "max_e1_m": _max_abs(e1),
        "rmse_e4": _rms(e4),
        "max_e4": _max_abs(e4),
        "iae_e4": float(np.nansum(np.abs(e4)) * T),
        "hf_frac": band_fraction(xi1, T, 130.0, 180.0),
        "degraded_s": float(np.sum(tr.mode == DEGRADED) * T),
        "fault_s": float(np.sum(tr.mode == FAULT) * T),
        "barrier_clamps": int(np.sum(tr.clamped)),
    }
    m["osc_rms_m"] = math.sqrt(m["hf_frac"]) * m["rmse_xi1_m"] if math.isfinite(m["hf_frac"]) else math.nan
    m["min_pressure_Pa"] = float(min(np.min(tr.Pp), np.min(tr.Pr))) if tr.Pp.size else math.nan
    if step_window is not None:
        m.update(step_metrics(tr, T, step_window))
    elif force_step_window is not None:
        m.update(step_metrics(tr, T, force_step_window, target="d_ext"))
    return m


MODE_NAMES = ("INIT", "RUN", "DEGRADED", "FAULT")


def mode_summary(mode: np.ndarray, T: float, changes: list[tuple[int, int, int]]) -> dict[str, object]:
    """Time in each mode (s, over the samples) and the transitions [(t_s, slot, mode), ...]."""
    return {
        "time_s": {n: float(np.sum(mode == i) * T) for i, n in enumerate(MODE_NAMES)},
        "transitions": [[t * 1e-6, k, MODE_NAMES[md]] for t, k, md in changes],
    }
