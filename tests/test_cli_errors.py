"""Every command answers a bad file, a bad channel or a bad option with one line naming the
cause and exit code 2 (no traceback, no usage dump)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ecu_emulator.cli import main


def _run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's error(): OneLineParser exits 2 after one line
        return int(exc.code or 0)


CASES = [
    # (argv, a word the one line must contain)
    (["bogus"], "bogus"),
    (["run", "--observer", "KALMAN"], "KALMAN"),
    (["run", "--duration", "x"], "--duration"),
    (["run", "--duration", "-1"], "--duration"),
    (["run", "--scenario", "{missing}"], "missing.toml"),
    (["run", "--scenario", "{bad_toml}"], "bad.toml"),
    (["run", "--scenario", "{bad_field}"], "chanel"),
    (["run", "--params", "nonexistent"], "nonexistent"),
    (["run", "--params", "{bad_toml}"], "bad.toml"),
    (["run", "--out", "{unwritable}"], "--out"),
    (["run", "--loss", "2"], "--loss"),
    (["run", "--sensor-dropout", "3"], "--sensor-dropout"),
    (["run", "--bus", "none", "--latency-ms", "1"], "need a bus"),
    (["run", "--bus", "socketcan", "--channel", "vcan9"], "vcan9"),
    (["run", "--bus", "remote", "--channel", "127.0.0.1:1"], "127.0.0.1:1"),
    (["run", "--realtime"], "--realtime"),
    (["run", "--realtime", "--bus", "remote", "--ecu", "c"], "SocketCAN"),
    (["run", "--realtime", "--bus", "remote", "--channel", "127.0.0.1:1", "--duration", "0.5"], "127.0.0.1:1"),
    (["run", "--ecu", "c"], "--realtime"),
    (["replay", "{missing}"], "missing.toml"),
    (["replay", "{dir}"], "directory"),
    (["replay", "{bad_toml}"], "bad.toml"),
    (["paper", "--out", "{unwritable}"], "--out"),
    (["paper", "--out", "{dir}", "--params", "nope"], "nope"),
    (["firmware"], "fwcmd"),
    (["firmware", "size", "--bogus"], "--bogus"),
    (["sweep", "--out", "{dir}", "--latency-ms", "x"], "--latency-ms"),
    (["sweep", "--out", "{dir}", "--loss", "2"], "--loss"),
    (["sweep", "--out", "{dir}", "--delay-comp", "maybe"], "--delay-comp"),
    (["sweep", "--out", "{unwritable}"], "--out"),
    (["sweep", "--out", "{dir}", "--scenario", "{bad_field}"], "chanel"),
    (["plant", "--interface", "socketcan", "--channel", "vcan9"], "vcan9"),
    (["plant", "--interface", "remote", "--channel", "127.0.0.1:1"], "127.0.0.1:1"),
    (["plant", "--epoch", "yesterday"], "--epoch"),
    (["plant", "--period-us", "5"], "--period-us"),
    (["plant", "--out", "{unwritable}"], "--out"),
    (["plant", "--scenario", "{bad_field}"], "chanel"),
    (["ecu", "--interface", "remote", "--channel", "nonsense", "--backend", "mil"], "nonsense"),
    (["ecu", "--epoch", "-5", "--backend", "mil"], "--epoch"),
    (["ecu", "--interface", "can9"], "can9"),
]


@pytest.mark.parametrize(("argv", "word"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_line_naming_it_and_exit_2(
    argv: list[str], word: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad_toml = tmp_path / "bad.toml"
    bad_toml.write_text("x = [\n")
    bad_field = tmp_path / "field.toml"
    bad_field.write_text("[[disturbance]]\nchanel = 'jerk'\n")
    unwritable = tmp_path / "file-not-dir"
    unwritable.write_text("")
    subs = {
        "{missing}": str(tmp_path / "missing.toml"),
        "{bad_toml}": str(bad_toml),
        "{bad_field}": str(bad_field),
        "{unwritable}": str(unwritable / "sub"),
        "{dir}": str(tmp_path),
    }
    rc = _run([subs.get(a, a) for a in argv])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("aseha"), err
    assert word in lines[0], err
    assert "Traceback" not in err
