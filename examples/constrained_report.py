"""The constrained experiment's tables and figures (docs/constrained.md).

Reads the run folders of the two tables and the campaign made by the commands in
examples/constrained.toml and examples/constrained-campaign.toml (and the same table
without any bound), prints the page's Markdown tables and writes its two figures::

    python examples/constrained_report.py --constrained results/constrained-table \\
        --unconstrained results/unconstrained-table [--unconstrained DIR ...] \\
        --campaign results/constrained-campaign --figures docs/figures

Every bound is the experiment's: |u| <= 0.2 N m per axis and |phi|, |theta| <= 45 deg,
applied to the unconstrained runs too, to show what they would have violated.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from cosim.indices import constraint_stats
from cosim.results import RunResult, load_result

U_MAX = 0.2  # [N m] per axis
ANGLE_MAX = math.radians(45.0)  # [rad]
CONTROLLERS = ("rmcmpc", "mcmpc", "lqr", "smc", "ismc")
LABELS = {"rmcmpc": "RMCMPC", "mcmpc": "MCMPC", "lqr": "LQR", "smc": "SMC", "ismc": "ISMC"}
FAMILIES = {"regulation (conditions 1-4: from (40, -30, 20) deg to zero), first 3 s":
            ((1, 2, 3, 4), 3.0),
            "tracking (conditions 5-8: sinusoidal targets from zero), first 10 s":
            ((5, 6, 7, 8), 10.0)}
"""Title -> (conditions, the time shown [s]): the bounds act in the transients."""
DISTURBANCE = {1: "none", 2: "constant", 3: "periodic", 4: "square",
               5: "none", 6: "constant", 7: "periodic", 8: "square"}


def _runs(table_dir: Path) -> dict[tuple[int, str], RunResult]:
    """(condition, controller) -> the seed-0 run of a ``cosim table`` folder."""
    out = {}
    for c in range(1, 9):
        for ctrl in CONTROLLERS:
            folder = table_dir / "runs" / f"c{c}-{ctrl}-s0"
            if (folder / "run.json").is_file():
                out[(c, ctrl)] = load_result(folder)
    return out


def _iae(run: RunResult) -> float:
    """The IAE summed over phi, theta, psi [rad], per-step convention."""
    return float(np.sum(run.indices().iae))


def _stats(run: RunResult) -> dict:
    k = run.n_steps
    bound = np.full(3, U_MAX)
    return constraint_stats(run.outputs[:k], run.command[:k], -bound, bound, ANGLE_MAX)


def _fmt(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.4g}"


def indices_table(con: dict, unc: dict) -> str:
    """IAE (sum of the three angles) with and without bounds, and their ratio."""
    lines = ["| condition | disturbance | " + " | ".join(
        f"{LABELS[c]} IAE bounded / free" for c in CONTROLLERS) + " |",
        "|---|---|" + "---|" * len(CONTROLLERS)]
    for c in range(1, 9):
        cells = []
        for ctrl in CONTROLLERS:
            a, b = con.get((c, ctrl)), unc.get((c, ctrl))
            if a is None or b is None:
                cells.append("-")
                continue
            ia, ib = _iae(a), _iae(b)
            flag = " (diverged)" if a.divergence() else ""
            cells.append(f"{_fmt(ia)} / {_fmt(ib)} (x{ia / ib:.2f}){flag}")
        lines.append(f"| {c} | {DISTURBANCE[c]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def bounds_table(runs: dict, label: str) -> str:
    """Peak |u|, share of steps at a bound and angle violations per run."""
    lines = [f"| condition | controller ({label}) | peak abs(u) x, y, z [N m] | "
             "steps at a bound x, y, z [%] | angle violations [steps] | worst excess [deg] |",
             "|---|---|---|---|---|---|"]
    for c in range(1, 9):
        for ctrl in CONTROLLERS:
            run = runs.get((c, ctrl))
            if run is None:
                continue
            s = _stats(run)
            peak = ", ".join(f"{s['peak_u'][a]:.3f}" for a in "xyz")
            share = ", ".join(f"{100 * s['at_bound_share'][a]:.1f}" for a in "xyz")
            ang = s["angle"]
            lines.append(f"| {c} | {LABELS[ctrl]} | {peak} | {share} | {ang['violations']} | "
                         f"{math.degrees(ang['worst_excess']):.2f} |")
    return "\n".join(lines)


def headline(con: dict, unc: dict) -> str:
    """RMCMPC's IAE against MCMPC's and ISMC's under the disturbed conditions."""
    lines = []
    for other in ("mcmpc", "ismc"):
        for runs, label in ((con, "bounded"), (unc, "free")):
            ratios = [_iae(runs[(c, "rmcmpc")]) / _iae(runs[(c, other)])
                      for c in (2, 3, 4, 6, 7, 8) if (c, "rmcmpc") in runs and (c, other) in runs]
            if ratios:
                lines.append(f"- {label}: RMCMPC IAE / {LABELS[other]} IAE over the disturbed "
                             f"conditions: {min(ratios):.3f}-{max(ratios):.3f} "
                             f"(geometric mean {math.exp(np.mean(np.log(ratios))):.3f})")
    return "\n".join(lines)


def campaign_table(campaign_dir: Path) -> str:
    """5-seed means (and spread) of the summed IAE per condition and controller."""
    with open(campaign_dir / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    iae: dict[tuple[int, str], list[float]] = defaultdict(list)
    diverged: dict[tuple[int, str], int] = defaultdict(int)
    for r in rows:
        if r["status"] != "done":
            continue
        key = (int(r["condition"]), r["controller"])
        iae[key].append(sum(float(r[f"IAE_{a}"]) for a in ("phi", "theta", "psi")))
        diverged[key] += bool(r.get("reason"))
    ctrls = [c for c in ("rmcmpc", "mcmpc", "ismc") if any(k[1] == c for k in iae)]
    lines = ["| condition | disturbance | " + " | ".join(
        f"{LABELS[c]} IAE mean (min-max)" for c in ctrls) + " | RMCMPC / MCMPC |",
        "|---|---|" + "---|" * (len(ctrls) + 1)]
    for c in sorted({k[0] for k in iae}):
        cells = []
        for ctrl in ctrls:
            v = iae.get((c, ctrl), [])
            cells.append(f"{np.mean(v):.4g} ({min(v):.4g}-{max(v):.4g}), n={len(v)}"
                         + (f", {diverged[(c, ctrl)]} flagged" if diverged[(c, ctrl)] else "")
                         if v else "-")
        ratio = (np.mean(iae[(c, "rmcmpc")]) / np.mean(iae[(c, "mcmpc")])
                 if iae.get((c, "rmcmpc")) and iae.get((c, "mcmpc")) else math.nan)
        lines.append(f"| {c} | {DISTURBANCE[c]} | " + " | ".join(cells) + f" | {_fmt(ratio)} |")
    return "\n".join(lines)


def family_figure(con: dict, unc: dict, conditions: tuple[int, ...], t_max: float,
                  title: str, path: Path) -> None:
    """phi and u_x over the first ``t_max`` [s] per condition: RMCMPC, MCMPC and ISMC,
    bounded (solid) beside unbounded (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"rmcmpc": "tab:red", "mcmpc": "tab:blue", "ismc": "tab:green"}
    fig, axes = plt.subplots(len(conditions), 2, figsize=(11, 2.4 * len(conditions)),
                             sharex=True, squeeze=False)
    for row, c in enumerate(conditions):
        for ctrl, colour in colours.items():
            for runs, style, tag in ((unc, "--", "free"), (con, "-", "bounded")):
                run = runs.get((c, ctrl))
                if run is None:
                    continue
                k = int(np.searchsorted(run.t[:run.n_steps], t_max))
                axes[row, 0].plot(run.t[:k], np.degrees(run.outputs[:k, 0]), style,
                                  color=colour, lw=0.9, label=f"{LABELS[ctrl]} {tag}")
                axes[row, 1].plot(run.t[:k], run.command[:k, 0], style, color=colour, lw=0.7)
        axes[row, 0].set_ylabel(f"c{c}: phi [deg]")
        axes[row, 1].set_ylabel("u_x [N m]")
        for sign in (-1, 1):
            axes[row, 1].axhline(sign * U_MAX, color="grey", lw=0.6, ls=":")
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    """Print the page's tables and write its figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--constrained", type=Path, required=True)
    p.add_argument("--unconstrained", type=Path, required=True, action="append",
                   help="a table folder without bounds (repeatable; the runs are merged)")
    p.add_argument("--campaign", type=Path, default=None)
    p.add_argument("--figures", type=Path, default=None, metavar="DIR")
    args = p.parse_args()
    con = _runs(args.constrained)
    unc = {k: v for folder in args.unconstrained for k, v in _runs(folder).items()}
    print("## IAE with and without bounds\n")
    print(indices_table(con, unc) + "\n")
    print(headline(con, unc) + "\n")
    print("## Bounds: bounded runs\n")
    print(bounds_table(con, "bounded") + "\n")
    print("## Bounds: free runs measured against the same bounds\n")
    print(bounds_table(unc, "free") + "\n")
    if args.campaign is not None and (args.campaign / "runs.csv").is_file():
        print("## Campaign\n")
        print(campaign_table(args.campaign) + "\n")
    if args.figures is not None:
        args.figures.mkdir(parents=True, exist_ok=True)
        for i, (title, (conds, t_max)) in enumerate(FAMILIES.items()):
            name = ("constrained-regulation.png", "constrained-tracking.png")[i]
            family_figure(con, unc, conds, t_max, title, args.figures / name)
            print(f"wrote {args.figures / name}")


if __name__ == "__main__":
    main()
