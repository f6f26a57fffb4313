#!/usr/bin/python3
"""Adaptive-refinement study: one case at several uniform levels and several
adaptive settings; the error (against the analytic solution, or against a
uniform run one level finer than any run compared) against the number of
cells and the wall time.

    contrib/refinement_study.py CASE --sable build/sable [--runs DIR]

CASE is 'packed-bed' (p_s against phi_max rho_s g (H - y), bed top inside a
cell) or 'collapse' (the column collapse of prm/column_collapse: the deposit
profile A(x) at t = 0.4 s against the finest uniform run). Writes
doc/refinement-study/<case>.md and .png and assembles doc/refinement-study.md.
Exits non-zero when adaptive refinement does not reach the error of the
finest uniform run it is compared with, with fewer cells.
"""
import argparse
import csv
import os
import subprocess
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

TOP = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(TOP, "doc", "refinement-study")


def uniform(level):
    return {"Mesh refinement/Initial global refinement": level,
            "Mesh refinement/Initial adaptive refinement": 0,
            "Mesh refinement/Time steps between refinement": 0,
            "Mesh refinement/Minimum level": 0,
            "Mesh refinement/Maximum level": level}


def adaptive(base, top, every, criteria):
    return {"Mesh refinement/Initial global refinement": base,
            "Mesh refinement/Initial adaptive refinement": top - base,
            "Mesh refinement/Time steps between refinement": every,
            "Mesh refinement/Minimum level": base,
            "Mesh refinement/Maximum level": top,
            "Mesh refinement/Criteria": criteria}


CASES = {
    "packed-bed": dict(
        title="Packed bed at rest, bed top inside a cell",
        prm="tests/granular/packed_bed_rest.prm",
        common={"Testing": "false",
                "Time stepping/End time": 0.05,
                "Time stepping/Maximum number of steps": 1000000,
                "Geometry/Box/Subdivisions": "4,4",
                "Initial condition/Box/Upper corner": "1,0.43",
                "Postprocess/Packed bed/Bed height": 0.43,
                "Postprocess/Packed bed/Maximum speed": -1},
        uniform=[1, 2, 3, 4, 5, 6],
        reference=None,
        adaptive=[(1, 4, 10, "free surface"), (1, 5, 10, "free surface"),
                  (1, 6, 10, "free surface"), (3, 6, 10, "free surface")],
        error="relative L1 error of p_s against phi_max rho_s g (H - y) "
              "at t = 0.05 s",
        notes="The error sits in the surface row of cells (below it the "
              "finite-volume p_s is exact), so an adaptive mesh with the "
              "uniform run's finest level at the surface has its error to "
              "round-off. The bed top 0.43 falls at a different depth into "
              "its cell at each level, hence the non-monotone level 5.",
    ),
    "collapse": dict(
        title="Column collapse (a = 2, mu(I)), deposit profile at t = 0.4 s",
        prm="prm/column_collapse/column_collapse.prm",
        common={"Time stepping/End time": 0.4,
                "Output/Format": "none",
                "Postprocess/Pile shape/Profile stations": 1200},
        uniform=[1, 2, 3],
        reference=4,
        adaptive=[(1, 3, 10, "free surface"), (1, 3, 5, "free surface"),
                  (1, 3, 10, "free surface, shear"),
                  (1, 3, 5, "free surface, shear"),
                  (2, 3, 5, "free surface, shear"),
                  (1, 3, 5, "free surface, strain rate")],
        error="relative L1 distance of the deposit profile A(x) = "
              "int phi_s/phi_max dy from the uniform level-4 run at t = 0.4 s",
        notes="With the free-surface criterion alone the adaptive runs "
              "stay near uniform level 2 with fewer than half its cells, "
              "well short of level 3, because the flowing layer inside the "
              "pile, on which the deposit depends, is left at level 1. The "
              "shear criterion refines it too. The run with minimum level 2 "
              "is less accurate than those with minimum level 1, with twice "
              "the cells; not explained yet (a guess: more cells cross the "
              "level-2/3 boundary back and forth, and each coarsening "
              "averages the momentum). The strain-rate criterion, shear "
              "without the rigid rotation, does about what shear does here "
              "(the collapse has little rotation to leave out).",
    ),
}


def run(sable, runs, name, prm, settings):
    """Run (or reuse) one configuration; return its directory."""
    out = os.path.join(runs, name)
    done = os.path.join(out, "done")
    if os.path.exists(done):
        return out
    os.makedirs(out, exist_ok=True)
    args = [sable, os.path.join(TOP, prm)]
    settings = dict(settings)
    settings["Output directory"] = out
    for k, v in settings.items():
        args += ["--set", f"{k}={v}"]
    print("running", name, flush=True)
    start = time.time()
    with open(os.path.join(out, "log"), "w") as log:
        rc = subprocess.call(args, stdout=log, stderr=subprocess.STDOUT)
    if rc != 0:
        sys.exit(f"{name}: sable failed (exit {rc}); see {out}/log")
    with open(done, "w") as f:
        f.write(f"{time.time() - start}\n")
    return out


def statistics(out):
    with open(os.path.join(out, "statistics.csv")) as f:
        return list(csv.DictReader(f))


def profile(out):
    with open(os.path.join(out, "height_profile.csv")) as f:
        rows = list(csv.DictReader(f))
    return [float(r["x"]) for r in rows], [float(r["profile"]) for r in rows]


def measure(case, out, reference):
    rows = statistics(out)
    cells = [float(r["n_cells"]) for r in rows]
    result = dict(cells_mean=sum(cells) / len(cells), cells_max=max(cells),
                  wall=float(rows[-1]["wall_time"]), steps=len(rows) - 1)
    if case == "packed-bed":
        result["error"] = float(rows[-1]["packed_bed_p_error_l1"])
    else:
        x, a = profile(out)
        xr, ar = reference
        assert x == xr, "profiles at different stations"
        result["error"] = sum(abs(p - q) for p, q in zip(a, ar)) / sum(ar)
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("case", choices=sorted(CASES))
    parser.add_argument("--sable", required=True)
    parser.add_argument("--runs", default="refinement-runs")
    a = parser.parse_args()
    c = CASES[a.case]
    runs = os.path.abspath(os.path.join(a.runs, a.case))
    sable = os.path.abspath(a.sable)

    reference = None
    if c["reference"] is not None:
        ref = run(sable, runs, f"uniform-{c['reference']}", c["prm"],
                  {**c["common"], **uniform(c["reference"])})
        reference = profile(ref)
        ref_stats = measure(a.case, ref, reference)
    rows = []
    for level in c["uniform"]:
        out = run(sable, runs, f"uniform-{level}", c["prm"],
                  {**c["common"], **uniform(level)})
        rows.append(("uniform", f"level {level}", level,
                     measure(a.case, out, reference)))
    for base, top, every, crit in c["adaptive"]:
        tag = crit.replace(", ", "+").replace(" ", "-")
        out = run(sable, runs, f"adaptive-{base}-{top}-{every}-{tag}", c["prm"],
                  {**c["common"], **adaptive(base, top, every, crit)})
        rows.append(("adaptive",
                     f"levels {base}-{top}, every {every} steps ({crit})",
                     top, measure(a.case, out, reference)))

    # The verdict: the finest uniform run compared, and the adaptive runs
    # with no finer level. "Reaches" is to six significant digits: where the
    # error sits in the cells that both meshes resolve alike (the packed
    # bed's surface row) the two agree to round-off.
    finest = max((r for r in rows if r[0] == "uniform"), key=lambda r: r[2])
    target, target_cells = finest[3]["error"], finest[3]["cells_mean"]
    winners = [r for r in rows if r[0] == "adaptive" and r[2] <= finest[2]
               and r[3]["error"] <= target * (1 + 1e-6)
               and r[3]["cells_mean"] < target_cells]
    best = min(winners, key=lambda r: r[3]["cells_mean"]) if winners else None

    # Plot.
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for kind, marker in (("uniform", "o-"), ("adaptive", "s")):
        sel = [r for r in rows if r[0] == kind]
        for i, key in enumerate(("cells_mean", "wall")):
            ax[i].loglog([r[3][key] for r in sel], [r[3]["error"] for r in sel],
                         marker, label=kind)
            if kind == "adaptive":
                for r in sel:
                    short = (r[1].replace("levels ", "").replace(", every ", "/")
                             .replace(" steps", "")
                             .replace(" (free surface, shear)", " FS+shear")
                             .replace(" (free surface, strain rate)",
                                      " FS+strain")
                             .replace(" (free surface)", " FS"))
                    ax[i].annotate(short, (r[3][key], r[3]["error"]),
                                   fontsize=7, xytext=(3, 3),
                                   textcoords="offset points")
    ax[0].set_xlabel("cells (mean over the run); adaptive: levels/steps "
                     "between refinements, criteria")
    ax[1].set_xlabel("wall time (s, 1 rank)")
    for x in ax:
        x.set_ylabel("error")
        x.grid(True, which="both", alpha=0.3)
        x.legend()
    fig.suptitle(c["title"], fontsize=10)
    fig.tight_layout()
    os.makedirs(DOC, exist_ok=True)
    png = os.path.join(DOC, f"{a.case}.png")
    fig.savefig(png, dpi=110)

    lines = [f"## {c['title']}", "",
             f"Error: {c['error']}. Case `{c['prm']}` with "
             + ", ".join(f"`{k}={v}`" for k, v in c["common"].items()) + ".",
             ""]
    if reference is not None:
        lines += [f"Reference: uniform level {c['reference']}, "
                  f"{ref_stats['cells_mean']:.0f} cells, "
                  f"{ref_stats['steps']} steps, {ref_stats['wall']:.0f} s.", ""]
    lines += ["| run | mesh | cells (mean) | cells (max) | steps | wall time (s) "
              "| error |", "|---|---|---|---|---|---|---|"]
    for kind, label, _, m in rows:
        lines.append(f"| {kind} | {label} | {m['cells_mean']:.0f} | "
                     f"{m['cells_max']:.0f} | {m['steps']} | {m['wall']:.3g} | "
                     f"{m['error']:.6g} |")
    lines.append("")
    if best:
        m = best[3]
        lines.append(
            f"**Adaptive reaches the finest uniform run's error with fewer "
            f"cells: PASS.** {best[1]}: error {m['error']:.6g} against "
            f"{target:.6g} (uniform {finest[1]}) with {m['cells_mean']:.0f} "
            f"cells on average against {target_cells:.0f}, "
            f"{100 * (1 - m['cells_mean'] / target_cells):.0f}% fewer "
            f"({target_cells / m['cells_mean']:.1f}x), in "
            f"{m['wall']:.3g} s against {finest[3]['wall']:.3g} s.")
    else:
        lines.append(
            f"**Adaptive reaches the finest uniform run's error with fewer "
            f"cells: FAIL.** No adaptive setting reached {target:.6g} "
            f"(uniform {finest[1]}) with fewer than {target_cells:.0f} cells.")
    if c.get("notes"):
        lines += ["", c["notes"]]
    lines += ["", f"![{a.case}](refinement-study/{a.case}.png)", "",
              f"Reproduce: `/usr/bin/python3 contrib/refinement_study.py "
              f"{a.case} --sable build/sable` (runs go to refinement-runs/; "
              f"existing runs are reused).", ""]
    with open(os.path.join(DOC, f"{a.case}.md"), "w") as f:
        f.write("\n".join(lines))

    # Assemble the page from the sections present.
    page = ["# Adaptive-refinement study", "",
            "Generated by `contrib/refinement_study.py` (ctest label "
            "`validation`: `ctest -L validation -R refinement`). Each case runs "
            "at several uniform levels and several adaptive settings (the "
            "`free surface` criterion: refine where phi_s/phi_max jumps across "
            "a face, coarsen where it does not); the mean number of cells over "
            "the run measures the cost. Wall times are on 1 rank of this "
            "machine.", ""]
    for name in sorted(CASES):
        p = os.path.join(DOC, f"{name}.md")
        if os.path.exists(p):
            with open(p) as f:
                page.append(f.read())
    with open(os.path.join(TOP, "doc", "refinement-study.md"), "w") as f:
        f.write("\n".join(page))
    print("\n".join(lines))
    return 0 if best else 1


if __name__ == "__main__":
    sys.exit(main())
