"""The C virtual ECU of firmware/targets/linux (``aseha-ecu-linux``): build, bad input, and the
closed receive -> release -> transmit path fed with real PlantSensors frames in real time.

This kernel has no CAN, so the logic tests use the build's driver seam: ``aseha-ecu-linux-fd-san``
(ASan + UBSan) is the same program with the SocketCAN driver replaced by one end of an AF_UNIX
SOCK_SEQPACKET pair (one ``struct can_frame`` per datagram, stamped by the kernel when sent, as vcan
stamps a frame). The test holds the other end: it sends PlantSensors frames (codec.encode_plant_sensors,
alive counters 1, 2, 3, ... one period apart) and reads back what the ECU transmits. The test marked
``vcan`` runs the SocketCAN build on vcan0 against the same sender (``make test-vcan``, in the VM).
"""

from __future__ import annotations

import itertools
import json
import math
import signal
import socket
import struct
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import pytest
from conftest import C_WARN, c_compiler, makefile_flags, missing, require_tool

from ecu_emulator.canbus import codec

ROOT = Path(__file__).resolve().parents[1]
FW = ROOT / "firmware"
LINUX_DIR = FW / "targets" / "linux"
OUT = FW / "build" / "linux"
SENSORS_ID, VALVE_ID, STATUS1_ID, STATUS2_ID = 0x110, 0x100, 0x300, 0x301
FOREIGN_ID = 0x123
CAN_FRAME = struct.Struct("<IB3x8s")  # struct can_frame: can_id, len, pad, res0, len8_dlc, data
STATUS_EVERY = 10
IFACE = "vcan0"

Sent = tuple[float, int, bytes]  # (seconds after the start instant, id, data)


@pytest.fixture(scope="module")
def build() -> Path:
    require_tool("make")
    c_compiler()
    proc = subprocess.run(["make", "-s", "-C", str(FW), "linux", "linux-san"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return OUT


def _one_line_exit_2(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("aseha-ecu-linux: ")
    return lines[0]


def _run(binary: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(binary), *args], capture_output=True, text=True, timeout=60)


# --------------------------------------------------------------------------------------------
# build and bad input
# --------------------------------------------------------------------------------------------
def test_builds_with_the_firmware_warnings(build: Path) -> None:
    """The target compiles the firmware and its glue with firmware/Makefile's WARN (-Werror ...)."""
    assert makefile_flags("WARN", LINUX_DIR / "Makefile") == C_WARN
    assert "-Werror" in C_WARN and "-std=c99" in C_WARN
    for name in ("aseha-ecu-linux", "aseha-ecu-linux-san", "aseha-ecu-linux-fd-san"):
        assert (build / name).is_file(), name


def test_missing_interface_is_one_line_naming_it(build: Path) -> None:
    line = _one_line_exit_2(_run(build / "aseha-ecu-linux-san", "-i", "nosuchcan7", "-d", "0.1"))
    assert "nosuchcan7" in line
    # how to create it (or, on a kernel without CAN, where to run instead)
    assert "ip link add dev nosuchcan7 type vcan" in line or "tools/vm/run.sh" in line


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["-x"], "-x"),
        (["-i"], "-i"),
        ([], "-i IFACE"),
        (["-i", IFACE, "-r", "periodic"], "periodic"),
        (["-i", IFACE, "-d", "-1"], "-1"),
        (["-i", IFACE, "-A", "nan"], "nan"),
        (["-i", IFACE, "-F", "2Hz"], "2Hz"),
        (["-i", IFACE, "-e", "12x"], "12x"),
        (["-i", IFACE, "-e", "5"], "near now"),
        (["-i", IFACE, "stray"], "stray"),
    ],
)
def test_bad_option_is_one_line_exit_2(build: Path, args: list[str], word: str) -> None:
    assert word in _one_line_exit_2(_run(build / "aseha-ecu-linux-san", *args))


def _fw() -> Any:
    from ecu_emulator.ecu.sil.ffi import load_firmware

    return load_firmware()


def _config_bytes(T: float) -> bytes:
    """An aseha_config_t for the default set with period T, as cffi lays it out (the lead's path)."""
    from ecu_emulator.config import DEFAULT
    from ecu_emulator.ecu.sil.fw_config import build_config
    from ecu_emulator.ecu.sil.task import new_config

    fw = _fw()
    ps = replace(DEFAULT, ecu=replace(DEFAULT.ecu, T=T))
    cfg = new_config(fw, build_config(ps, "PABESO", "DBLF-CFBC"))
    return bytes(fw.ffi.buffer(cfg))


def test_wrong_size_config_file_is_refused(build: Path, tmp_path: Path) -> None:
    size = _fw().ffi.sizeof("aseha_config_t")
    good = _config_bytes(1e-3)
    assert len(good) == size
    for n in (0, size - 1, size + 1):
        f = tmp_path / f"cfg{n}.bin"
        f.write_bytes((good * 2)[:n])
        line = _one_line_exit_2(_run(build / "aseha-ecu-linux-san", "-i", IFACE, "-c", str(f)))
        assert str(f) in line and f"exactly {size} bytes" in line
    wrong_version = tmp_path / "v.bin"
    wrong_version.write_bytes(struct.pack("<I", 99) + good[4:])
    assert "layout version 99" in _one_line_exit_2(
        _run(build / "aseha-ecu-linux-san", "-i", IFACE, "-c", str(wrong_version))
    )
    absent = tmp_path / "absent.bin"
    assert str(absent) in _one_line_exit_2(_run(build / "aseha-ecu-linux-san", "-i", IFACE, "-c", str(absent)))


# --------------------------------------------------------------------------------------------
# the closed path through the fd driver
# --------------------------------------------------------------------------------------------
@dataclass
class EcuRun:
    result: dict[str, Any]
    received: list[tuple[int, bytes]]  # what the ECU transmitted, in order
    stderr: str
    returncode: int
    start_s: float  # CLOCK_REALTIME of the start instant the schedule is relative to


def _sensors(k: int, T: float) -> bytes:
    """PlantSensors of slot k: x_L on the default reference, plausible pressures, no echo yet."""
    x = 0.05 * math.sin(2.0 * math.pi * 0.5 * k * T)
    return codec.encode_plant_sensors(x, 9.0e6, 4.5e6, (k + 1) % 16)


def _pace(start_s: float, schedule: list[Sent], send: Callable[[int, bytes], object]) -> None:
    for offset, frame_id, data in schedule:
        delay = start_s + offset - time.time()
        if delay > 0:
            time.sleep(delay)
        send(frame_id, data)


def _read_into(sock: socket.socket, out: list[tuple[int, bytes]]) -> None:
    while True:
        try:
            rec = sock.recv(64)
        except OSError:
            return
        if not rec:
            return
        can_id, n, data = CAN_FRAME.unpack(rec)
        out.append((can_id, data[:n]))


def _run_fd(
    binary: Path,
    args: list[str],
    start_s: float,
    frames: list[Sent],
    *,
    stop: signal.Signals | None = signal.SIGTERM,
    linger_s: float = 0.05,
) -> EcuRun:
    """Start the fd build on one end of a socket pair, send ``frames`` (relative to ``start_s``,
    CLOCK_REALTIME s) from the other end paced in real time, read back what it sends, stop it with
    ``stop`` (None: it stops by itself, -d) and return its JSON."""
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    proc = subprocess.Popen(
        [str(binary), "-i", str(theirs.fileno()), *args],
        pass_fds=[theirs.fileno()],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    theirs.close()
    received: list[tuple[int, bytes]] = []
    th = threading.Thread(target=_read_into, args=(ours, received), daemon=True)
    th.start()
    try:
        _pace(start_s, frames, lambda i, d: ours.send(CAN_FRAME.pack(i, len(d), d.ljust(8, b"\0"))))
        time.sleep(linger_s)
        if stop is not None:
            proc.send_signal(stop)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    th.join(timeout=10)
    ours.close()
    assert proc.returncode == 0, err
    return EcuRun(json.loads(out), received, err, proc.returncode, start_s)


def _check_transmissions(run: EcuRun) -> list[codec.ValveCommandFrame]:
    """What holds for every run, however the sender kept its pace: every frame the ECU sent passes
    the E2E checks in sequence, one ValveCommand per release and an EcuStatus1/2 pair every 10th,
    each command is for a later slot than the previous one (SensorCounter advances: every slot
    runs at most once, and the bridging keeps up with the grid, so it never jumps 16), the first
    is in RUN, and DEGRADED comes only from bridged releases, which are all DEGRADED or FAULT (a
    sender silent for 20 slots puts the ECU in FAULT, which takes 20 samples to leave; without
    FAULT exactly the bridged releases are not in RUN). Returns the decoded ValveCommands."""
    r = run.result
    receivers = {i: codec.E2EReceiver(codec.message(i).name) for i in (VALVE_ID, STATUS1_ID, STATUS2_ID)}
    cmds: list[codec.ValveCommandFrame] = []
    n = {VALVE_ID: 0, STATUS1_ID: 0, STATUS2_ID: 0}
    for frame_id, data in run.received:
        assert frame_id in n, f"unexpected id 0x{frame_id:03X}"
        n[frame_id] += 1
        d = codec.decode(frame_id, data, receivers[frame_id])
        assert d.accepted and d.lost == 0, d.reason
        if frame_id == VALVE_ID:
            cmds.append(codec.decode_valve_command(data))
    assert r["tx_frames"] == len(run.received) and r["tx_full"] == 0 and r["tx_errors"] == 0
    assert n[VALVE_ID] == r["releases"] >= 1
    assert n[STATUS1_ID] == n[STATUS2_ID] == (r["releases"] + STATUS_EVERY - 1) // STATUS_EVERY
    for a, b in itertools.pairwise(cmds):
        assert (b.sensor_counter - a.sensor_counter) % 16 != 0
    assert cmds[0].mode == codec.EcuMode.RUN
    degraded = sum(c.mode == codec.EcuMode.DEGRADED for c in cmds)
    fault = sum(c.mode == codec.EcuMode.FAULT for c in cmds)
    assert degraded <= r["bridged"] <= degraded + fault
    if fault == 0:
        assert degraded == r["bridged"]
    assert r["final_mode"] == cmds[-1].mode.name
    # latency: every release with a sample, one ValveCommand each; execution: every release
    assert r["latency_us"]["n"] == r["releases"] - r["bridged"]
    assert r["exec_us"]["n"] == r["releases"]
    for h in ("latency_us", "exec_us", "release_lateness_us"):
        assert 0 <= r[h]["p50"] <= r[h]["p99"] <= r[h]["max"]
    assert r["deadline_misses"] == r["late_releases"] + r["tx_full"] + r["tx_errors"]
    assert r["rx_unstamped"] == 0, "every frame carries the kernel's receive stamp"
    return cmds


N_FRAMES = 200
T_S = 1e-3


def _arrival_frames() -> list[Sent]:
    """Slot 0 sampled at the start instant, a whole second, as the plant does by default; one valid
    PlantSensors frame before it (counter 5: not an epoch frame), N_FRAMES frames of slots 0..,
    0.2 ms after each sampling instant, and three bad ones in between: a foreign id, a bad CRC
    (a copy of slot 101's frame with another x_L) and a repeat of slot 150's frame."""
    frames: list[Sent] = [(-0.1, SENSORS_ID, _sensors(4, T_S))]
    for k in range(N_FRAMES):
        frames.append((k * T_S + 2e-4, SENSORS_ID, _sensors(k, T_S)))
        if k == 50:
            frames.append((k * T_S + 6e-4, FOREIGN_ID, b"\x01\x02\x03"))
        if k == 100:
            forged = codec.encode_plant_sensors(0.09, 9.0e6, 4.5e6, (k + 2) % 16)
            frames.append((k * T_S + 6e-4, SENSORS_ID, bytes([forged[0] ^ 0x5A]) + forged[1:]))
        if k == 150:
            frames.append((k * T_S + 6e-4, SENSORS_ID, _sensors(k, T_S)))
    return frames


@pytest.fixture(scope="module")
def arrival_run(build: Path) -> EcuRun:
    start = float(math.ceil(time.time() + 0.4))  # the next whole second, the ECU started before it
    return _run_fd(build / "aseha-ecu-linux-fd-san", [], start, _arrival_frames(), stop=signal.SIGINT)


def test_epoch_is_the_whole_second_of_the_first_counter_1_frame(arrival_run: EcuRun) -> None:
    r = arrival_run.result
    assert r["epoch_from"] == "first_sample" and r["epoch_us"] == round(arrival_run.start_s * 1e6)
    assert r["pre_epoch"] == 1, "the frame before the epoch frame is not given to the task"
    assert r["rx_frames"] == N_FRAMES + 4
    assert r["release"] == "arrival" and r["period_us"] == 1000 and r["stop"] == "signal"
    assert arrival_run.stderr == "", "sanitizers silent"


def test_commands_answer_the_samples_and_bad_frames_are_only_counted(arrival_run: EcuRun) -> None:
    r = arrival_run.result
    _check_transmissions(arrival_run)
    c = r["counters"]
    assert (c["unknown_id"], c["crc_error"], c["repeated"]) == (1, 1, 1)
    assert (c["wrong_dlc"], c["wrong_sequence"], c["range"], c["lost"]) == (0, 0, 0, 0)
    # every valid frame released the task unless its slot had already run (bridged); the three
    # rejected ones released nothing
    assert r["releases"] == N_FRAMES - r["late"] + r["bridged"]
    # after the last sample the ECU keeps its deadline: bridged releases, DEGRADED, then FAULT
    assert r["bridged"] >= 1


def test_timer_release_with_given_epoch(build: Path) -> None:
    """-r timer, -e: releases every T at T/2 after each sampling instant, epoch as given."""
    n = 100
    start = time.time() + 0.3
    e_us = round(start * 1e6)
    frames = [(k * T_S + 2e-4, SENSORS_ID, _sensors(k, T_S)) for k in range(n)]
    run = _run_fd(build / "aseha-ecu-linux-fd-san", ["-r", "timer", "-e", str(e_us)], start, frames)
    r = run.result
    assert r["release"] == "timer" and r["epoch_from"] == "option" and r["epoch_us"] == e_us
    assert r["pre_epoch"] == 0 and r["rx_frames"] == n
    _check_transmissions(run)
    c = r["counters"]
    assert c["crc_error"] == c["unknown_id"] == c["repeated"] == c["wrong_sequence"] == 0
    # a sample is used by at most one release; the ones not placed were late (their slot had run)
    assert 1 <= r["releases"] - r["bridged"] <= n - r["late"]
    assert r["release_lateness_us"]["n"] == r["releases"]
    assert run.stderr == ""


def test_slowdown_stretches_the_time_base(build: Path) -> None:
    """-k 3: a bench period lasts 3 T of wall time. Samples sent 3 T apart are placed in their
    slots and answered (a time base left at wall speed would place them 3 slots apart and bridge
    the slots between), and the timer releases once per sample, not three times."""
    k, n = 3, 60
    start = time.time() + 0.3
    e_us = round(start * 1e6)
    frames = [(i * k * T_S + 2e-4, SENSORS_ID, _sensors(i, T_S)) for i in range(n)]
    run = _run_fd(
        build / "aseha-ecu-linux-fd-san", ["-r", "timer", "-e", str(e_us), "-k", str(k)], start, frames, linger_s=0.0
    )
    r = run.result
    assert r["slowdown"] == k and r["rx_frames"] == n
    cmds = [codec.decode_valve_command(d) for i, d in run.received if i == VALVE_ID]
    used = r["releases"] - r["bridged"]
    assert used >= n // 2 and r["releases"] <= n + 2
    # each command answers a sample's slot: SensorCounter advances by one per release
    steps = [(b.sensor_counter - a.sensor_counter) % 16 for a, b in itertools.pairwise(cmds)]
    assert steps.count(1) >= len(steps) - 3


def test_duration_and_config_file(build: Path, tmp_path: Path) -> None:
    """-d stops by itself; -c takes a configuration written through cffi (here T = 2 ms)."""
    cfg = tmp_path / "t2ms.bin"
    cfg.write_bytes(_config_bytes(2e-3))
    t0 = time.monotonic()
    run = _run_fd(build / "aseha-ecu-linux-fd-san", ["-d", "0.3", "-c", str(cfg)], time.time(), [], stop=None)
    assert time.monotonic() - t0 >= 0.3
    r = run.result
    assert r["stop"] == "duration" and r["elapsed_s"] >= 0.3 and r["period_us"] == 2000
    assert r["releases"] == 0 and r["epoch_us"] is None and run.received == []


def test_reference_is_the_python_benchs(tmp_path: Path) -> None:
    """ref_sine.c gives, slot for slot, the quantized reference the Python ECU computes with
    (bench/common.py reference() at t = k T, sil/task.py q()), bit for bit."""
    from ecu_emulator.bench.common import reference
    from ecu_emulator.ecu.sil.task import Q_A, Q_J, Q_V, Q_X, q
    from ecu_emulator.scenario import load_scenario

    cc = c_compiler()
    prog = tmp_path / "ref.c"
    prog.write_text(
        '#include <stdio.h>\n#include "ref_sine.h"\n'
        "int main(void) { ref_sine_t r = {0.05, 0.5, 1000U}; ecu_task_ref_t o; unsigned k;\n"
        "  for (k = 0U; k < 4000U; k += 7U) { ref_sine_at(&r, k, &o);\n"
        '    printf("%u %d %d %d %d\\n", k, o.x_d, o.v_d, o.a_d, o.j_d); } return 0; }\n'
    )
    exe = tmp_path / "ref"
    inc = [f"-I{FW / d}" for d in ("src", "generated", "targets/common", "targets/linux")]
    subprocess.run(
        [cc, *C_WARN, "-D_GNU_SOURCE", *inc, str(prog), str(LINUX_DIR / "ref_sine.c"), "-lm", "-o", str(exe)],
        check=True,
        capture_output=True,
    )
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()
    sc = replace(load_scenario("step"), ref_amplitude=0.05, ref_freq_hz=0.5)
    assert len(lines) == 572
    for line in lines:
        k, *got = (int(w) for w in line.split())
        ref = reference(sc, (k * 1000) * 1e-6)
        assert got == [q(ref.x, Q_X), q(ref.v, Q_V), q(ref.a, Q_A), q(ref.j, Q_J)], k


# --------------------------------------------------------------------------------------------
# on vcan0 (make test-vcan: in the VM of tools/vm/)
# --------------------------------------------------------------------------------------------
VCAN_T_S = 3e-3  # a period the TCG guest holds with a Python sender (about 15-30x slower there)
VCAN_FRAMES = 300


@pytest.mark.vcan
def test_c_ecu_on_vcan0(build: Path, tmp_path: Path) -> None:
    """The SocketCAN build on vcan0: PlantSensors from a python-can sender, a foreign frame and
    a bad CRC in between; the ECU's frames read back from vcan0 pass the same checks as above."""
    import can

    if not Path(f"/sys/class/net/{IFACE}").exists():
        missing(f"no {IFACE} here: run `make test-vcan` (a VM with SocketCAN) or `sudo tools/vcan-up.sh`")
    cfg = tmp_path / "t3ms.bin"
    cfg.write_bytes(_config_bytes(VCAN_T_S))
    ecu_ids = (VALVE_ID, STATUS1_ID, STATUS2_ID)
    tx = can.Bus(interface="socketcan", channel=IFACE)
    rx = can.Bus(
        interface="socketcan",
        channel=IFACE,
        can_filters=[{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ecu_ids],
    )
    received: list[tuple[int, bytes]] = []
    done = threading.Event()

    def reader() -> None:
        while not done.is_set():
            m = rx.recv(timeout=0.1)
            if m is not None:
                received.append((m.arbitration_id, bytes(m.data)))

    th = threading.Thread(target=reader, daemon=True)
    th.start()
    proc = subprocess.Popen(
        [str(build / "aseha-ecu-linux"), "-i", IFACE, "-c", str(cfg)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    sent: list[int] = []  # ids, in order
    try:
        start = float(math.ceil(time.time() + 1.0))

        def send(frame_id: int, data: bytes) -> None:
            tx.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
            sent.append(frame_id)

        # as a plant samples: each frame is that of the slot due now; slots the sender could not
        # keep up with (the guest is slow) are skipped, and the ECU bridges them
        k = 0
        i = 0
        while k < VCAN_FRAMES:
            delay = start + k * VCAN_T_S + 2e-4 - time.time()
            if delay > 0:
                time.sleep(delay)
            else:
                k = max(k, int((time.time() - start) / VCAN_T_S))
            send(SENSORS_ID, _sensors(k, VCAN_T_S))
            # a foreign frame and a forged one after it, from the 11th frame on every 50: a CI run
            # whose guest sent fewer than 51 frames (it skips the slots it cannot keep up with)
            # never reached the first one at i = 50
            if i % 50 == 10:
                send(FOREIGN_ID, b"\x01\x02\x03")
                forged = codec.encode_plant_sensors(0.09, 9.0e6, 4.5e6, (k + 2) % 16)
                send(SENSORS_ID, bytes([forged[0] ^ 0x5A]) + forged[1:])
            k += 1
            i += 1
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=300)
        time.sleep(0.2)  # the reader drains what vcan0 still holds
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        done.set()
        th.join(timeout=10)
        tx.shutdown()
        rx.shutdown()
    assert proc.returncode == 0, err
    run = EcuRun(json.loads(out), received, err, 0, start)
    r = run.result
    assert r["epoch_us"] == round(start * 1e6) and r["period_us"] == 3000
    assert r["rx_frames"] == len(sent), "every frame on vcan0 reached the ECU, its own excepted"
    c = r["counters"]
    n_foreign = sent.count(FOREIGN_ID)
    assert n_foreign >= 1 and c["unknown_id"] == n_foreign
    assert c["crc_error"] == n_foreign  # a forged frame after each foreign one
    assert c["range"] == c["wrong_dlc"] == 0
    # every accepted sample released the task unless its slot had run; a skip of more than the
    # E2E window (3 counters) costs the next frame (wrong_sequence, then re-synchronised), one of
    # 16 slots repeats the counter
    accepted = sent.count(SENSORS_ID) - c["crc_error"] - c["wrong_sequence"] - c["repeated"]
    assert r["releases"] - r["bridged"] == accepted - r["late"]
    _check_transmissions(run)
