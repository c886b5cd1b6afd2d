"""Heatmaps of a sweep (PNG, matplotlib Agg): per metric one figure, latency across, loss down;
one panel per delay-compensation setting (columns) and per value of the other axes (rows). A
failed point (error, divergence) is a grey cell marked x; every cell carries its value."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

METRICS: tuple[tuple[str, str, str], ...] = (
    ("min_margin_m", "min(k(t) - |xi1|) [m] (< 0: violated)", "RdYlGn"),
    ("violations", "barrier violations [samples]", "Reds"),
    ("rmse_xi1_m", "RMSE(xi1) [m]", "viridis"),
    ("std_u_A", "std(u) [A]", "viridis"),
    ("hf_frac", "hf_frac: xi1 energy share 130-180 rad/s", "viridis"),
)
FACET_FIELDS = ("scenario", "duration", "burst", "quant_um", "cmd_res_ua", "ecu_period_ms")


def _val(r: dict[str, Any], metric: str) -> float:
    v = r.get(metric)
    if r.get("status") == "error" or not isinstance(v, int | float) or isinstance(v, bool):
        return math.nan
    return float(v)


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "x"
    if v == int(v) and abs(v) < 1e5:
        return f"{int(v)}"
    return f"{v:.3g}"


def write_heatmaps(rows: Sequence[dict[str, Any]], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize, TwoSlopeNorm

    if not rows:
        return []
    lats = sorted({r["latency_ms"] for r in rows})
    losses = sorted({r["loss"] for r in rows})
    comps = sorted({bool(r["delay_comp"]) for r in rows}, reverse=True)
    facets = list(dict.fromkeys(tuple(r.get(f) for f in FACET_FIELDS) for r in rows))
    varying = [i for i, _ in enumerate(FACET_FIELDS) if len({f[i] for f in facets}) > 1]
    paths: list[Path] = []
    for metric, label, cmap_name in METRICS:
        vals = np.array([_val(r, metric) for r in rows])
        vals = vals[np.isfinite(vals)]
        lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
        if hi <= lo:
            hi = lo + (abs(lo) or 1.0) * 1e-3
        norm: Normalize = (
            TwoSlopeNorm(0.0, min(lo, -1e-12), max(hi, 1e-12)) if metric == "min_margin_m" else Normalize(lo, hi)
        )
        cmap = plt.get_cmap(cmap_name).with_extremes(bad="0.8")
        fig, axes = plt.subplots(
            len(facets),
            len(comps),
            figsize=(2.2 + 0.62 * len(lats) * len(comps), 1.4 + 0.5 * len(losses) * len(facets)),
            squeeze=False,
        )
        for fi, facet in enumerate(facets):
            for ci, comp in enumerate(comps):
                grid = np.full((len(losses), len(lats)), math.nan)
                for r in rows:
                    if tuple(r.get(f) for f in FACET_FIELDS) == facet and bool(r["delay_comp"]) == comp:
                        grid[losses.index(r["loss"]), lats.index(r["latency_ms"])] = _val(r, metric)
                ax = axes[fi][ci]
                im = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, norm=norm, aspect="auto", origin="lower")
                for (i, j), v in np.ndenumerate(grid):
                    dark = math.isfinite(v) and sum(cmap(norm(v))[:3]) < 1.5
                    ax.text(j, i, _fmt(v), ha="center", va="center", fontsize=7, color="w" if dark else "k")
                ax.set_xticks(range(len(lats)), [f"{v:g}" for v in lats], fontsize=7)
                ax.set_yticks(range(len(losses)), [f"{v:g}" for v in losses], fontsize=7)
                ax.set_xlabel("latency per direction [ms]", fontsize=8)
                ax.set_ylabel("PlantSensors loss", fontsize=8)
                extra = ", ".join(f"{FACET_FIELDS[i]}={facet[i]}" for i in varying)
                ax.set_title(f"comp {'on' if comp else 'off'}" + (f", {extra}" if extra else ""), fontsize=8)
        fig.suptitle(label, fontsize=9)
        fig.tight_layout()
        fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8)
        path = out / f"heatmap_{metric}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
