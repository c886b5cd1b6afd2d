"""The aseha command line: run (summary, --json, --out) and paper (tables, figures, report)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ecu_emulator.cli import main
from ecu_emulator.report.outputs import read_trace

JSON_KEYS = {
    "rmse_xi1_m",
    "iae_xi1",
    "max_abs_xi1_m",
    "min_margin_m",
    "violations",
    "std_u_A",
    "iae_u",
    "rmse_e1_m",
    "max_e1_m",
    "rmse_e4",
    "max_e4",
    "sim_s",
    "wall_s",
    "rtf",
}


def test_run_json_has_every_key(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--duration", "0.5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= JSON_KEYS
    assert d["violations"] == 0 and d["sim_s"] == pytest.approx(0.5)
    assert d["controller"] == "DBLF-CFBC" and d["observer"] == "PABESO" and d["params"] == "default"


def test_run_out_writes_metrics_trace_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                "--scenario",
                "compound",
                "--observer",
                "vbeso",
                "--controller",
                "fblf",
                "--duration",
                "0.4",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "RMSE tracking error" in text and "FBLF + VBESO" in text
    m = json.loads((out / "metrics.json").read_text())
    tr = read_trace(out / "trace.csv")
    assert len(tr.t) == 400
    assert m["max_abs_xi1_m"] == pytest.approx(float(abs(tr.xi1).max()), rel=1e-6)
    assert (out / "overview.png").read_bytes()[:4] == b"\x89PNG"


def test_run_printed_reports_divergence_not_a_crash(capsys: pytest.CaptureFixture[str]) -> None:
    # the float reference (the firmware's saturations bound the unstable printed loop to a limit cycle)
    assert main(["run", "--params", "printed", "--duration", "2", "--backend", "mil", "--json"]) == 3
    d = json.loads(capsys.readouterr().out)
    assert "stroke" in d["diverged"] and d["violations"] > 0


def test_bad_inputs_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "s.toml"
    bad.write_text("[[disturbance]]\nchanel = 'jerk'\n")
    assert main(["run", "--scenario", str(bad)]) == 2
    assert "chanel" in capsys.readouterr().err
    assert main(["run", "--params", "nonexistent"]) == 2
    assert "nonexistent" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["run", "--observer", "KALMAN"])


def test_paper_writes_tables_figures_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "paper"
    # shortened runs: this checks what is written, tests/test_paper.py what it says
    assert main(["paper", "--out", str(out), "--quiet", "--duration-scale", "0.2", "--backend", "mil"]) == 0
    t = json.loads((out / "tables.json").read_text())
    assert t["backend"] == "mil" and set(t["loops"]) == {"none"}
    loop = t["loops"]["none"]
    assert set(loop["table2"]) == {"SESO", "VBESO", "PABESO"} == set(loop["table3"])
    assert set(loop["table4"]) == {"CNISMC", "FBLF", "ABLF", "DBLF-CFBC"}
    assert t["paper"]["table4"]["DBLF-CFBC"]["rmse_xi1_m"] == 5.10e-5
    for key in ("pe_m", "ct_s", "os_pct", "iae_e4"):
        assert key in loop["table2"]["PABESO"] and key in loop["table2bis"]["force+5kN"]["PABESO"]
    for n in range(3, 14):
        assert (out / f"fig{n:02d}.png").read_bytes()[:4] == b"\x89PNG"
    for slug in ("force_plus5kN", "force_minus5kN", "force_minus15kN"):
        for n in (3, 4, 5, 6, 11, 12, 13):
            assert (out / f"fig{n:02d}-{slug}.png").read_bytes()[:4] == b"\x89PNG"
    assert not (out / "bus").exists()
    rep = (out / "report.md").read_text()
    for claim in ("Claim 1", "Claim 2", "Claim 3", "Claim 4"):
        assert claim in rep
    assert "Deviations from the printed values" in rep and "backend **mil**" in rep
    # the barrier claim holds in the default set and the report says so
    assert "Claim 3 (strict constraint satisfaction): HOLDS" in rep
    assert t["summary"] in capsys.readouterr().out


@pytest.mark.parametrize(
    "name, content",
    [
        ("garbage.log", b"garbage\nnot a log\n"),
        ("corrupt.log", b"(1.000000) vcan0 110#ZZZZ\n"),
        ("notes.txt", b"hello"),
        ("empty.log", b""),
        ("truncated.blf", b"LOGG\x00\x01"),
    ],
)
def test_replay_of_a_bad_file_is_one_line_and_exit_2(
    tmp_path: Path, name: str, content: bytes, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / name
    f.write_bytes(content)
    assert main(["replay", str(f), "--backend", "mil"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("aseha: error: ") and name in lines[0], err
