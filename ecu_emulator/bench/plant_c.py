"""``CPlant``: ``plant_sim.Plant`` whose RK4 and right-hand side run in C
(``firmware/host/bench_plant.c``, through the SIL's one loader), giving the very same doubles: the
C evaluates Plant.rhs and Plant.advance operation for operation, the disturbance profiles are
evaluated here, by their own Python code, at the stage times Plant.advance would use. Everything
else (jerk, the state as a list) is Plant's. tests/test_plant_c.py shows the states, times, start
rates and right-hand sides equal bit for bit; the bench's reference traces pin whole runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ecu_emulator.ecu.sil.ffi import Firmware
from plant_sim.disturbance import Disturbances
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, PlantLimitError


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
        self._rate = fw.ffi.new("double[5]")
        self._rhs = fw.lib.bench_plant_rhs
        self._rate_at = fw.ffi.new("double[5]")
        self._jval = fw.ffi.new("double[1]")
        self._jptr: Any = self._jval if self._jerk is not None else fw.ffi.NULL
        self._cap = 0
        self._x_stroke = p.x_stroke
        self._fbuf: Any = fw.ffi.NULL
        self._jbuf: Any = fw.ffi.NULL

    def rhs(self, t: float, s: Sequence[float], u_cmd: float) -> tuple[float, float, float, float, float]:
        """Plant.rhs in C (the disturbances evaluated here at ``t``)."""
        sb, out = self._sbuf, self._rate_at
        sb[0:5] = s
        if self._jerk is not None:
            self._jval[0] = self._jerk(t)
        self._rhs(self._c, sb, u_cmd, self._force(t) if self._force is not None else 0.0, self._jptr, out)
        return tuple(out)  # five doubles

    def _grow_buffers(self, n: int) -> None:
        """Disturbance buffers for the 2 n + 1 stage times of n substeps (the caller checks the size)."""
        self._cap = 2 * n + 1
        self._fbuf = self._ffi.new("double[]", self._cap) if self._force is not None else self._ffi.NULL
        self._jbuf = self._ffi.new("double[]", self._cap) if self._jerk is not None else self._ffi.NULL

    def advance(self, u_cmd: float, period: float, substeps: int) -> None:
        h = period / substeps
        h2 = 0.5 * h
        t = self.t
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
        sb, rate = self._sbuf, self._rate
        sb[0:5] = self.s
        self._rk4(self._c, sb, u_cmd, h, substeps, self._fbuf, self._jbuf, rate)
        self.start_rate = tuple(rate)  # iterating a double[5]: its 5 values, as ffi.unpack reads them
        self.s = s = list(sb)
        self.t = t
        if abs(s[0]) > self._x_stroke:
            raise PlantLimitError(f"piston left its stroke: x_L = {s[0]:.4f} m at t = {t:.4f} s")


def make_plant(fw: Firmware | None, p: PlantParams, dist: Disturbances | None = None) -> Plant:
    """The C-integrated plant where the host library is there, else plant_sim's own."""
    return CPlant(fw, p, dist) if fw is not None else Plant(p, dist)
