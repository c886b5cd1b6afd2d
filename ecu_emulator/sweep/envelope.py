"""The constraint-satisfaction envelope of a sweep: per loss level (and per value of every other
axis but latency and compensation), the largest latency with no violation and the largest with no
oscillation, delay compensation on and off side by side.

"With no violation" is contiguous from the smallest latency of the grid: the largest grid latency
L such that every grid latency <= L has the verdict ``holds`` or ``oscillates`` (not ``violates``,
``safe-stated``, ``diverged`` or ``error``: a loop that fell back to FAULT does not count as one
that kept the constraint); "with no oscillation" likewise with the verdict ``holds`` (``table``).
``None``: already the smallest latency fails. ``held_all``: every grid latency holds (the limit is
beyond the grid). ``again_ms``: a larger latency that holds again past the first failure (the
result is not monotone there; reported, never used to extend the envelope).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

GROUP_FIELDS = ("scenario", "duration", "loss", "burst", "quant_um", "cmd_res_ua", "ecu_period_ms")
NO_VIOLATION = ("holds", "oscillates")
NO_OSCILLATION = ("holds",)


def _limit(points: list[tuple[float, str, Any]], ok: tuple[str, ...]) -> dict[str, Any]:
    best: float | None = None
    delay: Any = None
    failed = False
    again: float | None = None
    for lat, verdict, d in points:
        if verdict in ok:
            if not failed:
                best, delay = lat, d
            elif again is None:
                again = lat
        else:
            failed = True
    return {"ms": best, "delay_us": delay, "held_all": not failed, "again_ms": again}


def envelope(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    groups: dict[tuple[Any, ...], dict[bool, list[tuple[float, str, Any]]]] = {}
    for r in rows:
        g = tuple(r.get(f) for f in GROUP_FIELDS)
        d = r.get("delay_us.actuation.median")
        groups.setdefault(g, {}).setdefault(bool(r["delay_comp"]), []).append((r["latency_ms"], r["verdict"], d))
    out: list[dict[str, Any]] = []
    for g, by_comp in groups.items():
        e: dict[str, Any] = dict(zip(GROUP_FIELDS, g, strict=True))
        for comp, pts in sorted(by_comp.items(), reverse=True):
            pts.sort(key=lambda x: x[0])
            tag = "on" if comp else "off"
            e[f"comp_{tag}"] = {
                "latencies_ms": [p[0] for p in pts],
                "no_violation": _limit(pts, NO_VIOLATION),
                "no_oscillation": _limit(pts, NO_OSCILLATION),
            }
        out.append(e)
    return out


def flat(env: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The envelope as flat rows (envelope.csv)."""
    out: list[dict[str, Any]] = []
    for e in env:
        row = {f: e[f] for f in GROUP_FIELDS}
        for what in ("no_violation", "no_oscillation"):
            for tag in ("on", "off"):
                c = e.get(f"comp_{tag}")
                lim = c[what] if c is not None else None
                row[f"{what}_ms_comp_{tag}"] = None if lim is None else lim["ms"]
                row[f"{what}_held_all_comp_{tag}"] = None if lim is None else lim["held_all"]
                row[f"{what}_delay_us_comp_{tag}"] = None if lim is None else lim["delay_us"]
        out.append(row)
    return out


def _cell(c: dict[str, Any] | None, what: str) -> str:
    if c is None:
        return "-"
    lim = c[what]
    if lim["ms"] is None:
        txt = "none"
    elif lim["held_all"]:
        txt = f">= {lim['ms']:g} ms"
    else:
        txt = f"{lim['ms']:g} ms"
    if lim["delay_us"] is not None and lim["ms"] is not None:
        txt += f" ({lim['delay_us'] / 1000:.2f})"
    if lim["again_ms"] is not None:
        txt += f" [holds again at {lim['again_ms']:g}]"
    return txt


def markdown(env: Sequence[dict[str, Any]]) -> str:
    """The envelope as a markdown table; the axes that vary between groups are columns."""
    varying = [f for f in GROUP_FIELDS if len({str(e[f]) for e in env}) > 1] or ["loss"]
    head = [
        *varying,
        "no violation, comp on",
        "no violation, comp off",
        "no oscillation, comp on",
        "no oscillation, comp off",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in env:
        cells = [("-" if e[f] is None else f"{e[f]:g}" if isinstance(e[f], float) else str(e[f])) for f in varying]
        for what in ("no_violation", "no_oscillation"):
            cells += [_cell(e.get("comp_on"), what), _cell(e.get("comp_off"), what)]
        lines.append("| " + " | ".join(cells) + " |")
    note = (
        "\nLargest latency per direction (ms) with every smaller grid latency holding too; in brackets the "
        "median sampling-to-actuation delay there (ms, the plant's measurement). 'none': the smallest fails.\n"
    )
    return "\n".join(lines) + "\n" + note


def write_markdown(env: Sequence[dict[str, Any]], path: Path) -> None:
    path.write_text(markdown(env))
