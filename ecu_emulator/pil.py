"""PIL: the firmware on a Cortex-M4 (QEMU ``mps2-an386``), bit-exact with the host build.

1. ``record()`` runs closed loops over the virtual bus with the SIL backend and records every
   call the ECU node makes into the firmware (ECU task and CAN layer, through cffi) together with
   what each call returned: a recording proxy is put in front of the cffi ``lib`` of ``SilEcu``
   and ``CCanLayer`` (from outside: ``bus_bench.make_ecu`` / ``make_can_layer`` are patched for
   the duration of the run). After every ``ecu_can_note_release`` the proxy also records an
   ``ecu_can_sensors`` call at the same instant, and after every run the CAN layer's counters.
2. The calls become a vector file (firmware/targets/cortex-m4/README.md documents the format), the
   results the SIL produced an expected-output file in the replayer's output format.
3. The same replayer C file, built natively and for the M4, replays the vectors; ``run_pil()``
   compares QEMU's output with the host's byte for byte and the host's with the SIL's.
4. The integration skeleton (firmware/targets/cortex-m4/app) runs under QEMU on the frames and
   references of a timer-released run; its transmitted frames and final counters are compared
   with the ones the SIL node packed. The skeleton sends the ECU's mode, the bench's ECU node
   always RUN: where they differ (a DEGRADED step) the expected frame is re-packed with the ECU's
   mode by the host replayer, and ``node_mode_overrides`` counts such frames.

``run_pil()`` returns ``{"vectors", "mismatches", "first_mismatch", ...}``; ``main()`` prints it as
JSON (exit 0 when there is no mismatch, 1 when there is one, 2 when a tool is missing or a build
fails, with one line on stderr naming the cause).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import shutil
import struct
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ecu_emulator.ecu.sil.build import FIRMWARE_DIR

TARGET_DIR = FIRMWARE_DIR / "targets" / "cortex-m4"
BUILD_DIR = FIRMWARE_DIR / "build" / "cortex-m4"
QEMU = "qemu-system-arm"
ARM_CC = "arm-none-eabi-gcc"
MAGIC_IN, MAGIC_OUT, VERSION = b"PILV", b"PILO", 2

# name -> (op code, argument words, result words); the same table as replay.c's OPS
OPS: dict[str, tuple[int, int, int]] = {
    "ecu_init": (0x01, 0, 2),
    "ecu_reset": (0x02, 4, 1),
    "ecu_step": (0x03, 14, 15),
    "can_init": (0x10, 4, 1),
    "can_rx": (0x11, 5, 1),
    "can_note_release": (0x12, 1, 3),
    "can_sensors": (0x13, 1, 12),
    "can_pack_valve": (0x14, 2, 3),
    "can_pack_status1": (0x15, 3, 3),
    "can_pack_status2": (0x16, 2, 3),
    "can_counters": (0x17, 0, 8),
    "can_set_sensor_counter": (0x18, 1, 1),
}
OP_NAMES = {code: name for name, (code, _, _) in OPS.items()}
# application skeleton stimulus / output records (app/README in the target directory)
APP_OPS: dict[str, tuple[int, int]] = {  # name -> (op code, words)
    "app_start": (0x40, 5),  # release (0 arrival, 1 timer), period_us, bridge_us, phase_us, grid_phase_us
    "app_frame": (0x41, 5),  # id, dlc, data[0..3], data[4..7], t_us
    "app_tick": (0x42, 1),  # t_us of a release the node made
    "app_ref": (0x43, 5),  # x_d, v_d, a_d, j_d, slot k
    "app_end": (0x44, 0),
    "app_tx": (0x50, 4),  # output: id, len, data[0..3], data[4..7]
    "app_counters": (0x51, 8),  # output: ecu_can_counters_t
    # output: timed releases, task ticks lo/hi, max, rx irqs, rx ticks lo/hi, errors, stack bytes
    "app_timing": (0x52, 9),
    "app_task": (0x53, 4),  # output: releases, bridged, late, mode changes
}
FRAME_IDS = {"can_pack_valve": 0x100, "can_pack_status1": 0x300, "can_pack_status2": 0x301}


@dataclass(frozen=True)
class Run:
    """One recorded closed-loop run: scenario, task release and the bus conditions
    (``BusOptions`` of ecu_emulator/bench/over_bus.py); ``duration`` overrides the scenario's."""

    scenario: str
    release: str = "arrival"
    latency_ms: float = 0.0
    loss: float = 0.0
    sensor_dropout: tuple[float, float] | None = None
    duration: float | None = None

    @property
    def label(self) -> str:
        parts = [self.scenario, self.release]
        if self.latency_ms or self.loss:
            parts.append(f"latency {self.latency_ms:g} ms, loss {self.loss:g}")
        if self.sensor_dropout is not None:
            parts.append(f"sensor dropout {self.sensor_dropout[0]:g}-{self.sensor_dropout[1]:g} s")
        return ", ".join(parts)


RunLike = Run | tuple[str, str]
DEFAULT_RUNS: tuple[Run, ...] = (
    Run("step", "arrival"),
    Run("force-step", "timer"),
    # delayed and lossy bus: echoes of older commands, a 2 ms+ horizon, bridged slots
    Run("step", "arrival", latency_ms=2.0, loss=0.05, duration=2.0),
    # 200 ms without sensors: bridging, DEGRADED, FAULT (u_safe) and the return to RUN
    Run("step", "arrival", sensor_dropout=(1.0, 1.2), duration=2.0),
)
M32 = 0xFFFFFFFF


class PilError(RuntimeError):
    """A tool is missing, a build failed or a program on the target did not complete."""


Record = tuple[int, tuple[int, ...], tuple[int, ...]]  # op code, argument words, result words


@dataclass
class Segment:
    """The calls of one closed-loop run."""

    scenario: str
    release: str
    records: list[Record] = field(default_factory=list)
    diverged: str | None = None
    label: str = ""

    @property
    def steps(self) -> int:
        return sum(1 for op, _, _ in self.records if op == OPS["ecu_step"][0])

    def coverage(self) -> dict[str, Any]:
        """What the run exercised: steps per mode, bridged steps, echoes, largest horizon, and
        the mode transitions (from, to) in order, consecutive repeats merged."""
        steps = [(a, r) for op, a, r in self.records if op == OPS["ecu_step"][0]]
        modes: dict[str, int] = {}
        trans: list[tuple[int, int]] = []
        prev = None
        for _, r in steps:
            modes[MODE_NAMES[r[12] & 3]] = modes.get(MODE_NAMES[r[12] & 3], 0) + 1
            if prev is not None and r[12] != prev and (not trans or trans[-1] != (prev, r[12])):
                trans.append((prev, r[12]))
            prev = r[12]
        return {
            "modes": modes,
            "bridged": sum(1 for a, _ in steps if a[9] == 0),
            "echoes": sum(a[10] for a, _ in steps),
            "max_horizon_us": max((r[13] for _, r in steps), default=0),
            "transitions": sorted({f"{MODE_NAMES[a & 3]}->{MODE_NAMES[b & 3]}" for a, b in trans}),
        }


MODE_NAMES = ("INIT", "RUN", "DEGRADED", "FAULT")


@dataclass
class Recording:
    segments: list[Segment]

    @property
    def records(self) -> list[Record]:
        return [r for s in self.segments for r in s.records]

    @property
    def steps(self) -> int:
        return sum(s.steps for s in self.segments)


def _le32(b: Any) -> int:
    return int(b[0]) | int(b[1]) << 8 | int(b[2]) << 16 | int(b[3]) << 24


def _frame_words(dlc: int, out: Any) -> tuple[int, int, int]:
    return (dlc, _le32(out[0:4]), _le32(out[4:8]))


class _RecordingLib:
    """Stands in for a cffi ``lib``: records the calls named in ``_hooks``, passes the rest on."""

    def __init__(self, lib: Any, ffi: Any, seg: Segment) -> None:
        self._lib, self._ffi, self._seg = lib, ffi, seg
        self._sens: Any = ffi.new("ecu_can_sensors_t *") if _has_type(ffi, "ecu_can_sensors_t") else None

    def _add(self, name: str, args: Sequence[int], res: Sequence[int]) -> None:
        code, n_in, n_out = OPS[name]
        a, r = tuple(v & M32 for v in args), tuple(v & M32 for v in res)
        if len(a) != n_in or len(r) != n_out:
            raise AssertionError(f"{name}: {len(a)}/{len(r)} words, expected {n_in}/{n_out}")
        self._seg.records.append((code, a, r))

    def __getattr__(self, name: str) -> Any:
        hook: Callable[..., Any] | None = getattr(self, f"_hook_{name}", None)
        return hook if hook is not None else getattr(self._lib, name)

    # -- ECU task --------------------------------------------------------------------------
    def _hook_ecu_reset(self, ecu: Any, z0: Any) -> None:
        self._lib.ecu_reset(ecu, z0)
        self._add("ecu_reset", [z0[i] for i in range(4)], [ecu.mode])

    def _add_step(self, i: Any, o: Any) -> None:
        """One ecu_step: its ecu_in_t and ecu_out_t as words."""
        args = [i.x_L_nm, i.p_p_pa, i.p_r_pa, i.x_d, i.v_d, i.a_d, i.j_d, i.k, i.r_us, i.have_sample]
        args += [i.echo_valid, i.echo_src, i.echo_age_valid, i.echo_age_us]
        res = [o.u_nA, o.u_raw_nA, o.k, o.xi1, *[o.z[j] for j in range(4)]]
        res += [o.w, o.w_d, o.P_L, o.gamma, o.mode, o.horizon_us, o.flags]
        self._add("ecu_step", args, res)

    def _hook_ecu_step(self, ecu: Any, i: Any, o: Any) -> None:
        self._lib.ecu_step(ecu, i, o)  # reads i only
        self._add_step(i, o)

    def _hook_bench_ecu_step_si(self, ecu: Any, i: Any, o: Any, *si_and_out: Any) -> None:
        """SilEcu's one call (the boundary conversion around ecu_step): recorded as the ecu_step
        it makes, with the integers it gave and got (it leaves them in i and o)."""
        self._lib.bench_ecu_step_si(ecu, i, o, *si_and_out)
        self._add_step(i, o)

    # -- CAN layer -------------------------------------------------------------------------
    def _hook_ecu_can_rx(self, ecu: Any, fid: int, dlc: int, data: Any, now: int) -> int:
        args = [fid, dlc, _le32(data[0:4]), _le32(data[4:8]), now]
        st = int(self._lib.ecu_can_rx(ecu, fid, dlc, data, now))
        self._add("can_rx", args, [st])
        return st

    def _hook_ecu_can_note_release(self, ecu: Any, now: int) -> None:
        self._lib.ecu_can_note_release(ecu, now)
        self._add("can_note_release", [now], [ecu.cnt.stale, ecu.release_counter, ecu.stale_latched])
        s = self._sens
        self._lib.ecu_can_sensors(ecu, now, s)
        res = [s.x_l_raw, s.p_p_raw, s.p_r_raw, s.rx_time_us, s.age_us, s.seq, s.counter, s.lost, s.valid, s.stale]
        self._add("can_sensors", [now], [*res, s.cmd_counter, s.cmd_age_raw])

    def _hook_ecu_can_set_sensor_counter(self, ecu: Any, counter: int) -> None:
        self._lib.ecu_can_set_sensor_counter(ecu, counter)
        self._add("can_set_sensor_counter", [counter], [ecu.release_counter])

    def _pack(self, name: str, fn: str, ecu: Any, args: list[int], out: Any) -> int:
        dlc = int(getattr(self._lib, fn)(ecu, *args, out))
        self._add(name, args, _frame_words(dlc, out))
        return dlc

    def _hook_ecu_can_pack_valve_command(self, ecu: Any, u: int, mode: int, out: Any) -> int:
        return self._pack("can_pack_valve", "ecu_can_pack_valve_command", ecu, [u, mode], out)

    def _hook_ecu_can_pack_status1(self, ecu: Any, mode: int, xi1: int, z4: int, out: Any) -> int:
        return self._pack("can_pack_status1", "ecu_can_pack_status1", ecu, [mode, xi1, z4], out)

    def _hook_ecu_can_pack_status2(self, ecu: Any, w: int, k: int, out: Any) -> int:
        return self._pack("can_pack_status2", "ecu_can_pack_status2", ecu, [w, k], out)


def _has_type(ffi: Any, name: str) -> bool:
    try:
        ffi.typeof(name)
    except Exception:  # cffi raises CDefError / FFIError
        return False
    return True


def _counters(ecu: Any) -> list[int]:
    c = ecu.cnt
    return [c.unknown_id, c.wrong_dlc, c.crc_error, c.repeated, c.wrong_sequence, c.range, c.stale, c.lost]


@contextlib.contextmanager
def _recording(seg: Segment) -> Iterator[list[Any]]:
    """Patch the bench's factories so that the ECU it builds records into ``seg``."""
    from unittest import mock

    from ecu_emulator.bench import over_bus as bus_bench
    from ecu_emulator.ecu.sil.can_layer import CCanLayer
    from ecu_emulator.ecu.sil.task import SilEcu

    layers: list[Any] = []

    def make_ecu(backend: str, ps: Any, observer: str, controller: str) -> Any:
        if backend != "sil":
            raise PilError(f"PIL records SIL runs, not {backend!r}")
        algo = SilEcu(ps, observer, controller)
        fw = algo.fw
        default = fw.ffi.addressof(fw.lib, "aseha_config_default")
        size = fw.ffi.sizeof("aseha_config_t")
        if bytes(fw.ffi.buffer(algo.cfg, size)) != bytes(fw.ffi.buffer(default, size)):
            raise PilError("the replayer runs the default configuration; this run's differs from it")
        seg.records.append((OPS["ecu_init"][0], (), (int(algo.ecu.mode), int(algo.ecu.cfg_ok))))
        algo.fw = dataclasses.replace(fw, lib=_RecordingLib(fw.lib, fw.ffi, seg))
        return algo

    def make_can_layer(backend: str, stale_us: int = 3000) -> Any:
        layer = CCanLayer(stale_us)
        c = layer.ecu.cfg
        cfg = (c.stale_timeout_us, c.x_l_abs_max_raw & M32, c.p_min_raw, c.p_max_raw)
        seg.records.append((OPS["can_init"][0], cfg, (0,)))
        layer.lib = _RecordingLib(layer.lib, layer.ffi, seg)
        layers.append(layer)
        return layer

    with (
        mock.patch.object(bus_bench, "make_ecu", make_ecu),
        mock.patch.object(bus_bench, "make_can_layer", make_can_layer),
    ):
        yield layers


def as_run(r: RunLike) -> Run:
    return r if isinstance(r, Run) else Run(r[0], r[1])


def record(runs: Sequence[RunLike] = DEFAULT_RUNS, duration: float | None = None) -> Recording:
    """Closed-loop SIL runs over the bus (``Run`` or (scenario name, release ``arrival`` |
    ``timer``)); ``duration`` overrides every run's."""
    from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
    from ecu_emulator.config import DEFAULT
    from ecu_emulator.options import RELEASES, choice
    from ecu_emulator.scenario import load_scenario

    segments: list[Segment] = []
    for run in map(as_run, runs):
        sc = load_scenario(run.scenario)
        dur = duration if duration is not None else run.duration
        if dur is not None:
            sc = dataclasses.replace(sc, duration=dur)
        seg = Segment(run.scenario, run.release, label=run.label)
        with _recording(seg) as layers:
            opts = BusOptions(
                release=choice("release", run.release, RELEASES),
                latency_ms=run.latency_ms,
                loss=run.loss,
                sensor_dropout=run.sensor_dropout,
            )
            res = run_over_bus(sc, DEFAULT, backend="sil", opts=opts)
        seg.diverged = res.diverged
        seg.records.append((OPS["can_counters"][0], (), tuple(_counters(layers[0].ecu))))
        segments.append(seg)
    return Recording(segments)


# -- files ------------------------------------------------------------------------------------
def _rec_bytes(op: int, words: Sequence[int]) -> bytes:
    return struct.pack(f"<BBH{len(words)}I", op, 0, 4 * len(words), *words)


def vector_bytes(records: Sequence[Record]) -> bytes:
    return MAGIC_IN + struct.pack("<I", VERSION) + b"".join(_rec_bytes(op, a) for op, a, _ in records)


def expected_bytes(records: Sequence[Record]) -> bytes:
    return MAGIC_OUT + struct.pack("<I", VERSION) + b"".join(_rec_bytes(op, r) for op, _, r in records)


def parse_output(data: bytes, magic: bytes = MAGIC_OUT) -> list[tuple[int, tuple[int, ...]]]:
    """Records of an output file; PilError if it is malformed."""
    if data[:4] != magic or struct.unpack_from("<I", data, 4)[0] != VERSION:
        raise PilError("output file has no valid header")
    out: list[tuple[int, tuple[int, ...]]] = []
    pos = 8
    while pos < len(data):
        if pos + 4 > len(data):
            raise PilError(f"output file truncated at byte {pos}")
        op, _, n = struct.unpack_from("<BBH", data, pos)
        if pos + 4 + n > len(data):
            raise PilError(f"output file truncated in the record at byte {pos}")
        out.append((op, struct.unpack_from(f"<{n // 4}I", data, pos + 4)))
        pos += 4 + n
    return out


OutRecord = tuple[int, tuple[int, ...]]  # op code, result words


def compare(expected: Sequence[OutRecord], got: Sequence[OutRecord], what: str) -> tuple[int, dict[str, Any] | None]:
    """(number of records that differ, counting missing/extra ones; the first difference)."""
    bad, first = abs(len(expected) - len(got)), None
    for i, (e, g) in enumerate(zip(expected, got, strict=False)):
        if e != g:
            bad += 1
            if first is None:
                g_words = [g[0], *g[1]] if g[0] != e[0] else list(g[1])
                first = {"comparison": what, "record": i, "op": _op_name(e[0]), "expected": list(e[1]), "got": g_words}
    if first is None and len(expected) != len(got):
        n = min(len(expected), len(got))
        first = {"comparison": what, "record": n, "op": None, "expected": len(expected), "got": len(got)}
    return bad, first


def _op_name(code: int) -> str:
    return OP_NAMES.get(code) or next((n for n, (c, _) in APP_OPS.items() if c == code), f"0x{code:02x}")


# -- the application skeleton's stimulus and expected transmissions ----------------------------
@dataclass(frozen=True)
class NodeTiming:
    """The ECU node's time base of a run (ecu_node.py; BusOptions' defaults)."""

    period_us: int = 1000
    bridge_us: int = 1500
    phase_us: int = 500
    grid_phase_us: int = 0


def app_stimulus(seg: Segment, timing: NodeTiming = NodeTiming()) -> tuple[bytes, list[OutRecord]]:
    """The frames the ECU received (with their time stamps), the reference of every slot the task
    ran for and the instant of every release of a recorded run, for the skeleton; and the frames
    (then the CAN counters and the task counters) the SIL node transmitted, in the app's output
    format. The reference of a release is queued right after the previous release."""
    code = {name: c for name, (c, _) in APP_OPS.items()}
    release = 1 if seg.release == "timer" else 0
    start = (release, timing.period_us, timing.bridge_us, timing.phase_us, timing.grid_phase_us)
    recs: list[tuple[int, Sequence[int]]] = [(code["app_start"], start)]
    tx: list[OutRecord] = []
    by_code = {c: n for n, (c, _, _) in OPS.items()}
    ref_pos, release_us = 1, 0
    releases = bridged = changes = 0
    mode = 0
    for op, args, res in seg.records:
        name = by_code[op]
        if name == "can_rx":
            recs.append((code["app_frame"], args))
        elif name == "can_note_release":
            release_us = args[0]
        elif name == "ecu_step":
            recs.insert(ref_pos, (code["app_ref"], (*args[3:7], args[7])))
            recs.append((code["app_tick"], (release_us,)))
            ref_pos = len(recs)
            releases += 1
            bridged += 1 - args[9]
            changes += int(res[12] != mode)
            mode = res[12]
        elif name in FRAME_IDS:
            tx.append((code["app_tx"], (FRAME_IDS[name], res[0], res[1], res[2])))
        elif name == "can_counters":
            tx.append((code["app_counters"], res))
    recs.append((code["app_end"], ()))
    late = -1  # the node's late count is not in the recording: the task's is reported, not compared
    tx.append((code["app_task"], (releases, bridged, late & M32, changes)))
    data = MAGIC_IN + struct.pack("<I", VERSION) + b"".join(_rec_bytes(op, a) for op, a in recs)
    return data, tx


# -- building and running ------------------------------------------------------------------------
def _tool(name: str, hint: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise PilError(f"PIL needs `{name}`, which is not on PATH ({hint})")
    return path


def build(opt: str = "O2") -> dict[str, Path]:
    """Build the host replayer and the M4 programs; paths by name."""
    _tool("make", "Debian: apt-get install make")
    _tool(ARM_CC, "Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    proc = subprocess.run(["make", "-s", "-C", str(TARGET_DIR), f"OPT={opt}", "all"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise PilError(f"PIL build failed: {(proc.stderr or proc.stdout).strip().splitlines()[-1:]}")
    m4 = BUILD_DIR / f"m4-{opt}"
    return {
        "host_replay": BUILD_DIR / "host" / "pil_replay",
        "replay": m4 / "pil_replay.elf",
        "bench": m4 / "pil_bench.elf",
        "app": m4 / "pil_app.elf",
    }


def qemu(elf: Path, inp: Path, out: Path, icount: str | None = None, timeout: float = 120.0) -> int:
    """Run ``elf`` on mps2-an386 with semihosting arguments ``pil IN OUT``; its exit code."""
    exe = _tool(QEMU, "Debian: apt-get install qemu-system-arm")
    for p in (inp, out):
        if " " in str(p) or "," in str(p):
            raise PilError(f"semihosting arguments cannot hold spaces or commas: {p}")
    cmd = [exe, "-M", "mps2-an386", "-cpu", "cortex-m4", "-display", "none", "-monitor", "none", "-serial", "none"]
    if icount is not None:
        cmd += ["-icount", icount]
    cmd += ["-semihosting-config", f"enable=on,target=native,arg=pil,arg={inp},arg={out}", "-kernel", str(elf)]
    try:
        return subprocess.run(cmd, capture_output=True, timeout=timeout).returncode
    except subprocess.TimeoutExpired as exc:
        raise PilError(f"{elf.name} under QEMU did not finish in {timeout:.0f} s") from exc


def _host(exe: Path, inp: Path, out: Path) -> int:
    return subprocess.run([str(exe), str(inp), str(out)], capture_output=True, timeout=120).returncode


def run_pil(
    runs: Sequence[RunLike] = DEFAULT_RUNS, duration: float | None = None, work: Path | None = None
) -> dict[str, Any]:
    """Record, replay on the host and under QEMU, run the skeleton, compare; figures as a dict."""
    exes = build()
    rec = record(runs, duration)
    with contextlib.ExitStack() as stack:
        wdir = work if work is not None else Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="aseha-pil-")))
        wdir.mkdir(parents=True, exist_ok=True)
        vec = wdir / "vectors.bin"
        vec.write_bytes(vector_bytes(rec.records))
        sil = parse_output(expected_bytes(rec.records))
        h_out, q_out = wdir / "host.out", wdir / "qemu.out"
        rc_h = _host(exes["host_replay"], vec, h_out)
        rc_q = qemu(exes["replay"], vec, q_out)
        if rc_h != 0 or rc_q != 0:
            raise PilError(f"replayer exit codes: host {rc_h}, QEMU {rc_q} (README.md lists them)")
        host = parse_output(h_out.read_bytes())
        bad_hs, first_hs = compare(sil, host, "host replayer vs SIL (cffi)")
        bad_qh, first_qh = compare(host, parse_output(q_out.read_bytes()), "QEMU vs host replayer")
        identical = h_out.read_bytes() == q_out.read_bytes()
        app = run_app(exes["app"], rec, wdir)
    firsts = [f for f in (first_hs, first_qh, app["first_mismatch"]) if f is not None]
    return {
        "vectors": len(rec.records),
        "steps": rec.steps,
        "runs": [
            {"run": s.label, "scenario": s.scenario, "release": s.release, "records": len(s.records)}
            | {"steps": s.steps, "diverged": s.diverged, **s.coverage()}
            for s in rec.segments
        ],
        "mismatches": bad_hs + bad_qh + app["mismatches"],
        "first_mismatch": firsts[0] if firsts else None,
        "host_vs_sil_mismatches": bad_hs,
        "qemu_vs_host_mismatches": bad_qh,
        "qemu_output_identical": identical,
        "app": app,
    }


def run_app(elf: Path, rec: Recording, wdir: Path) -> dict[str, Any]:
    """The skeleton under QEMU on every recorded run; its transmitted frames and counters against
    the SIL node's (the task's late count is reported, not compared: the node's is not recorded)."""
    runs: list[dict[str, Any]] = []
    frames = bad = 0
    first: dict[str, Any] | None = None
    timing: list[tuple[int, ...]] = []
    for i, seg in enumerate(rec.segments):
        inp, out = wdir / f"app{i}.bin", wdir / f"app{i}.out"
        data, expected = app_stimulus(seg)
        inp.write_bytes(data)
        # -icount shift=3,sleep=off: the idle time to the next SysTick is skipped (deterministic)
        rc = qemu(elf, inp, out, icount="shift=3,sleep=off")
        got = parse_output(out.read_bytes()) if out.exists() and out.stat().st_size >= 8 else []
        timing += [w for op, w in got if op == APP_OPS["app_timing"][0]]
        task = next((w for op, w in got if op == APP_OPS["app_task"][0]), None)
        got = [(op, w) for op, w in got if op != APP_OPS["app_timing"][0]]
        if task is not None:  # the late count is the task's own (not in the recording)
            got = [(op, (*w[:2], M32, w[3]) if op == APP_OPS["app_task"][0] else w) for op, w in got]
        n_bad, f = compare(expected, got, f"application skeleton (QEMU) vs SIL node, {seg.label}")
        if rc != 0:
            n_bad = max(n_bad, 1)
            f = f or {"comparison": f"application skeleton, {seg.label}", "exit_code": rc}
        n_frames = sum(1 for op, _ in expected if op == APP_OPS["app_tx"][0])
        runs.append(
            {"run": seg.label, "frames": n_frames, "exit_code": rc, "mismatches": n_bad}
            | ({"releases": task[0], "bridged": task[1], "late": task[2], "mode_changes": task[3]} if task else {})
        )
        frames += n_frames
        bad += n_bad
        first = first or f
    res: dict[str, Any] = {"frames": frames, "mismatches": bad, "first_mismatch": first, "runs": runs}
    res["exit_code"] = max((abs(r["exit_code"]) for r in runs), default=0)
    if timing:
        w = [sum(t[j] for t in timing) for j in range(9)]
        res["timing_ticks"] = {
            "releases": w[0],
            "task": w[1] + (w[2] << 32),
            "task_max": max(t[3] for t in timing),
            "rx_irqs": w[4],
            "rx": w[5] + (w[6] << 32),
            "errors": w[7],
            "stack_bytes": max(t[8] for t in timing),
        }
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="aseha firmware pil", description="Firmware on a Cortex-M4 under QEMU vs the host build."
    )
    ap.add_argument("--json", action="store_true", help="print the result as JSON (default: a summary)")
    ap.add_argument("--keep", type=Path, default=None, help="write the vector and output files to this directory")
    args = ap.parse_args(argv)
    try:
        if args.keep is not None:
            args.keep.mkdir(parents=True, exist_ok=True)
        res = run_pil(work=args.keep)
    except (PilError, OSError) as exc:
        print(f"pil: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res))
    else:
        print(f"PIL: {res['vectors']} vectors ({res['steps']} ECU steps), {res['mismatches']} mismatches")
        hs, qh = res["host_vs_sil_mismatches"], res["qemu_vs_host_mismatches"]
        print(f"  host replayer vs SIL: {hs}, QEMU vs host: {qh}")
        app = res["app"]
        print(f"  application skeleton: {app['frames']} frames, {app['mismatches']} mismatches")
        if res["first_mismatch"]:
            print(f"  first mismatch: {json.dumps(res['first_mismatch'])}")
    return 0 if res["mismatches"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
