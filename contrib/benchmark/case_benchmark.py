#!/usr/bin/python3
"""Time per step of whole cases (not a test: it prints a table).

    contrib/benchmark/case_benchmark.py --sable build/sable [--steps 30]
        [--cases drum,drum-3d,bed-friction,fluidised-bed] [--max-cells 300000]

Each case runs at increasing global refinement on 1 and 2 ranks for --steps
steps from its initial condition (the drum from rest with its wall turning,
so friction, the moving wall and the QP all act); the table gives the mean
wall time per step of transport, QP, friction and fluid from statistics.csv
(time_transport, time_qp, time_friction, time_fluid; the first 5 steps, with AMG set-ups
on a cold start, left out), the QP's outer and CG iterations and the friction's passes and CG
iterations per step, the
largest resident set of a rank, and the speed-up from 1 to 2 ranks.
"""
import argparse
import csv
import os
import subprocess
import sys
import tempfile

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

CASES = {
    "drum": ("prm/rotating_drum/rotating_drum.prm", [4, 5, 6, 7], {}),
    "drum-3d": ("prm/rotating_drum/rotating_drum_3d.prm", [1, 2, 3], {}),
    "bed-friction": (
        "tests/granular/packed_bed_rest.prm", [2, 3, 4, 5],
        {"Testing": "false", "Geometry/Box/Subdivisions": "16,16",
         "Friction/Model name": "coulomb",
         "Postprocess/Packed bed/Maximum speed": -1}),
    # Water through a packed bed near minimum fluidisation: the fluid solve
    # (Q2-Q1, FGMRES) with the bed's QP.
    "fluidised-bed": ("prm/fluidised_bed/fluidised_bed.prm", [1, 2, 3, 4],
                      {"Fluid/Inlet velocity": "0; 0.005"}),
}


def run(sable, prm, level, ranks, steps, extra):
    with tempfile.TemporaryDirectory() as work:
        settings = {"Mesh refinement/Initial global refinement": level,
                    "Mesh refinement/Initial adaptive refinement": 0,
                    "Mesh refinement/Time steps between refinement": 0,
                    "Time stepping/End time": 1e3,
                    "Time stepping/Maximum number of steps": steps,
                    "Output/Format": "none",
                    "Output directory": os.path.join(work, "run"),
                    **extra}
        args = ["/usr/bin/time", "-f", "%M", "mpirun", "--oversubscribe",
                "-np", str(ranks), sable, os.path.join(TOP, prm)]
        for k, v in settings.items():
            args += ["--set", f"{k}={v}"]
        p = subprocess.run(args, capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"{prm} at level {level} on {ranks} ranks failed:\n"
                     + p.stdout[-2000:] + p.stderr[-2000:])
        peak_mb = int(p.stderr.strip().splitlines()[-1]) / 1024
        with open(os.path.join(work, "run", "statistics.csv")) as f:
            rows = list(csv.DictReader(f))[6:]
    mean = lambda k: (sum(float(r[k]) for r in rows) / len(rows)
                      if k in rows[0] else 0.)
    return dict(cells=int(float(rows[-1]["n_cells"])),
                transport=mean("time_transport"), qp=mean("time_qp"),
                friction=mean("time_friction"),
                qp_it=mean("qp_iterations"),
                qp_cg=mean("qp_linear_iterations"),
                fr_it=mean("friction_cg_iterations"),
                passes=mean("friction_iterations"), peak=peak_mb,
                fluid=mean("time_fluid"), fluid_it=mean("fluid_iterations"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sable", required=True)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--cases", default="drum,drum-3d,bed-friction,fluidised-bed")
    ap.add_argument("--max-cells", type=int, default=300000)
    a = ap.parse_args()
    sable = os.path.abspath(a.sable)
    print("| case | cells | ranks | transport | QP (outer it, CG it) | friction "
          "(passes, CG it) | fluid (FGMRES it) | total | speed-up 1 -> 2 | "
          "peak MB per rank |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in a.cases.split(","):
        prm, levels, extra = CASES[name]
        for level in levels:
            one = None
            for ranks in (1, 2):
                m = run(sable, prm, level, ranks, a.steps, extra)
                total = m["transport"] + m["qp"] + m["friction"] + m["fluid"]
                if ranks == 1:
                    one = total
                speedup = f"{one / total:.2f}" if ranks == 2 else ""
                print(f"| {name} | {m['cells']} | {ranks} | "
                      f"{m['transport']:.3g} | {m['qp']:.3g} "
                      f"({m['qp_it']:.1f}, {m['qp_cg']:.0f}) | {m['friction']:.3g} "
                      f"({m['passes']:.1f}, {m['fr_it']:.0f}) | "
                      f"{m['fluid']:.3g} ({m['fluid_it']:.0f}) | {total:.3g} | "
                      f"{speedup} | {m['peak']:.0f} |", flush=True)
            if m["cells"] * 4 > a.max_cells:
                break


if __name__ == "__main__":
    main()
