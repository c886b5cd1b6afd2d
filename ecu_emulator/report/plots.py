"""PNG plots of closed-loop traces (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ecu_emulator.report.metrics import Trace


def run_overview(tr: Trace, title: str, path: Path) -> None:
    """Four panels of one run: tracking, tracking error with the barrier, command, bandwidth."""
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    ax[0].plot(tr.t, tr.xd * 1e3, "k--", lw=1, label="x_d")
    ax[0].plot(tr.t, tr.x * 1e3, lw=1, label="x_L")
    ax[0].set_ylabel("position (mm)")
    ax[0].legend(loc="upper right")
    ax[1].plot(tr.t, tr.xi1 * 1e6, lw=1, label="xi1")
    ax[1].set_ylabel("xi1 (um)")
    ax[1].legend(loc="upper right")
    ax[2].plot(tr.t, tr.u * 1e3, lw=1)
    ax[2].set_ylabel("u (mA)")
    ax[3].plot(tr.t, tr.w, lw=1, label="w_opt")
    ax[3].plot(tr.t, tr.w_d, lw=0.6, alpha=0.6, label="w_d")
    ax[3].set_ylabel("bandwidth (rad/s)")
    ax[3].set_xlabel("t (s)")
    ax[3].legend(loc="upper right")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def compare(
    traces: Sequence[tuple[str, Trace]],
    signals: Sequence[tuple[str, str, float]],
    title: str,
    path: Path,
    reference: tuple[str, str, float] | None = None,
) -> None:
    """One panel per (attribute-expression, label, scale); expression 'x-z1' means x minus z1."""
    fig, axes = plt.subplots(len(signals), 1, figsize=(9, 3.2 * len(signals)), sharex=True, squeeze=False)
    for ax, (expr, label, scale) in zip(axes[:, 0], signals, strict=True):
        if reference is not None and reference[0] == expr:
            tr0 = traces[0][1]
            ax.plot(tr0.t, _eval(tr0, reference[1]) * reference[2], "k--", lw=1, label="true")
        for name, tr in traces:
            ax.plot(tr.t, _eval(tr, expr) * scale, lw=1, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _eval(tr: Trace, expr: str):  # type: ignore[no-untyped-def]
    if "-" in expr:
        a, b = expr.split("-", 1)
        return getattr(tr, a) - getattr(tr, b)
    return getattr(tr, expr)
