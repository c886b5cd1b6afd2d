"""SIL: the fixed-point firmware (firmware/src) built for the host and run through cffi.

``SilEcu`` implements the ``EcuAlgorithm`` protocol of ``ecu_algorithm.py`` with the C ECU task
(``ecu_step`` of firmware/src/ecu.c). The host library is built on first use by
``ecu_emulator.firmware_build.build_host_library()`` (make, cached, rebuilt when a source changes)
and loaded in cffi ABI mode; the cdef is read from the firmware's own public headers, and the
struct sizes are checked against the library (``ecu_abi_size``), so the Python view of the
structs cannot silently disagree with the C one.

The conversion SI <-> fixed point at the boundary is the sensor / CAN quantization, not part of
the firmware: x_L is rounded to 1 nm, the pressures to 1 Pa (the ECU input formats: CAN carries
multiples of 200 nm and 400 Pa, so a CAN decode is exact in them), the reference to its Q formats
(x_d Q31 m, x_d' Q29 m/s, x_d'' Q22 m/s^2, x_d''' Q20 m/s^3); u comes back in integer nA.

The firmware implements the observers PABESO, SESO, VBESO and the controllers DBLF-CFBC, FBLF,
ABLF (CNISMC has no firmware implementation: run it with the MIL backend).
"""

from __future__ import annotations

import math
import re
import shutil
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ecu_emulator.config import ParamSet
from ecu_emulator.ecu_algorithm import EcuOutput
from ecu_emulator.firmware_build import FIRMWARE_DIR, build_host_library
from ecu_emulator.fw_config import CONTROLLERS, LAWS, build_config
from ecu_emulator.reference.controllers import Reference
from plant_sim.params import PlantParams
from plant_sim.sensors import Measurement

SRC = FIRMWARE_DIR / "src"
PUBLIC_HEADERS = ("aseha_config.h", "aseha_model.h", "pabeso.h", "dblf_cfbc.h", "ecu.h")
ABI_STRUCTS = (
    "aseha_config_t",
    "ecu_t",
    "ecu_in_t",
    "ecu_out_t",
    "aseha_terms_t",
    "pabeso_t",
    "pabeso_est_t",
    "dblf_cfbc_t",
    "dblf_out_t",
    "dblf_in_t",
)

# Q formats of the ECU I/O (ecu.h)
Q_X, Q_V, Q_A, Q_J = 31, 29, 22, 20
Q_Z = (31, 29, 22, 20)
Q_W = 23
Q_PL = 4
Q_GAMMA = 38
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
FLAG_BARRIER, FLAG_U_SAT = 0x0008, 0x0010


class SilUnsupportedError(ValueError):
    """An observer or controller the firmware does not implement."""


_POW2 = tuple(2.0**f for f in range(64))
_INV = tuple(2.0**-f for f in range(64))  # exact inverses: x * 2^-f == x / 2^f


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


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.DOTALL)
    return re.sub(r"//[^\n]*", " ", text)


def header_cdef(headers: tuple[str, ...] = PUBLIC_HEADERS) -> tuple[str, dict[str, int]]:
    """The declarations of the public headers for cffi, and their integer #defines."""
    decls: list[str] = []
    macros: dict[str, int] = {}
    for name in headers:
        text = _strip_comments((SRC / name).read_text())
        for line in text.splitlines():
            s = line.strip()
            if s.startswith("#"):
                m = re.match(r"#define\s+(\w+)\s+\(?\s*(?:\(\w+\))?\s*(-?(?:0x[0-9A-Fa-f]+|\d+))[Uu]?\s*\)?\s*$", s)
                if m:
                    macros[m.group(1)] = int(m.group(2), 0)
                continue
            # cffi's ABI mode reads a global only if it is not declared const
            decls.append(line.replace("extern const ", "extern "))
    return "\n".join(decls), macros


@dataclass(frozen=True)
class Firmware:
    ffi: Any
    lib: Any
    macros: dict[str, int]
    path: Path


_lock = threading.Lock()
_loaded: dict[int, Firmware] = {}


def load_firmware() -> Firmware:
    """Build (if needed) and load the host library; one cffi handle per build of the library."""
    from cffi import FFI

    path = build_host_library()
    stamp = path.stat().st_mtime_ns
    with _lock:
        fw = _loaded.get(stamp)
        if fw is not None:
            return fw
        # dlopen caches by path: load each build from its own copy so a rebuild takes effect
        tmp = Path(tempfile.mkdtemp(prefix="aseha-sil-"))
        copy = tmp / f"libaseha_fw-{stamp}.so"
        shutil.copyfile(path, copy)
        ffi = FFI()
        cdef, macros = header_cdef()
        ffi.cdef(cdef)
        lib = ffi.dlopen(str(copy))
        for i, name in enumerate(ABI_STRUCTS):
            c_size, py_size = int(lib.ecu_abi_size(i)), ffi.sizeof(name)
            if c_size != py_size:
                raise RuntimeError(f"firmware ABI mismatch: sizeof({name}) is {c_size} in C, {py_size} in cffi")
        fw = Firmware(ffi, lib, macros, copy)
        _loaded[stamp] = fw
        return fw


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

    def __init__(self, ps: ParamSet, observer: str, controller: str, nominal: PlantParams | None = None) -> None:
        self.observer, self.controller = check_supported(observer, controller)
        self.fw = load_firmware()
        self.T = ps.ecu.T
        self.cfg = new_config(self.fw, build_config(ps, self.observer, self.controller, nominal))
        ffi = self.fw.ffi
        self.ecu = ffi.new("ecu_t *")
        self.inp = ffi.new("ecu_in_t *")
        self.out = ffi.new("ecu_out_t *")
        self._z0 = ffi.new("int32_t[4]")
        self.fw.lib.ecu_init(self.ecu, self.cfg)

    def reset(self, z0: tuple[float, float, float, float]) -> None:
        for i in range(4):
            self._z0[i] = q(z0[i], Q_Z[i])
        self.fw.lib.ecu_reset(self.ecu, self._z0)

    def quantize_inputs(self, t: float, ref: Reference, meas: Measurement) -> None:
        i = self.inp
        i.x_L_nm = sat_round(meas.x_L * 1e9)
        i.p_p_pa = sat_round(meas.P_p)
        i.p_r_pa = sat_round(meas.P_r)
        i.x_d = q(ref.x, Q_X)
        i.v_d = q(ref.v, Q_V)
        i.a_d = q(ref.a, Q_A)
        i.j_d = q(ref.j, Q_J)
        i.tick = max(0, min(round(t / self.T), 2**32 - 1))

    def step(self, t: float, ref: Reference, meas: Measurement) -> EcuOutput:
        self.quantize_inputs(t, ref, meas)
        self.fw.lib.ecu_step(self.ecu, self.inp, self.out)
        return self.output()

    def output(self) -> EcuOutput:
        o = self.out
        oz = o.z
        flags = o.flags
        return EcuOutput(
            u=o.u_nA * 1e-9,
            k=o.k * _INV[Q_X],
            xi1=o.xi1 * _INV[Q_X],
            clamped=bool(flags & FLAG_BARRIER),
            saturated=bool(flags & FLAG_U_SAT),
            z=(oz[0] * _INV[Q_Z[0]], oz[1] * _INV[Q_Z[1]], oz[2] * _INV[Q_Z[2]], oz[3] * _INV[Q_Z[3]]),
            w=o.w * _INV[Q_W],
            w_d=o.w_d * _INV[Q_W],
            P_L=o.P_L * _INV[Q_PL],
        )

    @property
    def flags(self) -> int:
        return int(self.out.flags)

    @property
    def mode(self) -> int:
        return int(self.out.mode)
