"""The figures of ``aseha paper``: the paper's Figures 3-13 and, for each force step of the
companion tables, the same figures again (PABESO's bandwidth trace included)."""

from __future__ import annotations

from pathlib import Path

from ecu_emulator.bench.common import RunResult
from ecu_emulator.report.paper_tables import CTL, FORCE_CASES, OBS, case_label, case_slug

Runs = dict[tuple[str, str, str], RunResult]  # (scenario, observer, controller) -> run, one loop


def _observer_figures(runs: Runs, sc: str, first: int, suffix: str, case: str, out: Path) -> list[str]:
    from ecu_emulator.report.plots import compare

    trs = [(o, runs[(sc, o, "DBLF-CFBC")].trace) for o in OBS]
    specs = [
        (
            [("P_L", "P_L (MPa)", 1e-6), ("w", "bandwidth w (rad/s)", 1.0)],
            f"Load pressure and observer bandwidth, {case}",
        ),
        ([("x-z1", "e1 = x_L - z1 (um)", 1e6)], f"Displacement estimation error, {case}"),
        ([("z4", "z4 and d_ext (m/s^3)", 1.0)], f"Disturbance and its estimate, {case}"),
        ([("d_ext-z4", "e4 = d_ext - z4 (m/s^3)", 1.0)], f"Disturbance estimation error, {case}"),
    ]
    names = []
    for i, (sig, title) in enumerate(specs):
        fn = f"fig{first + i:02d}{suffix}.png"
        ref = ("z4", "d_ext", 1.0) if sig[0][0] == "z4" else None
        compare(trs, sig, f"Figure {first + i}{'-bis' if suffix else ''}. {title}", out / fn, reference=ref)
        names.append(fn)
    return names


def _controller_figures(runs: Runs, sc: str, suffix: str, case: str, out: Path) -> list[str]:
    from ecu_emulator.report.plots import compare

    trs = [(c, runs[(sc, "PABESO", c)].trace) for c in CTL]
    bis = "-bis" if suffix else ""
    compare(
        trs,
        [("x", "x_L (mm)", 1e3)],
        f"Figure 11{bis}. Displacement tracking, {case}",
        out / f"fig11{suffix}.png",
        reference=("x", "xd", 1e3),
    )
    compare(
        trs,
        [("xi1", "xi1 (um)", 1e6), ("k", "k(t) (mm)", 1e3)],
        f"Figure 12{bis}. Tracking error, {case}",
        out / f"fig12{suffix}.png",
    )
    compare(trs, [("u", "u (mA)", 1e3)], f"Figure 13{bis}. Control input, {case}", out / f"fig13{suffix}.png")
    return [f"fig{n}{suffix}.png" for n in (11, 12, 13)]


def originals(runs: Runs, out: Path) -> list[str]:
    """Figures 3-13 of the paper (step: 3-6 and 11-13, compound: 7-10)."""
    names = _observer_figures(runs, "step", 3, "", "step disturbance", out)
    names += _observer_figures(runs, "compound", 7, "", "compound disturbance", out)
    return names + _controller_figures(runs, "step", "", "step disturbance", out)


def companion(runs: Runs, out: Path) -> dict[str, list[str]]:
    """For each force case: Figures 3-6 (observers with DBLF-CFBC) and 11-13 (controllers with PABESO)."""
    figs: dict[str, list[str]] = {}
    for case in FORCE_CASES:
        sfx, label = "-" + case_slug(case), f"{case_label(case)} force step"
        figs[case] = _observer_figures(runs, case, 3, sfx, label, out) + _controller_figures(
            runs, case, sfx, label, out
        )
    return figs
