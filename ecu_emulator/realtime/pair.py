"""``aseha run --realtime``: the plant and the ECU as two processes on one python-can bus, paced
by the wall clock, and their results as one run.

Both Python nodes start with ``--epoch stdin``: once each has its bus open and is built it prints
``ready``; then the pair is given one epoch half a second ahead (the C ECU gets it with ``-e``),
so that slot 0 is the same instant for both. The ECU is the Python one (``ecu="py"``, SIL or MIL)
or the C virtual ECU (``ecu="c"``, firmware/targets/linux, SocketCAN only).
"""

from __future__ import annotations

import contextlib
import json
import select
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from ecu_emulator.realtime.clock import realtime_us
from ecu_emulator.scenario import ScenarioError

START_LEAD_US = 500_000  # the epoch is this far ahead of the instant both nodes are ready
READY_TIMEOUT_S = 300.0  # a node that is not ready by then (a slow guest builds and imports) failed


class RealtimeError(ScenarioError):
    """A node of the real-time pair could not start or ended without its summary."""


@dataclass(frozen=True)
class PairSpec:
    interface: str
    channel: str
    scenario: str = "step"
    params: str = "default"
    duration: float | None = None
    period_us: int | None = None
    ecu: str = "py"  # py | c
    backend: str = "sil"
    out: Path | None = None
    slowdown: float = 1.0  # the bench runs this many times slower than real time


def _node_cmd(role: str, s: PairSpec) -> list[str]:
    cmd = [sys.executable, "-m", "ecu_emulator.cli", role, "--interface", s.interface, "--channel", s.channel]
    cmd += ["--scenario", s.scenario, "--params", s.params, "--epoch", "stdin", "--json"]
    if s.duration is not None:
        cmd += ["--duration", repr(s.duration)]
    if s.period_us is not None:
        cmd += ["--period-us", str(s.period_us)]
    if s.slowdown != 1.0:
        cmd += ["--slowdown", repr(s.slowdown)]
    if role == "ecu":
        cmd += ["--backend", s.backend]
    if role == "plant" and s.out is not None:
        cmd += ["--out", str(s.out)]
    return cmd


def _wait_ready(name: str, p: subprocess.Popen[str]) -> None:
    """Wait (at most READY_TIMEOUT_S) for the node's ``ready`` line; if it ends instead, its last
    line of stderr says why."""
    assert p.stdout is not None
    if not select.select([p.stdout], [], [], READY_TIMEOUT_S)[0]:
        raise RealtimeError(f"the {name} was not ready within {READY_TIMEOUT_S:.0f} s")
    line = p.stdout.readline()
    if line.strip() != "ready":
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=10.0)
        err = p.stderr.read() if p.stderr is not None and p.poll() is not None else ""
        last = err.strip().splitlines()[-1] if err.strip() else f"no ready line (got {line.strip()!r})"
        raise RealtimeError(f"the {name} did not start: {last}")


def _summary(name: str, p: subprocess.Popen[str], timeout_s: float) -> dict[str, Any]:
    try:
        out, err = p.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        raise RealtimeError(f"the {name} did not end within {timeout_s:.0f} s") from None
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        last = err.strip().splitlines()[-1] if err.strip() else f"exit code {p.returncode}"
        raise RealtimeError(f"the {name} failed: {last}")
    res: dict[str, Any] = json.loads(lines[-1])
    return res


def _send_epoch(p: subprocess.Popen[str], epoch_us: int) -> None:
    stdin: IO[str] | None = p.stdin
    assert stdin is not None
    stdin.write(f"{epoch_us / 1e6:.6f}\n")
    stdin.flush()


def run_pair(s: PairSpec, c_ecu_cmd: list[str] | None = None) -> dict[str, Any]:
    """Run the pair; ``c_ecu_cmd`` is the C ECU's command line without ``-e`` (``ecu="c"``)."""
    popen: dict[str, Any] = {"stdin": subprocess.PIPE, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE}
    procs: dict[str, subprocess.Popen[str]] = {}
    try:
        procs["plant"] = subprocess.Popen(_node_cmd("plant", s), text=True, **popen)
        if s.ecu == "py":
            procs["ECU"] = subprocess.Popen(_node_cmd("ecu", s), text=True, **popen)
        for name in procs:
            _wait_ready(name, procs[name])
        epoch = (realtime_us() + START_LEAD_US) // 1000 * 1000
        if c_ecu_cmd is not None:
            procs["ECU"] = subprocess.Popen([*c_ecu_cmd, "-e", str(epoch)], text=True, **popen)
        for name, p in procs.items():
            if name == "plant" or c_ecu_cmd is None:
                _send_epoch(p, epoch)
        wait = (epoch - realtime_us()) / 1e6 + (s.duration or 60.0) * s.slowdown + 120.0
        t0 = time.monotonic()
        plant = _summary("plant", procs["plant"], wait)
        ecu = _summary("ECU", procs["ECU"], max(10.0, wait - (time.monotonic() - t0)))
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    return {"plant": plant, "ecu": ecu, "epoch_us": epoch}
