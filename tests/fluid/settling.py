#!/usr/bin/env python3
"""Settling of a suspension in a closed box (prm/settling/settling.prm).

In the middle of a uniform suspension the grains settle at the velocity where
drag balances their buoyant weight. With zero net volume flux (closed box) the
fluid moves up at phi_s |v_s| / eps, so the slip is w = |v_s| / eps, and the
1D balances of both phases give beta(w) w = eps phi_s (rho_s - rho_f) g.
This script solves that equation with its own implementation of the drag law
(not Sable's) and compares Sable's region-averaged grain velocity with it.

  terminal:  phi_s = 0.001, Schiller-Naumann: |v_s| within 2% of the law.
  terminal-3d: the same in a 3D box (4 x 4 x 8 cells, 0.05 s).
  hindered:  phi_s = 0.05 ... 0.4, Wen-Yu, d = 50 um (Re_t ~ 0.1): each
             velocity within 2% of the law, and the Richardson-Zaki exponent
             n of v_s = v_t eps^n fitted over the sweep within 10% of 4.65
             (the value for Re_t < 0.2). --plot writes
             doc/validation/hindered_settling.png.
Exit status 0 when every bound holds.
"""
import argparse
import csv
import math
import os
import subprocess
import sys

RHO_S, RHO_F, MU, G = 2500.0, 1000.0, 1e-3, 9.81


def cd_re(re):
    return 24 * (1 + 0.15 * re**0.687) if re < 1000 else 0.44 * re


def beta(law, phi, w, d):
    eps = 1 - phi
    if law == "schiller naumann":
        return 0.75 * cd_re(RHO_F * w * d / MU) * MU * phi / d**2
    if law == "wen yu":
        return 0.75 * cd_re(eps * RHO_F * w * d / MU) * MU * phi * eps**-2.65 / d**2
    raise ValueError(law)


def expected_velocity(law, phi, d):
    """|v_s| of the uniform suspension (bisection on the slip w)."""
    eps = 1 - phi
    target = eps * phi * (RHO_S - RHO_F) * G
    lo, hi = 0.0, 10.0
    for _ in range(200):
        w = 0.5 * (lo + hi)
        if beta(law, phi, w, d) * w > target:
            hi = w
        else:
            lo = w
    return eps * w


def run(args, phi, law, d, tag, extra=()):
    out = os.path.join(args.runs, tag)
    cmd = []
    if args.np > 1:
        cmd = ["mpirun", "-np", str(args.np)]
    cmd += [args.sable, args.prm,
            "--set", "Output directory=" + out,
            "--set", "Output/Format=none",
            "--set", "Initial condition/Box/Solid fraction=%g" % phi,
            "--set", "Drag model/Model name=" + law,
            "--set", "Material/Grain diameter=%g" % d] + list(extra)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    rows = list(csv.DictReader(open(os.path.join(out, "statistics.csv"))))
    # The last tenth of the run: the suspension has long reached its speed.
    tail = rows[-max(1, len(rows) // 10):]
    axis = "z" if "Dimension=3" in extra else "y"
    return -sum(float(r["region_velocity_" + axis]) for r in tail) / len(tail)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=["terminal", "terminal-3d", "hindered"])
    p.add_argument("--sable", required=True)
    p.add_argument("--prm", required=True)
    p.add_argument("--runs", default="settling-runs")
    p.add_argument("--np", type=int, default=1)
    p.add_argument("--plot", action="store_true")
    args = p.parse_args()
    ok = True
    if args.mode.startswith("terminal"):
        law, d, phi = "schiller naumann", 1e-4, 0.001
        extra = () if args.mode == "terminal" else (
            "--set", "Dimension=3",
            "--set", "Geometry/Box/Extents=0.01,0.01,0.02",
            "--set", "Geometry/Box/Subdivisions=4,4,8",
            "--set", "Initial condition/Box/Lower corner=0,0,0",
            "--set", "Initial condition/Box/Upper corner=0.01,0.01,0.018",
            "--set", "Postprocess/Region average/Lower corner=0.002,0.002,0.006",
            "--set", "Postprocess/Region average/Upper corner=0.008,0.008,0.012",
            "--set", "Fluid/Slip boundaries=0,1,2,3",
            "--set", "Time stepping/End time=0.05")
        v = run(args, phi, law, d, "%s-np%d" % (args.mode, args.np), extra)
        ref = expected_velocity(law, phi, d)
        err = abs(v - ref) / ref
        ok = err <= 0.02
        print("terminal velocity (phi_s = %g, %s): Sable %.6g m/s, drag law "
              "%.6g m/s, error %.3g%% (bound 2%%): %s"
              % (phi, law, v, ref, 100 * err, "yes" if ok else "NO"))
    else:
        law, d = "wen yu", 5e-5
        fractions = [0.05, 0.1, 0.2, 0.3, 0.4]
        vt = expected_velocity(law, 1e-9, d)
        re_t = RHO_F * vt * d / MU
        measured, rows = [], []
        for phi in fractions:
            v = run(args, phi, law, d, "hindered-%g-np%d" % (phi, args.np))
            ref = expected_velocity(law, phi, d)
            err = abs(v - ref) / ref
            ok = ok and err <= 0.02
            measured.append(v)
            rows.append((phi, v, ref, err))
            print("phi_s %.2f: Sable %.6g m/s, drag law %.6g m/s, error %.3g%%"
                  % (phi, v, ref, 100 * err))
        xs = [math.log(1 - f) for f in fractions]
        ys = [math.log(v) for v in measured]
        n = len(xs)
        mx, my = sum(xs) / n, sum(ys) / n
        slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum(
            (x - mx) ** 2 for x in xs)
        n_err = abs(slope - 4.65) / 4.65
        ok = ok and n_err <= 0.10
        print("Richardson-Zaki exponent: fitted %.4g, expected 4.65 (Re_t = "
              "%.3g), difference %.3g%% (bound 10%%): %s"
              % (slope, re_t, 100 * n_err, "yes" if n_err <= 0.1 else "NO"))
        if args.plot:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            here = os.path.dirname(os.path.abspath(__file__))
            doc = os.path.join(here, "..", "..", "doc", "validation")
            fig, ax = plt.subplots(figsize=(5, 4))
            e = [1 - f for f in fractions]
            ax.loglog(e, [v / vt for v in measured], "o", label="Sable")
            ee = [0.55 + 0.005 * i for i in range(91)]
            ax.loglog(ee, [x**4.65 for x in ee], "-",
                      label="Richardson-Zaki, n = 4.65")
            ax.set_xlabel("porosity 1 - phi_s")
            ax.set_ylabel("|v_s| / v_t")
            ax.set_title("Hindered settling (Wen-Yu, Re_t = %.2g): n = %.3g"
                         % (re_t, slope), fontsize=9)
            ax.legend()
            fig.tight_layout()
            fig.savefig(os.path.join(doc, "hindered_settling.png"), dpi=120)
    if not ok:
        print("settling: a bound does not hold (see above)", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
