"""``aseha sweep``: seeded points, verdicts that never hide an unsafe point, the envelope drawn
from them, resume without rerunning, the same rows from the same seed (serially and on a Dask
LocalCluster), failed points recorded while the sweep goes on, and one-line errors for bad grids.
Points are SIL (MIL where noted) and 0.3-1.5 s long."""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

import pytest
import sil_support as sup

from ecu_emulator.cli import main
from ecu_emulator.sweep import envelope as env_mod
from ecu_emulator.sweep import execute as execute_mod
from ecu_emulator.sweep import runner as runner_mod
from ecu_emulator.sweep.grid import Point, build_grid
from ecu_emulator.sweep.runner import run_point

GRID = ["--latency-ms", "0,0.5,20", "--loss", "0,0.05", "--duration", "1.5"]


def _sweep(out: Path, *args: str) -> dict[str, Any]:
    assert main(["sweep", *args, "--out", str(out)]) == 0
    doc: dict[str, Any] = json.loads((out / "sweep.json").read_text())
    return doc


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    sup.firmware()  # skip / fail (CI) without a C toolchain
    out = tmp_path_factory.mktemp("sweep")
    return out, _sweep(out, *GRID, "--dask", "serial")


def _row(doc: dict[str, Any], latency: float, loss: float) -> dict[str, Any]:
    (r,) = [r for r in doc["rows"] if r["latency_ms"] == latency and r["loss"] == loss]
    return r


def test_point_seeds_derive_from_the_seed_and_the_point() -> None:
    fixed = {"backend": "sil", "params": "default", "observer": "PABESO", "controller": "DBLF-CFBC", "burst_len": 5.0}
    values = {"--latency-ms": "0,1,2", "--loss": "0,0.1", "--delay-comp": "on,off"}
    a = build_grid(values, {**fixed, "seed": 0}).points()
    b = build_grid(values, {**fixed, "seed": 0}).points()
    c = build_grid(values, {**fixed, "seed": 1}).points()
    assert len(a) == 12 and [p.point_seed for p in a] == [p.point_seed for p in b]
    assert len({p.point_seed for p in a}) == 12  # every point its own seed
    assert not {p.point_seed for p in a} & {p.point_seed for p in c}
    assert len({p.reference() for p in a}) == 1  # one bus-free reference for the whole grid


def test_fault_free_and_mildly_faulty_points_keep_the_constraint(serial: tuple[Path, dict[str, Any]]) -> None:
    _, doc = serial
    for latency, loss in ((0.0, 0.0), (0.0, 0.05), (0.5, 0.05)):
        r = _row(doc, latency, loss)
        assert r["status"] == "ok" and r["violations"] == 0 and r["fault_s"] == 0.0, r
        assert r["min_margin_m"] > 0 and r["verdict"] == "holds"


def test_a_clearly_unsafe_point_is_reported_as_such(serial: tuple[Path, dict[str, Any]]) -> None:
    _, doc = serial
    for loss in (0.0, 0.05):
        r = _row(doc, 20.0, loss)  # 20 ms each way: ~40 sampling periods of unmodelled delay
        assert r["verdict"] in ("violates", "safe-stated", "diverged")
        assert r["violations"] > 0 or r["fault_s"] > 0 or r["status"] == "diverged"


def test_half_the_sensor_frames_lost_in_bursts_is_reported(tmp_path: Path) -> None:
    sup.firmware()
    rec = run_point(Point(duration=1.5, burst=0.5))
    m = rec["metrics"]
    assert rec["status"] == "ok"
    assert m["violations"] > 0 or m["fault_s"] > 0  # violating or safe-stated, never a clean run


def test_the_outputs_and_the_envelope_follow_the_rows(serial: tuple[Path, dict[str, Any]]) -> None:
    out, doc = serial
    assert len(doc["rows"]) == 6 and len(doc["references"]) == 1
    assert (out / "sweep.csv").read_text().count("\n") == 7
    for metric in ("min_margin_m", "violations", "rmse_xi1_m", "std_u_A", "hf_frac"):
        assert (out / f"heatmap_{metric}.png").stat().st_size > 1000
    env = json.loads((out / "envelope.json").read_text())["envelope"]
    assert [e["loss"] for e in env] == [0.0, 0.05]
    for e in env:
        rows = sorted((r for r in doc["rows"] if r["loss"] == e["loss"]), key=lambda r: r["latency_ms"])
        for what, ok in (("no_violation", env_mod.NO_VIOLATION), ("no_oscillation", env_mod.NO_OSCILLATION)):
            expect = None
            for r in rows:
                if r["verdict"] not in ok:
                    break
                expect = r["latency_ms"]
            assert e["comp_on"][what]["ms"] == expect
    assert "| loss |" in (out / "envelope.md").read_text()


def test_resume_skips_finished_points_and_gives_the_same_rows(
    serial: tuple[Path, dict[str, Any]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out, doc = serial
    lines = (out / "points.jsonl").read_text().splitlines(keepends=True)
    assert len(lines) == 7
    # an interrupted sweep: five points stored, the sixth cut off in the middle of its line
    (tmp_path / "points.jsonl").write_text("".join(lines[:5]) + lines[5][: len(lines[5]) // 2])
    ran: list[Point] = []

    def counting(p: Point) -> dict[str, Any]:
        ran.append(p)
        return run_point(p)

    monkeypatch.setattr(execute_mod, "run_point", counting)
    again = _sweep(tmp_path, *GRID, "--dask", "serial")
    assert len(ran) == 2  # the cut-off point and the missing one
    assert again["rows"] == doc["rows"]  # same seed, same rows
    assert (tmp_path / "sweep.csv").read_bytes() == (out / "sweep.csv").read_bytes()
    ran.clear()
    _sweep(tmp_path, *GRID, "--dask", "serial")
    assert ran == []


def test_the_local_cluster_gives_the_serial_rows(tmp_path: Path) -> None:
    sup.firmware()
    grid = ["--latency-ms", "0,1", "--duration", "0.5", "--no-plots"]
    on_dask = _sweep(tmp_path / "dask", *grid, "--dask", "local", "--workers", "2")
    alone = _sweep(tmp_path / "serial", *grid, "--dask", "serial")
    assert len(on_dask["rows"]) == 2 and on_dask["rows"] == alone["rows"]
    assert all(r["status"] == "ok" for r in on_dask["rows"])


def test_a_failed_point_is_recorded_and_the_sweep_goes_on(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = runner_mod.run

    def flaky(p: Point) -> Any:
        if p.latency_ms == 1.0:
            raise RuntimeError("injected failure")
        return real(p)

    monkeypatch.setattr(runner_mod, "run", flaky)
    doc = _sweep(tmp_path, "--backend", "mil", "--latency-ms", "0,1,2", "--duration", "0.2", "--dask", "serial")
    by_lat = {r["latency_ms"]: r for r in doc["rows"]}
    assert by_lat[1.0]["status"] == "error" and "injected failure" in by_lat[1.0]["error"]
    assert by_lat[1.0]["verdict"] == "error"
    assert by_lat[0.0]["status"] == by_lat[2.0]["status"] == "ok"
    # a diverging point (the printed parameter set leaves the stroke) is recorded as diverged
    doc = _sweep(
        tmp_path / "printed", "--backend", "mil", "--params", "printed", "--duration", "0.8", "--dask", "serial"
    )
    (r,) = doc["rows"]
    assert r["status"] == "diverged" and "stroke" in r["error"] and r["verdict"] == "diverged"


def test_random_fault_tables_crash_no_point(tmp_path: Path) -> None:
    """A scenario with one table of every kind, parameters drawn at random, over a small grid."""
    rng = random.Random("sweep-faults")
    tables = [
        ('kind = "corruption"', f'stream = "PlantSensors"\np = {rng.uniform(0, 1):.3f}\nbits = {rng.randint(1, 3)}'),
        ('kind = "duplicate"', f'stream = "ECU"\np = {rng.uniform(0, 1):.3f}'),
        ('kind = "reorder"', f'stream = "ValveCommand"\np = {rng.uniform(0, 1):.3f}'),
        ('kind = "frozen_counter"', f'stream = "PLANT"\nrecrc = true\nwindow = [0.1, {rng.uniform(0.1, 0.3):.3f}]'),
        ('kind = "skipped_counter"', f'stream = "PlantSensors"\np = {rng.uniform(0, 1):.3f}'),
        ('kind = "jitter"', f'stream = "ECU"\nuniform_ms = [0, {rng.uniform(0, 5):.2f}]'),
        ('kind = "busoff"', f'stream = "ECU"\nwindow = [{rng.uniform(0, 0.2):.3f}, 0.25]'),
        ('kind = "foreign"', f"load = {rng.uniform(0, 1):.3f}"),
        ('kind = "babble"', f"hz = {rng.uniform(1, 1e4):.0f}\nid = {rng.choice([0, 0x110, 0x100])}"),
    ]
    path = tmp_path / "faults.toml"
    path.write_text("".join(f"[[fault]]\n{k}\n{p}\n" for k, p in tables))
    doc = _sweep(
        tmp_path / "out", "--backend", "mil", "--scenario", str(path), "--latency-ms", "0,3", "--duration", "0.3",
        "--delay-comp", "on,off", "--dask", "serial", "--no-plots",
    )  # fmt: skip
    assert len(doc["rows"]) == 4
    assert all(r["status"] != "error" for r in doc["rows"]), [r["error"] for r in doc["rows"]]


BAD_GRIDS = [
    (["--latency-ms", "1,x"], "--latency-ms"),
    (["--latency-ms", "-1"], "--latency-ms"),
    (["--loss", "1.5"], "--loss"),
    (["--burst", "1"], "--burst"),
    (["--quant-um", "nan"], "--quant-um"),
    (["--delay-comp", "sometimes"], "--delay-comp"),
    (["--duration", "0"], "--duration"),
    (["--ecu-period-ms", "5"], "--ecu-period-ms"),
    (["--dask", "nowhere"], "--dask"),
    (["--workers", "0"], "--workers"),
    (["--scenario", "no-such-scenario"], "--scenario"),
    (["--params", "no-such-set"], "--params"),
    (["--burst", "0.9", "--burst-len", "2"], "--burst"),
]


@pytest.mark.parametrize(("args", "names"), BAD_GRIDS)
def test_a_bad_grid_value_is_one_line_and_exit_2(
    args: list[str], names: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep", *args, "--backend", "mil", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("aseha: error:") and names in err and "\n" not in err
    assert not (tmp_path / "points.jsonl").exists()
