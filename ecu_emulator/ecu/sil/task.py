"""SIL: the fixed-point firmware (firmware/src) built for the host and run through cffi.

``SilEcu`` implements the ``EcuAlgorithm`` protocol of ``ecu.interface`` with the C ECU task
(``ecu_step`` of firmware/src/ecu.c): each ``task(TaskInput)`` fills ``ecu_in_t`` (the slot, the
release time, the sample or none, the echo) and returns the ``EcuOutput`` with the firmware's mode
and horizon. The host library is built on first use (``ecu.sil.build``:
make, cached, rebuilt when a source changes) and bound by ``ecu.sil.ffi.load_firmware()``, the
loader the CAN layer shares.

The conversion SI <-> fixed point at the boundary is the sensor / CAN quantization, not part of
the firmware: x_L is rounded to 1 nm, the pressures to 1 Pa (the ECU input formats: CAN carries
multiples of 200 nm and 400 Pa, so a CAN decode is exact in them), the reference to its Q formats
(x_d Q31 m, x_d' Q29 m/s, x_d'' Q22 m/s^2, x_d''' Q20 m/s^3); u comes back in integer nA.
``quantize_inputs`` and ``output`` are that conversion in Python; ``task`` runs it in C, in the
same call as ``ecu_step`` (``bench_ecu_step_si``, firmware/host/bench_ecu.c, host library only),
with the same roundings of the same doubles (tests/test_sil_boundary.py).

The firmware implements the observers PABESO, SESO, VBESO and the controllers DBLF-CFBC, FBLF,
ABLF (CNISMC has no firmware implementation: run it with the MIL backend).
"""

from __future__ import annotations

import functools
import math
import struct
from typing import Any

from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.interface import EcuOutput, Reference, TaskInput
from ecu_emulator.ecu.sil.ffi import Firmware, load_firmware, struct_reader
from ecu_emulator.ecu.sil.fw_config import CONTROLLERS, LAWS, build_config
from plant_sim.params import PlantParams

# Q formats of the ECU I/O (ecu.h)
Q_X, Q_V, Q_A, Q_J = 31, 29, 22, 20
Q_Z = (31, 29, 22, 20)
Q_W = 23
Q_PL = 4
Q_GAMMA = 38
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
FLAG_BARRIER, FLAG_U_SAT = 0x0008, 0x0010
MODE_FAULT = 3  # ECU_MODE_FAULT (ecu.h)
U32 = 2**32


class SilUnsupportedError(ValueError):
    """An observer or controller the firmware does not implement."""


_POW2 = tuple(2.0**f for f in range(64))
_INV = tuple(2.0**-f for f in range(64))  # exact inverses: x * 2^-f == x / 2^f
_S_X, _S_W, _S_PL = _INV[Q_X], _INV[Q_W], _INV[Q_PL]  # the output scales, read once
_S_Z0, _S_Z1, _S_Z2, _S_Z3 = (_INV[f] for f in Q_Z)


def q(value: float, frac: int) -> int:
    """round(value * 2^frac) saturated to int32 (ties away from zero, as the firmware rounds)."""
    s = value * _POW2[frac]  # exact: a power-of-two scaling
    if -2147483648.5 < s < 2147483647.5:  # also false for NaN
        return int(s + 0.5) if s >= 0.0 else -int(0.5 - s)
    if not math.isfinite(value):
        return INT32_MAX if value > 0 else (INT32_MIN if value < 0 else 0)
    return INT32_MAX if s > 0 else INT32_MIN


def sat_round(value: float) -> int:
    return q(value, 0)


def fill_struct(target: Any, values: dict[str, Any]) -> None:
    """Write a nested dict (fw_config.build_config) into a cffi struct."""
    for key, v in values.items():
        if isinstance(v, dict):
            fill_struct(getattr(target, key), v)
        elif isinstance(v, list):
            arr = getattr(target, key)
            for i, x in enumerate(v):
                arr[i] = x
        else:
            setattr(target, key, v)


def new_config(fw: Firmware, values: dict[str, Any]) -> Any:
    cfg = fw.ffi.new("aseha_config_t *")
    fill_struct(cfg, values)
    return cfg


def check_supported(observer: str, controller: str) -> tuple[str, str]:
    obs, ctl = observer.upper(), controller.upper()
    if ctl in ("DBLF", "PROPOSED"):
        ctl = "DBLF-CFBC"
    if obs not in LAWS or ctl not in CONTROLLERS:
        raise SilUnsupportedError(
            f"the firmware (SIL) implements observers {', '.join(LAWS)} and controllers {', '.join(CONTROLLERS)}; "
            f"{observer} + {controller} runs only on the float reference (backend mil)"
        )
    return obs, ctl


class SilEcu:
    """The firmware's ECU task behind the ``EcuAlgorithm`` protocol (SI floats in and out)."""

    def __init__(
        self,
        ps: ParamSet,
        observer: str,
        controller: str,
        nominal: PlantParams | None = None,
        fw: Firmware | None = None,
    ) -> None:
        self.observer, self.controller = check_supported(observer, controller)
        self.fw = fw if fw is not None else load_firmware()
        self.T = ps.ecu.T
        self.cfg = new_config(self.fw, build_config(ps, self.observer, self.controller, nominal))
        ffi = self.fw.ffi
        self.ecu = ffi.new("ecu_t *")
        self.inp = ffi.new("ecu_in_t *")
        self.out = ffi.new("ecu_out_t *")
        self._z0 = ffi.new("int32_t[4]")
        self._o: Any = ffi.new("double[]", self.fw.macros["BENCH_ECU_O_N"])  # SI outputs of a release
        n_o = self.fw.macros["BENCH_ECU_O_N"]
        self._read_o = functools.partial(struct.Struct(f"={n_o}d").unpack_from, ffi.buffer(self._o))
        self._read_out = struct_reader(ffi, self.out, ("mode", "horizon_us", "flags"))
        self.fw.lib.ecu_init(self.ecu, self.cfg)

    def reset(self, z0: tuple[float, float, float, float]) -> None:
        for i in range(4):
            self._z0[i] = q(z0[i], Q_Z[i])
        self.fw.lib.ecu_reset(self.ecu, self._z0)

    def quantize_reference(self, ref: Reference) -> None:
        i = self.inp
        i.x_d = q(ref.x, Q_X)
        i.v_d = q(ref.v, Q_V)
        i.a_d = q(ref.a, Q_A)
        i.j_d = q(ref.j, Q_J)

    def quantize_inputs(self, inp: TaskInput) -> None:
        """Fill ``ecu_in_t`` from a release: the sample (or none), the reference, the slot, the
        release time and the echo (slots and times modulo 2^32, as the ECU's counters wrap)."""
        i = self.inp
        m = inp.meas
        if m is not None:
            i.x_L_nm = sat_round(m.x_L * 1e9)
            i.p_p_pa = sat_round(m.P_p)
            i.p_r_pa = sat_round(m.P_r)
            i.have_sample = 1
        else:
            i.x_L_nm = i.p_p_pa = i.p_r_pa = 0
            i.have_sample = 0
        self.quantize_reference(inp.ref)
        i.k = inp.k % U32
        i.r_us = inp.r_us % U32
        e = inp.echo
        if e is not None:
            i.echo_valid = 1
            i.echo_src = e.src % U32
            i.echo_age_valid = 0 if e.age_us is None else 1
            i.echo_age_us = 0 if e.age_us is None else max(0, min(e.age_us, U32 - 1))
        else:
            i.echo_valid = i.echo_src = i.echo_age_valid = i.echo_age_us = 0

    def task(self, inp: TaskInput) -> EcuOutput:
        """One release: ``quantize_inputs``, ``ecu_step`` and ``output`` in one call of the host
        helper ``bench_ecu_step_si`` (firmware/host/bench_ecu.c: the same roundings of the same
        doubles; tests/test_sil_boundary.py checks it against those Python references)."""
        step = self.fw.lib.bench_ecu_step_si  # looked up each time: PIL records through a stand-in lib
        m, r, e = inp.meas, inp.ref, inp.echo
        if e is None:
            ev = es = eav = ea = 0
        else:
            ev, es = 1, e.src % U32
            a = e.age_us
            if a is None:
                eav, ea = 0, 0
            else:  # clamped to [0, 2^32 - 1] (comparisons: cheaper than min/max calls)
                eav, ea = 1, (a if 0 <= a < U32 else (0 if a < 0 else U32 - 1))
        x, pp, pr, have = (0.0, 0.0, 0.0, 0) if m is None else (m.x_L, m.P_p, m.P_r, 1)
        o = self._o
        step(
            self.ecu,
            self.inp,
            self.out,
            x,
            pp,
            pr,
            have,
            r.x,
            r.v,
            r.a,
            r.j,
            inp.k % U32,
            inp.r_us % U32,
            ev,
            es,
            eav,
            ea,
            o,
        )
        return self.result()

    def result(self) -> EcuOutput:
        """The ``EcuOutput`` of the last ``bench_ecu_step_si`` (its SI doubles and the mode, flags
        and horizon it left in ``ecu_out_t``), whoever called it: ``task``, or the bench's C path
        of the ECU node (``bench/ecu_node_c.py``). Both read in one unpack each."""
        o = self._read_o()
        mode, horizon, flags = self._read_out()
        # positional, in EcuOutput's field order: u, k, xi1, clamped, saturated, z, w, w_d, P_L, mode, horizon
        return EcuOutput(
            o[0],
            o[1],
            o[2],
            bool(flags & FLAG_BARRIER),
            bool(flags & FLAG_U_SAT),
            o[3:7],
            o[7],
            o[8],
            o[9],
            mode,
            horizon,
        )

    def output(self) -> EcuOutput:
        o = self.out
        oz = o.z
        flags = o.flags
        mode = int(o.mode)
        # positional, in EcuOutput's field order: u, k, xi1, clamped, saturated, z, w, w_d, P_L, mode, horizon
        return EcuOutput(
            o.u_nA * 1e-9,
            math.nan if mode == MODE_FAULT else o.k * _S_X,
            o.xi1 * _S_X,
            bool(flags & FLAG_BARRIER),
            bool(flags & FLAG_U_SAT),
            (oz[0] * _S_Z0, oz[1] * _S_Z1, oz[2] * _S_Z2, oz[3] * _S_Z3),
            o.w * _S_W,
            o.w_d * _S_W,
            o.P_L * _S_PL,
            mode,
            int(o.horizon_us),
        )

    @property
    def flags(self) -> int:
        return int(self.out.flags)

    @property
    def mode(self) -> int:
        return int(self.out.mode)
