#!/usr/bin/python3
"""Plots a scenario trace (trace.csv of `ciid scenario`) in the paper's layouts:

  sanding (Fig. 4): z force (target, controller output, simulator); the controller's inferred
                    contact modes; primal and dual feasibility; solver wall time.
  jumping (Fig. 5): base-height target and response; primal and dual feasibility; solver wall time.
  generic:          tracked position, contact forces, feasibility, wall time.

Writes one PNG into --out and prints its path. Needs Debian's matplotlib (/usr/bin/python3)."""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

MODE_NAMES = ["no contact", "break", "stick", "slide"]  # trace codes 0..3
MODE_COLORS = ["#f2f2f2", "#d62728", "#1f77b4", "#ff7f0e"]


def load(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"plot_scenario: {path}: no rows")
    cols = {k: [float(r[k]) for r in rows] for k in rows[0]}
    return cols


def first(cols, prefix, suffix):
    for k in cols:
        if k.startswith(prefix) and k.endswith(suffix):
            return k
    return None


def phase_lines(ax, cols):
    t, ph = cols["t"], cols["phase"]
    for i in range(1, len(t)):
        if ph[i] != ph[i - 1]:
            ax.axvline(t[i], color="0.8", linewidth=0.6, zorder=0)


def feasibility(ax, cols):
    t = cols["t"]
    floor = 1e-16  # log axes: exact zeros drawn at the floor
    for key, label in (("primal_residual", "primal feasibility"), ("dual_residual", "dual feasibility"),
                       ("complementarity", "NCP complementarity")):
        ax.semilogy(t, [max(v, floor) for v in cols[key]], label=label, linewidth=0.8)
    ax.set_ylabel("residual (log)")
    ax.legend(loc="upper right", fontsize="small", ncol=3)
    ax.grid(True, which="major", alpha=0.4)


def wall_time(ax, cols):
    t = cols["t"]
    ax.semilogy(t, [max(v, 1e-1) for v in cols["solve_us"]], label="QPCC solve", linewidth=0.8)
    ax.semilogy(t, [max(v, 1e-1) for v in cols["step_us"]], label="whole tick", linewidth=0.6, alpha=0.7)
    ax.axhline(1000.0, color="k", linestyle="--", linewidth=0.8, label="1 ms period")
    ax.set_ylabel("wall time [µs] (log)")
    ax.legend(loc="upper right", fontsize="small", ncol=3)
    ax.grid(True, which="major", alpha=0.4)


def modes(ax, cols):
    slots = sorted((k for k in cols if k.startswith("mode")), key=lambda k: int(k[4:]))
    used = [k for k in slots if any(v != 0 for v in cols[k])]
    if not used:
        ax.text(0.5, 0.5, "no contact", transform=ax.transAxes, ha="center")
        return
    t = cols["t"]
    grid = [cols[k] for k in used]
    ax.imshow(grid, aspect="auto", interpolation="nearest", cmap=ListedColormap(MODE_COLORS), vmin=-0.5,
              vmax=3.5, extent=(t[0], t[-1], len(used) - 0.5, -0.5))
    ax.set_yticks(range(len(used)))
    ax.set_yticklabels([f"contact {k[4:]}" for k in used], fontsize="small")
    ax.set_ylabel("inferred mode")
    ax.legend(handles=[Patch(color=c, label=n) for c, n in zip(MODE_COLORS, MODE_NAMES)], loc="upper right",
              fontsize="small", ncol=4)


def where_on(cols, column, weight_column, minimum):
    """The column where the task's weight scale is >= minimum (NaN elsewhere: not drawn)."""
    w = cols.get(weight_column, [1.0] * len(cols[column]))
    return [v if wi >= minimum else float("nan") for v, wi in zip(cols[column], w)]


def finish(fig, axes, cols, title, row):
    """Feasibility and wall time in axes[row], axes[row + 1]; phase lines, labels, layout."""
    feasibility(axes[row], cols)
    wall_time(axes[row + 1], cols)
    for a in axes:
        phase_lines(a, cols)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def sanding(cols, title):
    t = cols["t"]
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(10, 10),
                             gridspec_kw={"height_ratios": [3, 1.5, 2, 2]})
    ax = axes[0]
    target = first(cols, "tgt_", "_f")
    if target:
        ax.plot(t, where_on(cols, target, target[:-2] + "_w", 1e-9), "k--", label="target (force task on)",
                linewidth=1.2)
    ax.plot(t, cols["ctrl_fz"], label="controller output (predicted)", linewidth=1.0)
    ax.plot(t, cols["sim_fz"], label="simulator", linewidth=0.8, alpha=0.8)
    ax.set_ylabel("z contact force [N]")
    ax.legend(loc="lower right", fontsize="small")
    ax.grid(True, alpha=0.4)
    modes(axes[1], cols)
    return finish(fig, axes, cols, title, 2)


def flight_spans(ax, cols):
    t, f = cols["t"], cols["sim_fn"]
    start = None
    for i, v in enumerate(f + [1.0]):
        air = i < len(f) and v <= 1e-3
        if air and start is None:
            start = t[i]
        elif not air and start is not None:
            ax.axvspan(start, t[min(i, len(t) - 1)], color="#9ecae1", alpha=0.35, zorder=0)
            start = None


def jumping(cols, title):
    t = cols["t"]
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(10, 8), gridspec_kw={"height_ratios": [3, 2, 2]})
    ax = axes[0]
    flight_spans(ax, cols)
    if "tgt_base_z" in cols:
        # Drawn where the height task is on (a jump script releases it in flight).
        ax.plot(t, where_on(cols, "tgt_base_z", "tgt_base_w", 0.01), "k--", label="base-height target (task on)",
                linewidth=1.2)
    ax.plot(t, cols["base_z"], label="simulator response", linewidth=1.2)
    ax.plot([], [], color="#9ecae1", linewidth=6, alpha=0.6, label="no foot force (flight)")
    ax.set_ylabel("base height [m]")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(True, alpha=0.4)
    return finish(fig, axes, cols, title, 1)


def generic(cols, title):
    t = cols["t"]
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(10, 10))
    ax = axes[0]
    for axis in "xyz":
        for prefix in ("frame_", "base_"):
            k = prefix + axis
            if k in cols:
                ax.plot(t, cols[k], label=k, linewidth=1.0)
                break
    ax.set_ylabel("position [m]")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.4)
    axes[1].plot(t, cols["ctrl_fn"], label="controller (predicted)")
    if "sim_fn" in cols:  # a process-mode trace (the daemon's) has no simulator forces
        axes[1].plot(t, cols["sim_fn"], label="simulator", alpha=0.8)
    axes[1].set_ylabel("normal force sum [N]")
    axes[1].legend(loc="best", fontsize="small")
    axes[1].grid(True, alpha=0.4)
    feasibility(axes[2], cols)
    wall_time(axes[3], cols)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("trace", help="trace.csv written by `ciid scenario`")
    parser.add_argument("--out", required=True, help="folder for the PNG")
    parser.add_argument("--layout", default="auto", choices=["auto", "sanding", "jumping", "generic"])
    parser.add_argument("--title", default="")
    args = parser.parse_args()
    cols = load(args.trace)
    layout = args.layout
    if layout == "auto":
        if first(cols, "tgt_", "_f") and "frame_z" in cols:
            layout = "sanding"
        elif "base_z" in cols and "tgt_base_z" in cols:
            layout = "jumping"
        else:
            layout = "generic"
    title = args.title or os.path.basename(os.path.dirname(os.path.abspath(args.trace)))
    fig = {"sanding": sanding, "jumping": jumping, "generic": generic}[layout](cols, title)
    name = {"sanding": "fig4_sanding.png", "jumping": "fig5_jumping.png", "generic": "scenario.png"}[layout]
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, name)
    fig.savefig(path, dpi=110)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
