"""``CPlant``: ``plant_sim.Plant`` whose RK4 and right-hand side run in C
(``firmware/host/bench_plant.c``, through the SIL's one loader), giving the very same doubles: the
C evaluates Plant.rhs and Plant.advance operation for operation. The disturbance profiles are
evaluated in C too when every part of them is one of plant_sim's Zero, Step, Sine, Noise and Sum
(``compile_profile``: the same doubles as their ``value``); a profile of any other type (a
subclass included: it may override ``value``) is evaluated here, by its own Python code, at the
stage times Plant.advance would use, and so is any call at a time where one of the C's profiles
would raise in Python (a noise time that is not finite, an infinite sine argument): the C refuses
it and Python raises as Plant does. Everything else (jerk, the state as a list) is Plant's.
tests/test_plant_c.py shows the profile values, states, times, start rates and right-hand sides
equal bit for bit; the bench's reference traces pin whole runs.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ecu_emulator.bench.common import true_d_ext
from ecu_emulator.ecu.sil.ffi import Firmware
from plant_sim.disturbance import Disturbances, Noise, Profile, Sine, Step, Sum, Zero
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, PlantLimitError
from plant_sim.third_order import ThirdOrderModel

TrueDExt = Callable[[float, Sequence[float], float, Sequence[float]], tuple[float, float]]
"""``(t, s, u_cmd, rate) -> (acceleration, d_ext)``: ``common.true_d_ext`` of one plant and model."""


def _exact(x: object) -> float | None:
    """``x`` as a double if it is a float or an int the double holds exactly (a profile computes
    with it as that double), else None; None for NaN too: which of two NaNs an operation passes
    on depends on the order of its operands, which a C compiler may swap (a NaN made by the
    profile itself, from a NaN time or an invalid operation, is the only NaN there and so the
    same)."""
    if type(x) is float:
        return x if x == x else None
    if type(x) is int:
        try:
            f = float(x)
        except OverflowError:
            return None
        return f if f == x else None
    return None


def compile_profile(fw: Firmware, prof: Profile) -> tuple[Any, int, list[Any]] | None:
    """``prof`` as a ``bench_profile_t`` node array (pre-order, node 0 the root), its node count
    and the objects it points into (keep them alive with it); None if a part is of a type the C
    does not describe (exact types only), has a parameter that is not a plain float or int or is
    NaN (``_exact``; NaN noise samples likewise), or the sums nest deeper than the C evaluates."""
    ffi, m = fw.ffi, fw.macros
    rows: list[dict[str, Any]] = []
    keep: list[Any] = []
    max_depth = m["BENCH_PROFILE_MAX_DEPTH"]

    def add(q: Profile, depth: int) -> int | None:
        i = len(rows)
        row: dict[str, Any]
        if type(q) is Zero:
            row = {"kind": m["BENCH_PROFILE_ZERO"]}
        elif type(q) is Step:
            a, on, off = _exact(q.amplitude), _exact(q.t_on), _exact(q.t_off)
            if a is None or on is None or off is None:
                return None
            row = {"kind": m["BENCH_PROFILE_STEP"], "amplitude": a, "t_on": on, "t_off": off}
        elif type(q) is Sine:
            a, f, ph = _exact(q.amplitude), _exact(q.freq_hz), _exact(q.phase)
            if a is None or f is None or ph is None:
                return None
            row = {"kind": m["BENCH_PROFILE_SINE"], "amplitude": a, "freq_hz": f, "phase": ph}
        elif type(q) is Noise:
            hold, s = _exact(q.hold), q._samples
            if (
                hold is None
                or type(s) is not np.ndarray
                or s.dtype != np.float64
                or s.ndim != 1
                or not s.flags.c_contiguous
                or not 1 <= len(s) < 2**32
                or bool(np.isnan(s).any())
            ):
                return None
            buf = ffi.from_buffer("double[]", s)
            keep.append(buf)  # (which keeps the array alive)
            row = {"kind": m["BENCH_PROFILE_NOISE"], "hold": hold, "samples": buf, "n_samples": len(s)}
        elif type(q) is Sum:
            if depth >= max_depth:
                return None
            row = {"kind": m["BENCH_PROFILE_SUM"]}
            rows.append(row)
            prev: dict[str, Any] = row
            link = "first"
            for part in q.parts:
                j = add(part, depth + 1)
                if j is None:
                    return None
                prev[link] = j
                prev, link = rows[j], "next"
            return i
        else:
            return None
        rows.append(row)
        return i

    if add(prof, 0) is None:
        return None
    nodes = ffi.new("bench_profile_t[]", len(rows))
    for node, row in zip(nodes, rows, strict=True):
        for k, v in row.items():
            setattr(node, k, v)
    return nodes, len(rows), keep


class CPlant(Plant):
    def __init__(self, fw: Firmware, p: PlantParams, dist: Disturbances | None = None) -> None:
        super().__init__(p, dist, "rk4")
        self._ffi, self._rk4 = fw.ffi, fw.lib.bench_plant_rk4
        c: Any = fw.ffi.new("bench_plant_t *")
        c.tau, c.umax, c.kq = self._tau, self._umax, self._kq
        c.Ps, c.P0, c.Ap, c.Ar = self._Ps, self._P0, self._Ap, self._Ar
        c.cip, c.cep, c.be, c.B = self._cip, self._cep, self._be, self._B
        c.mg, c.inv_m, c.Vp0, c.Vr0 = self._mg, self._inv_m, self._Vp0, self._Vr0
        c.c_li, c.jerk_flow, c.remark2 = self._c_li, self._jerk_flow, 1 if self._remark2 else 0
        self._c = c
        self._sbuf = fw.ffi.new("double[5]")
        # the state list the last advance made from _sbuf (which still holds its doubles): the next
        # advance from that very list skips loading it (every writer of s replaces the list)
        self._s_out: list[float] | None = None
        self._rbuf = fw.ffi.new("double[5]")  # rhs's state (not _sbuf, which keeps the state)
        self._tbuf = fw.ffi.new("double[1]")
        self._rate = fw.ffi.new("double[5]")
        self._rhs = fw.lib.bench_plant_rhs
        self._rate_at = fw.ffi.new("double[5]")
        self._jval = fw.ffi.new("double[1]")
        self._jptr: Any = self._jval if self._jerk is not None else fw.ffi.NULL
        self._cap = 0
        self._x_stroke = p.x_stroke
        self._fbuf: Any = fw.ffi.NULL
        self._jbuf: Any = fw.ffi.NULL
        # the profiles in C where it describes them all (None: evaluated here, in Python)
        self._rk4_d, self._rhs_d = fw.lib.bench_plant_rk4_dist, fw.lib.bench_plant_rhs_dist
        self._d: Any = None
        self._keep: list[Any] = []
        d: Any = fw.ffi.new("bench_disturbances_t *")
        for name, channel, used in (
            ("force", self.dist.force, self._force is not None),
            ("jerk", self.dist.jerk, self._jerk is not None),
        ):
            if used:  # (else NULL: as Plant, 0.0 is subtracted for no force, nothing added for no jerk)
                compiled = compile_profile(fw, channel)
                if compiled is None:
                    return
                nodes, count, keep = compiled
                setattr(d, name, nodes)
                setattr(d, f"n_{name}", count)
                self._keep += [nodes, *keep]
        self._d = d

    def rhs(self, t: float, s: Sequence[float], u_cmd: float) -> tuple[float, float, float, float, float]:
        """Plant.rhs in C (the disturbances evaluated in C, or here at ``t``)."""
        sb, out = self._rbuf, self._rate_at
        sb[0:5] = s
        if self._d is None or self._rhs_d(self._c, self._d, t, sb, u_cmd, out):
            if self._jerk is not None:  # Python's profiles (raising where they raise)
                self._jval[0] = self._jerk(t)
            self._rhs(self._c, sb, u_cmd, self._force(t) if self._force is not None else 0.0, self._jptr, out)
        return tuple(out)  # five doubles

    def _grow_buffers(self, n: int) -> None:
        """Disturbance buffers for the 2 n + 1 stage times of n substeps (the caller checks the size)."""
        self._cap = 2 * n + 1
        self._fbuf = self._ffi.new("double[]", self._cap) if self._force is not None else self._ffi.NULL
        self._jbuf = self._ffi.new("double[]", self._cap) if self._jerk is not None else self._ffi.NULL

    def _advance_py(self, u_cmd: float, h: float, substeps: int, t: float) -> None:
        """The advance of the state buffer from ``t`` (the time buffer gets the new time) with the
        profiles evaluated in Python."""
        h2 = 0.5 * h
        force, jerk = self._force, self._jerk
        if force is None and jerk is None:
            for _ in range(substeps):
                t += h
        else:
            if 2 * substeps + 1 > self._cap:
                self._grow_buffers(substeps)
            fb, jb = self._fbuf, self._jbuf
            times = []
            for _ in range(substeps):  # t_j, t_j + h/2; the last stage's t_j + h is t_(j+1)
                times.append(t)
                times.append(t + h2)
                t += h
            times.append(t)
            if force is not None:
                fb[0 : len(times)] = [force(tt) for tt in times]
            if jerk is not None:
                jb[0 : len(times)] = [jerk(tt) for tt in times]
        self._rk4(self._c, self._sbuf, u_cmd, h, substeps, self._fbuf, self._jbuf, self._rate)
        self._tbuf[0] = t

    def advance(self, u_cmd: float, period: float, substeps: int) -> None:
        h = period / substeps
        sb, tb, rate = self._sbuf, self._tbuf, self._rate
        if self.s is not self._s_out:
            sb[0:5] = self.s
        tb[0] = self.t
        if self._d is None or self._rk4_d(self._c, self._d, sb, tb, u_cmd, h, substeps, rate):
            # (nothing written) Python's profiles, raising where they raise
            self._advance_py(u_cmd, h, substeps, self.t)
        self.start_rate = tuple(rate)  # iterating a double[5]: its 5 values, as ffi.unpack reads them
        self.s = self._s_out = s = list(sb)
        self.t = t = tb[0]
        if abs(s[0]) > self._x_stroke:
            raise PlantLimitError(f"piston left its stroke: x_L = {s[0]:.4f} m at t = {t:.4f} s")


def make_plant(fw: Firmware | None, p: PlantParams, dist: Disturbances | None = None) -> Plant:
    """The C-integrated plant where the host library is there, else plant_sim's own."""
    return CPlant(fw, p, dist) if fw is not None else Plant(p, dist)


def make_true_d_ext(fw: Firmware | None, plant: Plant, model: ThirdOrderModel) -> TrueDExt:
    """``common.true_d_ext`` of ``plant`` against ``model``, with the model's terms in C
    (``bench_model_d_ext``: the same doubles, tests/test_plant_c.py) where the host library is
    there. The plant's jerk and the current acting are Python's. A result that is not finite is
    computed again in Python: which NaN comes out of two depends on the order of operands, which
    the C compiler may swap, and where a chamber volume is 0 Python raises ZeroDivisionError and
    the C divides (a state beyond the nominal model's stroke)."""
    if fw is None:
        return functools.partial(true_d_ext, plant, model)
    mp = model.p
    m: Any = fw.ffi.new("bench_model_t *")
    m.Ap, m.Ar, m.Vp0, m.Vr0 = mp.A_p, mp.A_r, mp.V_p0, mp.V_r0
    m.B, m.mL, m.Ps, m.P0, m.g, m.cep = mp.B, mp.m_L, mp.P_s, mp.P_0, mp.g, mp.c_ep
    m.bm, m.cl0, m.gq, m.beta0 = model.derived_constants()
    f = fw.lib.bench_model_d_ext
    jerk_from_rate = plant.jerk_from_rate
    lag = plant.p.tau_sv > 0.0
    lo, hi = -plant.p.u_max, plant.p.u_max

    def d_ext(t: float, s: Sequence[float], u_cmd: float, rate: Sequence[float]) -> tuple[float, float]:
        acc = rate[1]
        u = s[4] if lag else min(max(u_cmd, lo), hi)  # as true_d_ext
        d: float = f(m, s[0], s[1], s[2], s[3], acc, jerk_from_rate(t, rate), u)
        if not -math.inf < d < math.inf:
            return true_d_ext(plant, model, t, s, u_cmd, rate)
        return acc, d

    return d_ext
