"""The two-process real-time bench over python-can-remote on 127.0.0.1: the plant and the ECU are
separate processes paced by the wall clock, sharing one epoch. Wall-clock runs on a shared machine
are not repeatable, so what is asserted is what must hold at any load: the constraint and every
frame accounted for on both sides. The tracking error is not asserted: it depends on the
machine's load (at load 3-5 the same 2 s run gave 8 um and 1 cm, against 7.1 um in virtual
time), so it goes to benchmarks/bench_realtime.py with the timing figures.

The pair runs slowed down 10 times (a bench millisecond lasts 10 wall milliseconds), for 1 s. At
full speed a machine of the kind CI runs on did not keep up, even unloaded: the plant missed 1,156
of its 2,240 deadlines in a 2 s run, the ECU ended in FAULT, and a few of its samples reached the
ECU after the ECU's end, in each of the nine runs tried (1,994 to 1,998 of 2,000 received where it
was counted). At 4x a CI run still missed one sample (1,999 of 2,000): the three processes (the
server and the two nodes) share two cores, and in four runs by hand at 4x events were late by up
to 21 ms of wall time, against the ECU's tail of 5 bench ms (20 wall ms). At 10x, four runs: at
most 10 deadline misses of 1,000 and 17 ms of lateness, against a tail of 50 wall ms."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from ecu_emulator.realtime.pair import PairSpec, run_pair

DURATION = 1.0
SLOWDOWN = 10.0


def test_python_pair_over_remote_keeps_the_constraint_and_counts_every_frame(remote_channel: str) -> None:
    res = run_pair(PairSpec("remote", remote_channel, duration=DURATION, slowdown=SLOWDOWN))
    plant, ecu = res["plant"], res["ecu"]
    assert plant["diverged"] is None
    n = round(DURATION / 1e-3)
    assert plant["samples"] == n and plant["frames"]["tx"] == n
    # remote loses nothing: the ECU got every sample and the plant every command the ECU sent
    assert ecu["rx_frames"] == n
    valve_sent = ecu["releases"]
    f = plant["frames"]
    assert f["applied"] + f["rejected"] == valve_sent and f["rejected"] == 0
    assert ecu["counters"]["crc_error"] == ecu["counters"]["wrong_dlc"] == 0
    m = plant["metrics"]
    assert m["violations"] == 0
    lat = ecu["latency_us"]
    assert lat["n"] >= n // 2 and 0 < lat["p50"] <= lat["p99"] <= lat["max"]
    assert math.isfinite(plant["lateness_us"]["p99"])


def test_run_realtime_cli_reports_latency_and_deadline_misses(remote_channel: str, tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "ecu_emulator.cli", "run", "--realtime", "--bus", "remote", "--channel",
         remote_channel, "--duration", "1", "--json", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout.strip().splitlines()[-1])
    assert s["violations"] == 0 and s["realtime"]["latency_us"]["n"] > 0
    assert set(s["realtime"]["deadline_misses"]) == {"plant", "ecu"}
    assert (tmp_path / "trace.csv").is_file() and (tmp_path / "metrics.json").is_file()


def test_ctrl_c_ends_a_node_with_its_counters(remote_channel: str) -> None:
    """SIGINT (Ctrl-C) mid-run: the plant stops, prints its counters and exits 0."""
    import signal
    import time

    p = subprocess.Popen(
        [sys.executable, "-m", "ecu_emulator.cli", "plant", "--interface", "remote", "--channel", remote_channel,
         "--duration", "30", "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    time.sleep(6.0)  # start-up (imports, bus), the next whole second, then a few seconds of sampling
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    s = json.loads(out.strip().splitlines()[-1])
    assert 0 < s["samples"] < 30_000 and s["frames"]["tx"] == s["samples"]
    assert "Traceback" not in err
