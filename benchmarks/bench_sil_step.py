"""Cost of one firmware step through cffi, and the same observer step in a Python fixed-point library.

Measured in one run, medians of 5 repetitions:
- ``ecu_step`` (model + PABESO + DBLF-CFBC) per call from Python through cffi (ABI mode), on
  precomputed input structs; the same through ``SilEcu.step`` (with the SI <-> fixed-point
  conversion of the bench); and batched: N steps in one C call (a small loop compiled here with
  the firmware sources at -O2), i.e. the step's own cost without the Python call;
- the PABESO observer step alone (``pabeso_step``: bandwidth law, innovation, one RK4 step) per
  call through cffi, against the peer: the same step (innovation held, RK4 over the four states in
  the firmware's Q formats: z Q31/Q29/Q22/Q20, gains Q24/Q16/Q12/Q8, alpha_h Q15, beta_h Q25,
  rounding to nearest and saturation after every product) written with apytypes' APyFixed.
Prints ns per step and the ratio peer / C in the same run.
Run: .venv/bin/python benchmarks/bench_sil_step.py   (needs: pip install apytypes)
"""

from __future__ import annotations

import math
import statistics
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path

from ecu_emulator.config import DEFAULT
from ecu_emulator.ecu.interface import Reference
from ecu_emulator.ecu.sil.build import FIRMWARE_DIR, find_c_compiler
from ecu_emulator.ecu.sil.ffi import header_cdef, load_firmware
from ecu_emulator.ecu.sil.fw_config import build_config
from ecu_emulator.ecu.sil.task import SilEcu, new_config
from plant_sim.sensors import Measurement

N = 2000
BATCH_C = r"""
#include "ecu.h"
void bench_batch(ecu_t *e, const ecu_in_t *in, ecu_out_t *out, uint32_t n);
void bench_batch(ecu_t *e, const ecu_in_t *in, ecu_out_t *out, uint32_t n)
{
    uint32_t k;
    for (k = 0U; k < n; k++) { ecu_step(e, &in[k], out); }
}
"""


def median_ns(f, number: int) -> float:  # type: ignore[no-untyped-def]
    return statistics.median(timeit.repeat(f, number=1, repeat=5)) / number * 1e9


def inputs(ffi, n: int):  # type: ignore[no-untyped-def]
    arr = ffi.new("ecu_in_t[]", n)
    for k in range(n):
        t = k * 1e-3
        x = 0.05 * math.sin(math.pi * t)
        arr[k].x_L_nm = round(x * 1e9 + 3e3 * math.sin(7 * t))
        arr[k].p_p_pa, arr[k].p_r_pa = 5_600_000, 12_000_000
        arr[k].x_d = round(x * 2**31)
        arr[k].v_d = round(0.05 * math.pi * math.cos(math.pi * t) * 2**29)
        arr[k].a_d = round(-(math.pi**2) * x * 2**22)
        arr[k].k, arr[k].r_us, arr[k].have_sample = k, 1000 * k, 1
        arr[k].echo_valid = arr[k].echo_age_valid = 1 if k > 0 else 0
        arr[k].echo_src, arr[k].echo_age_us = max(k - 1, 0), 1000
    return arr


def build_batch_lib() -> str:
    tmp = Path(tempfile.mkdtemp(prefix="aseha-bench-"))
    (tmp / "batch.c").write_text(BATCH_C)
    srcs = [*sorted(str(p) for p in (FIRMWARE_DIR / "src").glob("*.c")), str(FIRMWARE_DIR / "generated" / "aseha.c")]
    so = tmp / "libbatch.so"
    subprocess.run(
        [
            find_c_compiler(),
            "-std=c99",
            "-O2",
            "-shared",
            "-fPIC",
            f"-I{FIRMWARE_DIR / 'src'}",
            f"-I{FIRMWARE_DIR / 'generated'}",
            str(tmp / "batch.c"),
            *srcs,
            "-o",
            str(so),
        ],
        check=True,
    )
    return str(so)


class PeerObserver:
    """PABESO's propagate (innovation held, one RK4 step) in APyFixed, firmware formats."""

    def __init__(self) -> None:
        import apytypes as ap

        self.ap = ap
        self.fmt = ((1, 31), (3, 29), (10, 22), (12, 20))  # (int_bits, frac_bits) of z1..z4, 32 bit
        f = ap.APyFixed.from_float
        self.z = [f(v, int_bits=i, frac_bits=q) for v, (i, q) in zip((0.01, 0.1, 0.0, 3.0), self.fmt, strict=True)]
        self.g = [
            f(v, int_bits=32 - q, frac_bits=q)
            for v, q in zip((60.0, 1350.0, 13500.0, 50625.0), (24, 16, 12, 8), strict=True)
        ]
        self.alpha = f(-17917.0, int_bits=17, frac_bits=15)
        self.beta = f(-12.2, int_bits=7, frac_bits=25)
        self.b = f(-107.6, int_bits=12, frac_bits=20)  # gamma u + d_phy, Q20
        self.h = f(1e-3, int_bits=1, frac_bits=31)
        self.h2 = f(5e-4, int_bits=1, frac_bits=31)
        self.h6 = f(1e-3 / 6, int_bits=1, frac_bits=31)
        self.two = f(2.0, int_bits=3, frac_bits=0)
        self.y = f(0.010001, int_bits=1, frac_bits=31)

    def q(self, v, i):  # type: ignore[no-untyped-def]
        ib, fb = self.fmt[i]
        return v.cast(
            int_bits=ib, frac_bits=fb, quantization=self.ap.QuantizationMode.RND_INF, overflow=self.ap.OverflowMode.SAT
        )

    def rhs(self, z2, z3, z4, e):  # type: ignore[no-untyped-def]
        g = self.g
        return (
            self.q(z2 + g[0] * e, 0),
            self.q(z3 + g[1] * e, 1),
            self.q(self.alpha * z2 + self.beta * z3 + z4 + self.b + g[2] * e, 2),
            self.q(g[3] * e, 3),
        )

    def step(self) -> None:
        z = self.z
        e = self.q(self.y - z[0], 0)
        k1 = self.rhs(z[1], z[2], z[3], e)
        k2 = self.rhs(*(self.q(z[i] + self.h2 * k1[i], i) for i in (1, 2, 3)), e)
        k3 = self.rhs(*(self.q(z[i] + self.h2 * k2[i], i) for i in (1, 2, 3)), e)
        k4 = self.rhs(*(self.q(z[i] + self.h * k3[i], i) for i in (1, 2, 3)), e)
        self.z = [self.q(z[i] + self.h6 * (k1[i] + self.two * (k2[i] + k3[i]) + k4[i]), i) for i in range(4)]


def main() -> None:
    fw = load_firmware()
    ffi, lib = fw.ffi, fw.lib
    cfg = new_config(fw, build_config(DEFAULT, "PABESO", "DBLF-CFBC", None))
    ecu = ffi.new("ecu_t *")
    lib.ecu_init(ecu, cfg)
    z0 = ffi.new("int32_t[4]", [0, round(0.05 * math.pi * 2**29), 0, 0])
    ins = inputs(ffi, N)
    out = ffi.new("ecu_out_t *")

    def per_call() -> None:
        lib.ecu_reset(ecu, z0)
        step = lib.ecu_step
        for k in range(N):
            step(ecu, ins + k, out)

    sil = SilEcu(DEFAULT, "PABESO", "DBLF-CFBC")
    refs = [
        Reference(0.05 * math.sin(math.pi * k * 1e-3), 0.05 * math.pi * math.cos(math.pi * k * 1e-3), 0.0, 0.0)
        for k in range(N)
    ]
    meas = [Measurement(r.x + 3e-6, 5.6e6, 1.2e7) for r in refs]

    def per_call_sil() -> None:
        sil.reset((0.0, 0.05 * math.pi, 0.0, 0.0))
        for k in range(N):
            sil.step(k * 1e-3, refs[k], meas[k])

    bffi_cdef, _ = header_cdef()
    from cffi import FFI

    bffi = FFI()
    bffi.cdef(bffi_cdef + "\nvoid bench_batch(ecu_t *e, const ecu_in_t *in, ecu_out_t *out, uint32_t n);")
    blib = bffi.dlopen(build_batch_lib())
    bcfg = new_config(type(fw)(bffi, blib, fw.macros, fw.path), build_config(DEFAULT, "PABESO", "DBLF-CFBC", None))
    becu = bffi.new("ecu_t *")
    blib.ecu_init(becu, bcfg)
    bins = bffi.new("ecu_in_t[]", N)
    bffi.memmove(bins, ffi.buffer(ins), ffi.sizeof("ecu_in_t") * N)
    bout = bffi.new("ecu_out_t *")
    bz0 = bffi.new("int32_t[4]", list(z0))

    def batched() -> None:
        blib.ecu_reset(becu, bz0)
        blib.bench_batch(becu, bins, bout, N)

    # observer alone: pabeso_step through cffi
    obs = ffi.new("pabeso_t *")
    lib.pabeso_init(obs, ffi.addressof(cfg, "obs"))
    terms = ffi.new("aseha_terms_t *")
    est = ffi.new("pabeso_est_t *")
    lib.aseha_model_step(ffi.addressof(ecu, "model"), round(0.01 * 2**31), 5_600_000, 12_000_000, terms)

    def obs_calls() -> None:
        lib.pabeso_reset(obs, z0)
        st = lib.pabeso_step
        g = terms.gamma_pos
        for k in range(N):
            st(obs, ins[k].x_d, 5_600_000, 12_000_000, terms, g, 3_000_000, est)

    try:
        peer = PeerObserver()
    except ImportError:
        print("apytypes is not installed (pip install apytypes): the peer is skipped", file=sys.stderr)
        peer = None

    r = {
        "ecu_step via cffi, per call": median_ns(per_call, N),
        "ecu_step via SilEcu.step (SI conversion)": median_ns(per_call_sil, N),
        "ecu_step batched in C (N per call)": median_ns(batched, N),
        "pabeso_step via cffi, per call": median_ns(obs_calls, N),
    }
    n_peer = 200
    if peer is not None:
        r["pabeso step in apytypes (peer)"] = median_ns(lambda: [peer.step() for _ in range(n_peer)], n_peer)
    print(f"firmware step cost, medians of 5 x {N} steps (default set, deadzone)")
    for k, v in r.items():
        print(f"  {k:<44} {v:10.0f} ns")
    overhead = r["ecu_step via cffi, per call"] - r["ecu_step batched in C (N per call)"]
    print(f"  {'cffi call overhead per ecu_step':<44} {overhead:10.0f} ns")
    if peer is not None:
        ratio = r["pabeso step in apytypes (peer)"] / r["pabeso_step via cffi, per call"]
        print(f"  {'ratio peer / C observer step (cffi per call)':<44} {ratio:10.1f} x")


if __name__ == "__main__":
    main()
