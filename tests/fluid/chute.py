#!/usr/bin/env python3
"""The chute-charging case (prm/chute_charging) for its first 0.3 s.

Checks: the run ends normally; the solid volume in the vessel equals the
volume that entered through the chute (less what left) to 1e-9 relative in
every step; phi_s never exceeds phi_max; k and epsilon never needed their
floor; the gas speed stays bounded by twice the inlet speed.
Exit status 0 when every bound holds.
"""
import argparse
import csv
import os
import subprocess
import sys


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--sable", required=True)
    p.add_argument("--case", required=True, help="prm/chute_charging")
    p.add_argument("--runs", required=True)
    p.add_argument("--np", type=int, default=1)
    args = p.parse_args()
    out = os.path.abspath(args.runs)
    cmd = ["mpirun", "-np", str(args.np)] if args.np > 1 else []
    cmd += [args.sable, "chute_charging.prm",
            "--set", "Output directory=" + out,
            "--set", "Output/Format=none",
            "--set", "Time stepping/End time=0.3"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=args.case)
    rows = list(csv.DictReader(open(os.path.join(out, "statistics.csv"))))
    failures = []
    entered = 0.0
    worst = 0.0
    for r in rows[1:]:
        entered += float(r["inflow_volume"]) - float(r["outflow_volume"])
        worst = max(worst, abs(float(r["solid_volume"]) - entered) /
                    max(entered, 1e-12))
    if worst > 1e-9:
        failures.append("solid volume off the inflow by %.3g relative" % worst)
    phi_max = max(float(r["max_solid_fraction"]) for r in rows)
    if phi_max > 0.6 * (1 + 1e-9):
        failures.append("phi_s reached %.9g > 0.6" % phi_max)
    floored = max(int(r["turbulence_floored_cells"]) for r in rows)
    if floored:
        failures.append("k or epsilon needed the floor in %d cells" % floored)
    speed = max(float(r["fluid_max_speed"]) for r in rows)
    if speed > 6.0:
        failures.append("gas speed %.4g m/s > 2 x the inlet's 3 m/s" % speed)
    last = rows[-1]
    print("chute: %d steps to t = %s s, solid volume %.6g m^2 (inflow "
          "balance %.2g), max phi_s %.6g, gas speed <= %.4g m/s, y+ %.3g-%.3g,"
          " nu_t/nu <= %.4g" % (len(rows) - 1, last["time"],
                                float(last["solid_volume"]), worst, phi_max,
                                speed, float(last["turbulence_y_plus_min"]),
                                float(last["turbulence_y_plus_max"]),
                                float(last["turbulence_viscosity_ratio"])))
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
