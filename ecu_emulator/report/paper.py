"""``aseha paper``: the paper's Tables 2-4 and Figures 3-13 rerun on this bench, with companion
Tables 2-bis and 4-bis under force steps on the sprung mass, optionally over the CAN bus too, and a
report that says, claim by claim, what holds.

Setup (section 5 of the paper): x_d = 0.05 sin(pi t); step case d_ext = 10 m/s^3 for 1 <= t < 5 s
over 6 s; compound case 3 sin(0.4 pi t) + 0.1 n(t) over 10 s (two periods of the sine); the observer
comparison (Tables 2-3) runs each observer in the same closed loop with DBLF-CFBC; the controller
comparison (Table 4) runs each controller with PABESO. Both disturbances enter the jerk channel.
The companion tables repeat Tables 2 and 4 under the force steps ``scenario.COMPANION_FORCE_STEPS``.

Loops: ``none`` (ideal sampling, ``bench.no_bus``) and ``virtual`` (``bench.over_bus`` on the
virtual bus with its default options: exact frame timing, release on arrival, the delay-aware ECU).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ecu_emulator.bench.common import RunResult
from ecu_emulator.bench.no_bus import run_closed_loop
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.factory import resolve_backend
from ecu_emulator.options import BACKENDS, Backend, choice
from ecu_emulator.report import paper_figures
from ecu_emulator.report.outputs import json_safe
from ecu_emulator.report.paper_claims import Verdict, judge
from ecu_emulator.report.paper_report import render
from ecu_emulator.report.paper_summary import summary
from ecu_emulator.report.paper_tables import (
    BIS_KEYS,
    CTL,
    FORCE_CASES,
    LOOPS,
    OBS,
    PAPER,
    TABLE_KEYS,
    case_label,
    cell,
)
from ecu_emulator.scenario import BUILTIN, Scenario

BUS_CHOICES = ("none", "virtual")


class PaperOptionError(ValueError):
    """An ``aseha paper`` option that cannot be used; the message names it."""


def check_options(bus: str, backend: str, duration_scale: float) -> tuple[str, Backend]:
    """(bus, backend) checked; PaperOptionError naming the option otherwise."""
    try:
        b = choice("--bus", bus, BUS_CHOICES)
        be = choice("--backend", backend, BACKENDS)
    except ValueError as exc:
        raise PaperOptionError(str(exc)) from None
    if not 0.0 < duration_scale <= 1.0:
        raise PaperOptionError(f"--duration-scale must be in (0, 1], got {duration_scale!r}")
    return b, be


def scaled(sc: Scenario, s: float) -> Scenario:
    """``sc`` with its duration and its step instants multiplied by ``s`` (sines keep their frequency)."""
    if s == 1.0:
        return sc
    dists = tuple(
        dataclasses.replace(d, t_on=d.t_on * s, t_off=d.t_off * s) if d.kind == "step" else d for d in sc.disturbances
    )
    return dataclasses.replace(sc, duration=sc.duration * s, disturbances=dists)


def scenarios(duration_scale: float = 1.0) -> dict[str, Scenario]:
    scs = {
        "step": dataclasses.replace(BUILTIN["step"], duration=6.0),
        "compound": dataclasses.replace(BUILTIN["compound"], duration=10.0),
        **{case: BUILTIN[case] for case in FORCE_CASES},
    }
    return {k: scaled(v, duration_scale) for k, v in scs.items()}


def jobs() -> list[tuple[str, str, str]]:
    """(scenario, observer, controller) of every run one loop needs, each once."""
    out = [("step", o, "DBLF-CFBC") for o in OBS] + [("compound", o, "DBLF-CFBC") for o in OBS]
    out += [("step", "PABESO", c) for c in CTL if c != "DBLF-CFBC"]
    for case in FORCE_CASES:
        out += [(case, o, "DBLF-CFBC") for o in OBS] + [(case, "PABESO", c) for c in CTL if c != "DBLF-CFBC"]
    return out


def progress_to(bar: Any, done: float) -> Callable[[float], None]:
    """A run's progress callback (fraction 0..1 of one run) moving ``bar`` to ``done + fraction``."""

    def draw(frac: float) -> None:
        bar.update(max(0.0, done + min(max(frac, 0.0), 1.0) - bar.n))

    return draw


def loop_tables(runs: dict[tuple[str, str, str], RunResult], w_min: float) -> dict[str, Any]:
    """One loop's Tables 2-4, 2-bis and 4-bis (``paper_tables``) from its runs."""

    def est(sc: str, keys: tuple[str, ...]) -> dict[str, Any]:
        return {o: cell(runs[(sc, o, "DBLF-CFBC")], keys, w_min) for o in OBS}

    def ctl(sc: str, keys: tuple[str, ...]) -> dict[str, Any]:
        return {c: cell(runs[(sc, "PABESO", c)], keys, w_min) for c in CTL}

    return {
        "table2": est("step", TABLE_KEYS["table2"]),
        "table3": est("compound", TABLE_KEYS["table3"]),
        "table4": ctl("step", TABLE_KEYS["table4"]),
        "table2bis": {case: est(case, BIS_KEYS["table2bis"]) for case in FORCE_CASES},
        "table4bis": {case: ctl(case, BIS_KEYS["table4bis"]) for case in FORCE_CASES},
    }


def reproduce(
    ps: ParamSet,
    out: Path,
    progress: bool = True,
    *,
    bus: str = "none",
    backend: str = "sil",
    duration_scale: float = 1.0,
    figures: bool = True,
) -> dict[str, Any]:
    """Run every table of every loop, write ``tables.json``, the figures and ``report.md``.

    ``bus`` "none" (bus-free only) or "virtual" (bus-free and over the virtual bus, side by side);
    ``backend`` "sil" (the firmware; CNISMC, which has none, runs on MIL) or "mil";
    ``duration_scale`` < 1 shortens every run (a quick look, or the tests; not the paper's setup);
    ``figures`` False writes no PNG (the tests of the tables)."""
    bus, be = check_options(bus, backend, duration_scale)
    loops = LOOPS if bus == "virtual" else ("none",)
    scs = scenarios(duration_scale)
    todo = jobs()
    # SIL unless the pair has no firmware implementation (CNISMC): that one runs on MIL, and says so
    backends = {(o, c): resolve_backend(None if be == "sil" else "mil", o, c)[0] for _, o, c in todo}
    fallback = sorted({c for (_, c), b in backends.items() if b != be})
    notes = [f"{c} has no firmware implementation and runs on mil" for c in fallback]
    runs: dict[str, dict[tuple[str, str, str], RunResult]] = {lp: {} for lp in loops}
    out.mkdir(parents=True, exist_ok=True)
    total = len(todo) * len(loops)
    # a bar on a terminal only (tqdm's disable=None), never when progress is off
    with tqdm(total=total, unit="run", disable=None if progress else True, file=sys.stderr) as bar:
        i = 0
        for lp in loops:
            for sc_name, o, c in todo:
                bar.set_description(f"{lp}: {sc_name}: {c} + {o}")
                b, cb = backends[(o, c)], progress_to(bar, i)
                if lp == "none":
                    r = run_closed_loop(scs[sc_name], ps, o, c, progress=cb, backend=b)
                else:
                    r = run_over_bus(scs[sc_name], ps, o, c, b, BusOptions(), progress=cb)
                runs[lp][(sc_name, o, c)] = r
                i += 1
    w_min = ps.observer.w_min
    meta = {
        "params": ps.name,
        "backend": be,
        "backend_notes": notes,
        "bus": bus,
        "loops": list(loops),
        "duration_scale": duration_scale,
    }
    # the verdicts and the summary read the tables as written (NaN as null), nothing else
    written: dict[str, Any] = json_safe({lp: loop_tables(runs[lp], w_min) for lp in loops})
    verdicts: dict[str, dict[str, list[Verdict]]] = {lp: judge(written[lp]) for lp in loops}
    text = summary(meta, written, verdicts)
    doc = {
        **meta,
        "loops": written,
        "paper": PAPER,
        "verdicts": {lp: {case: [v.to_dict() for v in vs] for case, vs in per.items()} for lp, per in verdicts.items()},
        "summary": text,
    }
    (out / "tables.json").write_text(json.dumps(doc, indent=2) + "\n")
    figs: dict[str, list[str]] = {}
    if figures:
        for lp in loops:
            d = out if lp == "none" else out / "bus"
            d.mkdir(exist_ok=True)
            pre = "" if lp == "none" else "bus/"
            tag = "bus-free" if lp == "none" else "over the virtual CAN bus"
            figs[f"Figures 3-13, {tag}"] = [pre + f for f in paper_figures.originals(runs[lp], d)]
            for case, names in paper_figures.companion(runs[lp], d).items():
                figs[f"Companion figures, {case_label(case)} force step, {tag}"] = [pre + f for f in names]
    (out / "report.md").write_text(render(ps, meta, written, verdicts, text, figs))
    return {
        "tables": doc,
        "figures": [f for names in figs.values() for f in names],
        "verdicts": verdicts,
        "summary": text,
    }
