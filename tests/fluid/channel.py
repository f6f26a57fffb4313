#!/usr/bin/env python3
"""Turbulent channel flow with k-epsilon (prm/channel/channel.prm).

Water between plane walls, half-height h, periodic along the flow, driven by
a mean pressure gradient G. The force balance fixes the wall shear
tau_w = G h, so u_tau = sqrt(G h / rho) is known before the run; the bulk
velocity U_b and the profile are what the model computes. The mesh walls lie
delta off the physical walls (the wall function), so the wall distance of a
point at y is y + delta.

Checks, at each of --cells (cells across the channel; the finest run is the
reference of the refinement study and is one level finer than the others):
  1. steady state and force balance: the wall function's u_tau (from the
     y+ column) within 0.5% of sqrt(G h / rho);
  2. friction: C_f = tau_w / (rho U_b^2 / 2) within 10% of Dean's
     correlation C_f = 0.073 Re_b^(-1/4), Re_b = 2 h U_b / nu;
  3. log law: in every cell with 30 < y+ < 0.3 Re_tau at its centre, the
     cell mean of u / u_tau within 5% of the cell mean of
     ln(y+) / 0.41 + 5.2;
  4. positivity: no cell ever needed the floor of k or epsilon
     (turbulence_floored_cells = 0) and k, epsilon > 0 in the profile;
  5. convergence: |U_b - U_b(finest)| decreases with refinement, and the
     second finest is within 1% of the finest.
--plot writes doc/validation/channel.png (u+ against y+ with the log law).
Exit status 0 when every bound holds.
"""
import argparse
import csv
import math
import os
import subprocess
import sys

RHO, MU = 1000.0, 1e-3
NU = MU / RHO
KAPPA, B = 0.41, 5.2


def log_law_mean(y0, y1, u_tau, delta):
    """Mean over [y0, y1] (wall distance y + delta) of ln(y+)/kappa + B."""
    a, b = (y0 + delta) * u_tau / NU, (y1 + delta) * u_tau / NU
    # int ln(s) ds = s ln s - s
    integral = (b * math.log(b) - b) - (a * math.log(a) - a)
    return integral / (b - a) / KAPPA + B


def run(args, cells):
    out = os.path.join(args.runs, "cells-%d" % cells)
    cmd = ["mpirun", "-np", str(args.np)] if args.np > 1 else []
    cmd += [args.sable, args.prm,
            "--set", "Output directory=" + out,
            # Two square cells along the flow: the fully developed flow does
            # not depend on the period, and the fluid's preconditioner
            # degrades on thin cells and with advection along long periodic
            # boxes (doc/validation/fluid.md).
            "--set", "Geometry/Box/Subdivisions=2, %d" % cells,
            "--set", "Geometry/Box/Extents=%.17g, %.17g" % (
                4 * args.half_height / cells, 2 * args.half_height),
            "--set", "Postprocess/Fluid profile/Number of bins=%d" % cells]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    rows = list(csv.DictReader(open(os.path.join(out, "statistics.csv"))))
    profile = list(csv.DictReader(open(os.path.join(out, "fluid_profile.csv"))))
    return rows, profile


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--sable", required=True)
    p.add_argument("--prm", required=True)
    p.add_argument("--runs", required=True)
    p.add_argument("--np", type=int, default=1)
    p.add_argument("--cells", default="8,16,32,64,128")
    p.add_argument("--gradient", type=float, default=8.0)
    p.add_argument("--half-height", type=float, default=0.05)
    p.add_argument("--delta", type=float, default=2e-3)
    p.add_argument("--plot", action="store_true")
    args = p.parse_args()
    os.makedirs(args.runs, exist_ok=True)

    h, delta = args.half_height, args.delta
    u_tau = math.sqrt(args.gradient * h / RHO)
    re_tau = u_tau * h / NU
    print("channel: h = %g m, G = %g Pa/m, u_tau = %.6g m/s, Re_tau = %.6g, "
          "delta+ = %.4g" % (h, args.gradient, u_tau, re_tau,
                             delta * u_tau / NU))
    failures = []
    bulk = {}
    curves = {}
    cells_list = [int(c) for c in args.cells.split(",")]
    for cells in cells_list:
        rows, profile = run(args, cells)
        last = rows[-1]
        u_tau_wall = float(last["turbulence_y_plus_max"]) * NU / delta
        u_tau_min = float(last["turbulence_y_plus_min"]) * NU / delta
        ub = float(last["fluid_bulk_velocity"])
        bulk[cells] = ub
        re_b = 2 * h * ub / NU
        cf = 2 * (u_tau / ub) ** 2
        dean = 0.073 * re_b ** -0.25
        floored = max(int(r["turbulence_floored_cells"]) for r in rows)
        print("  %4d cells across: U_b = %.6g m/s, Re_b = %.6g, C_f = %.6g "
              "(Dean %.6g, %+.2f%%), wall u_tau %.6g (%+.3f%%), floored cells "
              "%d" % (cells, ub, re_b, cf, dean, 100 * (cf / dean - 1),
                      u_tau_wall, 100 * (u_tau_wall / u_tau - 1), floored))
        if abs(u_tau_wall / u_tau - 1) > 5e-3 or \
           abs(u_tau_min / u_tau - 1) > 5e-3:
            failures.append("%d cells: wall u_tau %.6g / %.6g, force balance "
                            "%.6g" % (cells, u_tau_min, u_tau_wall, u_tau))
        if abs(cf / dean - 1) > 0.10:
            failures.append("%d cells: C_f %.6g is %.1f%% off Dean's %.6g"
                            % (cells, cf, 100 * (cf / dean - 1), dean))
        if floored:
            failures.append("%d cells: k or epsilon floored" % cells)
        dy = 2 * h / cells
        worst = 0.0
        pts = []
        for r in profile:
            y = float(r["y"])
            k, eps = float(r["k"]), float(r["epsilon"])
            if not (k > 0 and eps > 0):
                failures.append("%d cells: k = %g, epsilon = %g at y = %g"
                                % (cells, k, eps, y))
            if y > h:
                continue
            y_plus = (y + delta) * u_tau / NU
            u_plus = float(r["velocity"]) / u_tau
            pts.append((y_plus, u_plus))
            if 30 < y_plus < 0.3 * re_tau:
                law = log_law_mean(y - dy / 2, y + dy / 2, u_tau, delta)
                worst = max(worst, abs(u_plus / law - 1))
        curves[cells] = pts
        print("        log law: largest deviation of the cell means %.2f%% "
              "(30 < y+ < %.4g)" % (100 * worst, 0.3 * re_tau))
        if worst > 0.05:
            failures.append("%d cells: u+ %.1f%% off the log law"
                            % (cells, 100 * worst))
    finest = cells_list[-1]
    errors = [abs(bulk[c] - bulk[finest]) for c in cells_list[:-1]]
    print("  U_b against the finest run (%d cells): %s" % (
        finest, ", ".join("%d: %.3g%%" % (c, 100 * e / bulk[finest])
                          for c, e in zip(cells_list, errors))))
    if any(b > a for a, b in zip(errors, errors[1:])):
        failures.append("U_b does not converge: %s" % errors)
    if len(errors) and errors[-1] > 0.01 * bulk[finest]:
        failures.append("U_b of %d cells is %.2f%% off the finest run"
                        % (cells_list[-2], 100 * errors[-1] / bulk[finest]))

    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 4.2))
        ys = [30 * (re_tau / 30) ** (i / 100) for i in range(101)]
        ax.semilogx(ys, [math.log(y) / KAPPA + B for y in ys], "k-",
                    label="log law, kappa 0.41, B 5.2")
        for cells, pts in curves.items():
            ax.semilogx([q[0] for q in pts], [q[1] for q in pts], "o",
                        ms=3, label="k-epsilon, %d cells across" % cells)
        ax.axvline(delta * u_tau / NU, color="grey", ls=":",
                   label="mesh wall (delta+ = %.0f)" % (delta * u_tau / NU))
        ax.set_xlabel("y+ = (y + delta) u_tau / nu")
        ax.set_ylabel("u+ = u / u_tau (cell means)")
        ax.set_title("Channel flow, Re_tau = %.0f" % re_tau)
        ax.legend(fontsize=8)
        fig.tight_layout()
        here = os.path.dirname(os.path.abspath(__file__))
        fig.savefig(os.path.join(here, "..", "..", "doc", "validation",
                                 "channel.png"), dpi=120)

    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
