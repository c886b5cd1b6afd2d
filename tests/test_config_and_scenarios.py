"""Parameter files and scenario files: wrong or unknown keys are clear errors naming them."""

from __future__ import annotations

from pathlib import Path

import pytest

from ecu_emulator.config import DEFAULT, DEVIATIONS, PRINTED, ConfigError, load_params
from ecu_emulator.scenario import BUILTIN, ScenarioError, load_scenario


def test_printed_is_the_paper() -> None:
    c = PRINTED.controller
    assert (c.K1, c.K2, c.K3, c.wn1, c.wn2, c.zeta1, c.rho1, c.rho2) == (50, 80, 300, 50, 50, 0.7, 5, 10)
    assert (c.k0, c.lambda_c, c.mu_c, c.k_inf, c.k_fixed) == (0.05, 5, 1e-4, 0.008, 0.02)
    o = PRINTED.observer
    assert (o.w_min, o.w_max, o.P_nom, o.delta_P, o.eta, o.P_max, o.tau, o.K_f) == (
        15,
        40,
        2.82e6,
        1e6,
        3,
        1e7,
        0.2,
        0.01,
    )


def test_default_deviates_only_where_documented() -> None:
    a, b = PRINTED.to_dict(), DEFAULT.to_dict()
    changed = {f"{sec}.{k}" for sec in ("observer", "controller", "ecu") for k in a[sec] if a[sec][k] != b[sec][k]}
    assert changed == {"controller.wn1", "controller.wn2"}
    assert all(any(c.split(".")[1] in key for key in DEVIATIONS) for c in changed)


def _write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_params_toml_override_and_errors(tmp_path: Path) -> None:
    ps = load_params(_write(tmp_path, "p.toml", 'base = "printed"\n[controller]\nwn1 = 900\nwn2 = 900.5\n'))
    assert ps.controller.wn1 == 900.0 and ps.controller.K1 == 50.0 and ps.name == "p"
    cases = {
        "[controller]\nwnn1 = 3\n": "wnn1",
        "[ctrl]\nK1 = 3\n": r"\[ctrl\]",
        "[controller]\nK1 = 'x'\n": "K1",
        "[controller]\nK1 = -1.0\n": "K1",
        "[observer]\nw_min = 50\nw_max = 40\n": "w_min",
        "[controller]\nfilter_disc = 'tustin'\n": "filter_disc",
        "[observer]\nl = [1, 2]\n": "l",
        'base = "nope"\n': "base",
        "[controller\n": "TOML",
    }
    for i, (text, msg) in enumerate(cases.items()):
        with pytest.raises(ConfigError, match=msg):
            load_params(_write(tmp_path, f"bad{i}.toml", text))
    with pytest.raises(ConfigError, match="not a parameter set"):
        load_params("no/such/file.toml")


def test_scenario_toml_and_errors(tmp_path: Path) -> None:
    sc = load_scenario(
        _write(
            tmp_path,
            "s.toml",
            """
name = "bump"
duration = 2.0
[reference]
amplitude = 0.02
[[disturbance]]
channel = "force"
kind = "sine"
amplitude = 500.0
freq_hz = 1.5
[plant]
leakage = "physical"
[sensors]
position_resolution = 1e-6
""",
        )
    )
    assert sc.name == "bump" and sc.duration == 2.0 and sc.plant.leakage == "physical"
    assert sc.build_disturbances().force.value(1 / 6) == pytest.approx(500.0)
    bad = {
        "durration = 1\n": "durration",
        "duration = -1\n": "duration",
        "[[disturbance]]\nchannel = 'wind'\n": r"disturbance\[0\].channel",
        "[[disturbance]]\nkind = 'ramp'\n": r"disturbance\[0\].kind",
        "[[disturbance]]\namplitud = 1\n": "amplitud",
        "[plant]\nA_q = 1\n": "A_q",
        "[plant]\nleakage = 'none'\n": "plant.leakage",
        "[sensors]\nposition_noise = -1\n": "position_noise",
        "[reference]\namplitude = 0.5\n": "reference.amplitude",
        "plant_substeps = 1.5\n": "plant_substeps",
    }
    for i, (text, msg) in enumerate(bad.items()):
        with pytest.raises(ScenarioError, match=msg):
            load_scenario(_write(tmp_path, f"bad{i}.toml", text))
    assert set(BUILTIN) >= {"step", "compound"}
