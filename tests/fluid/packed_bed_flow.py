#!/usr/bin/env python3
"""Upward flow through a bed of grains (prm/fluidised_bed/fluidised_bed.prm).

Sweeps the inlet velocity and takes, at the end of each run (averaged over its
second half), the superficial velocity U (the flux out of the top over the
width) and the pressure drop (mean p on the plate less that on the outlet).
Checks, with Ergun's law written out here (not Sable's drag law):
  - below minimum fluidisation: the pressure drop within 2% of Ergun's
    L (150 mu (1-e)^2 U / (e^3 d^2) + 1.75 rho_f (1-e) U^2 / (e^3 d)), and the
    bed packed and at rest (phi_s = phi_max, grain speed < 1e-3 U);
  - above it: the pressure drop within 5% of the buoyant weight per area;
  - the minimum fluidisation velocity measured as the crossing of the fitted
    packed branch with the plateau, within 10% of Ergun's.
--plot writes doc/validation/fluidised_bed.png. Exit status 0 when every
bound holds.
"""
import argparse
import csv
import math
import os
import subprocess
import sys

RHO_S, RHO_F, MU, G, D, PHI_MAX, WIDTH = 2500., 1000., 1e-3, 9.81, 5e-4, 0.6, 0.01


def ergun(U, L, e=1 - PHI_MAX):
    return L * (150 * MU * (1 - e)**2 * U / (e**3 * D**2)
                + 1.75 * RHO_F * (1 - e) * U**2 / (e**3 * D))


def run(args, v_in, end, tag):
    out = os.path.join(args.runs, tag)
    cmd = (["mpirun", "-np", str(args.np)] if args.np > 1 else []) + [
        args.sable, args.prm,
        "--set", "Output directory=" + out,
        "--set", "Output/Format=none",
        "--set", "Time stepping/End time=%g" % end,
        "--set", "Fluid/Inlet velocity=0; %g" % v_in]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    rows = list(csv.DictReader(open(os.path.join(out, "statistics.csv"))))
    half = rows[len(rows) // 2:]
    mean = lambda key: sum(float(r[key]) for r in half) / len(half)
    return {"U": mean("fluid_outflux_3") / WIDTH,
            "dp": mean("fluid_pressure_2") - mean("fluid_pressure_3"),
            "phi": float(rows[-1]["max_solid_fraction"]),
            "speed": max(float(r["max_solid_speed"]) for r in half),
            "volume": float(rows[0]["solid_volume"])}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--sable", required=True)
    p.add_argument("--prm", required=True)
    p.add_argument("--runs", default="packed-bed-flow-runs")
    p.add_argument("--np", type=int, default=1)
    p.add_argument("--plot", action="store_true")
    args = p.parse_args()

    # Up to 78% of U_mf: at 94% the top row of cells already creeps (about
    # 1 mm/s): the continuous Q2 fluid velocity cannot jump with the porosity
    # at the bed's surface, and the drag there overshoots (doc/theory.md).
    packed_inlets = [0.0015, 0.003, 0.0045, 0.005]
    fluid_inlets = [0.008, 0.01, 0.012]
    packed = [run(args, v, 0.3, "packed-%g" % v) for v in packed_inlets]
    fluid = [run(args, v, 0.6, "fluidised-%g" % v) for v in fluid_inlets]
    volume = packed[0]["volume"]
    L = volume / (WIDTH * PHI_MAX)
    weight = volume * (RHO_S - RHO_F) * G / WIDTH
    # Ergun's minimum fluidisation: ergun(U) = weight.
    lo, hi = 0., 1.
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ergun(mid, L) < weight else (lo, mid)
    umf_ergun = lo

    ok = True
    print("bed height %.4g m, buoyant weight per area %.5g Pa, Ergun's "
          "U_mf %.5g m/s" % (L, weight, umf_ergun))
    for r in packed:
        ref = ergun(r["U"], L)
        err = abs(r["dp"] - ref) / ref
        still = r["speed"] < 1e-3 * r["U"]
        full = abs(r["phi"] - PHI_MAX) <= 1e-6 * PHI_MAX
        good = err <= 0.02 and still and full
        ok = ok and good
        print("packed    U %.5g m/s: dp %.6g Pa, Ergun %.6g Pa, error %.3g%%, "
              "max phi_s %.7g, max grain speed %.3g m/s: %s"
              % (r["U"], r["dp"], ref, 100 * err, r["phi"], r["speed"],
                 "yes" if good else "NO"))
    for r in fluid:
        err = abs(r["dp"] - weight) / weight
        good = err <= 0.05
        ok = ok and good
        print("fluidised U %.5g m/s: dp %.6g Pa, weight %.6g Pa, error "
              "%.3g%%: %s" % (r["U"], r["dp"], weight, 100 * err,
                              "yes" if good else "NO"))
    # The packed branch dp = a U + b U^2 (least squares), the plateau the
    # mean fluidised dp; U_mf where they cross.
    s11 = sum(r["U"]**2 for r in packed)
    s12 = sum(r["U"]**3 for r in packed)
    s22 = sum(r["U"]**4 for r in packed)
    t1 = sum(r["U"] * r["dp"] for r in packed)
    t2 = sum(r["U"]**2 * r["dp"] for r in packed)
    det = s11 * s22 - s12 * s12
    a, b = (t1 * s22 - t2 * s12) / det, (s11 * t2 - s12 * t1) / det
    plateau = sum(r["dp"] for r in fluid) / len(fluid)
    umf = (-a + math.sqrt(a * a + 4 * b * plateau)) / (2 * b)
    err = abs(umf - umf_ergun) / umf_ergun
    ok = ok and err <= 0.10
    print("minimum fluidisation: measured %.5g m/s, Ergun %.5g m/s, "
          "difference %.3g%% (bound 10%%): %s"
          % (umf, umf_ergun, 100 * err, "yes" if err <= 0.1 else "NO"))

    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        here = os.path.dirname(os.path.abspath(__file__))
        doc = os.path.join(here, "..", "..", "doc", "validation")
        fig, ax = plt.subplots(figsize=(5.5, 4))
        us = [i * 1.2 * umf_ergun / 100 for i in range(101)]
        ax.plot([1e3 * u for u in us], [ergun(u, L) for u in us], "-",
                label="Ergun")
        top = max(r["U"] for r in fluid) * 1.05
        ax.plot([0, 1e3 * top], [weight, weight], "--",
                label="buoyant weight per area")
        ax.plot([1e3 * r["U"] for r in packed], [r["dp"] for r in packed],
                "o", label="Sable, packed")
        ax.plot([1e3 * r["U"] for r in fluid], [r["dp"] for r in fluid],
                "s", label="Sable, fluidised")
        ax.axvline(1e3 * umf, color="grey", lw=0.8)
        ax.set_xlabel("superficial velocity U (mm/s)")
        ax.set_ylabel("pressure drop (Pa)")
        ax.set_title("Bed of 0.5 mm sand in water: U_mf %.3g mm/s "
                     "(Ergun %.3g)" % (1e3 * umf, 1e3 * umf_ergun), fontsize=9)
        ax.set_ylim(0, 1.3 * weight)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(doc, "fluidised_bed.png"), dpi=120)
    if not ok:
        print("packed bed flow: a bound does not hold (see above)",
              file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
