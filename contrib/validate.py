#!/usr/bin/python3
"""The dry-granular validation suite (ctest label 'validation').

    validate.py CASE [--sable build/sable] [--levels 0,1,2] [--np 1]

CASE is one of: inclined, janssen, collapse, silo, drum. Each case runs its
prm in prm/<case>/ with --set overrides, takes the measured quantity from
statistics.csv, compares it with the law of doc/validation/README.md and
writes doc/validation/<case>.png, doc/validation/<case>.md (the table rows)
and rebuilds doc/validation/README.md from all tables. The exit status is
non-zero when a comparison falls outside its band. Runs go to
runs/validation/<case>/ (never into the source tree).
"""
import argparse
import csv
import math
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

TOP = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(TOP, "doc", "validation")
G = 9.81


def run(sable, prm, out, sets, np_=1, reuse=False):
    """Run one case into directory out and return its statistics columns.

    With reuse, a finished run of the same command in out is read instead
    (out/command holds the command of the run that wrote out).
    """
    os.makedirs(out, exist_ok=True)
    cmd = ([] if np_ == 1 else ["mpirun", "-np", str(np_)]) + [sable, prm]
    for s in sets + ["Output directory=" + out, "Output/Format=none"]:
        cmd += ["--set", s]
    stamp = os.path.join(out, "command")
    same = False
    if reuse and os.path.exists(stamp):
        with open(stamp) as f:
            same = f.read() == repr(cmd)
    if not same:
        if os.path.exists(stamp):
            os.remove(stamp)
        with open(os.path.join(out, "log"), "w") as log:
            rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT,
                                 cwd=os.path.dirname(prm))
        if rc != 0:
            raise RuntimeError("run failed (%d): %s; see %s/log" %
                               (rc, " ".join(cmd), out))
        with open(stamp, "w") as f:
            f.write(repr(cmd))
    with open(os.path.join(out, "statistics.csv")) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


def run_all(args, prm, jobs):
    """Run (key..., out, sets) jobs, args.jobs at a time; results by key."""
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = {tuple(j[:-2]): pool.submit(run, args.sable, prm, j[-2],
                                              j[-1] + args.set, args.np,
                                              args.reuse)
                   for j in jobs}
        return {key: f.result() for key, f in futures.items()}


def gravity(theta_deg):
    t = math.radians(theta_deg)
    return "Material/Gravity direction=%.9f,%.9f" % (math.sin(t), -math.cos(t))


class Report:
    """Rows of (quantity, measured, reference, relative error, band, ok)."""

    def __init__(self, case, title, command):
        self.case, self.title, self.command = case, title, command
        self.rows, self.notes = [], []

    def add(self, what, measured, reference, band, ok=None, absolute=False):
        err = (abs(measured - reference) if absolute else
               abs(measured - reference) / abs(reference))
        if ok is None:
            ok = err <= band
        self.rows.append((what, measured, reference, err, band, absolute, ok))
        return ok

    def write(self):
        lines = ["### %s\n" % self.title, "`%s`\n" % self.command,
                 "![%s](%s.png)\n" % (self.case, self.case),
                 "| quantity | measured | reference | error | band | pass |",
                 "|---|---|---|---|---|---|"]
        for what, m, r, e, b, absolute, ok in self.rows:
            lines.append("| %s | %.4g | %.4g | %s | %s | %s |" % (
                what, m, r, ("%.3g" % e) if absolute else "%.1f%%" % (100 * e),
                ("%.3g" % b) if absolute else "%.0f%%" % (100 * b),
                "yes" if ok else "**no**"))
        lines += [""] + self.notes + [""]
        with open(os.path.join(DOC, self.case + ".md"), "w") as f:
            f.write("\n".join(lines))
        rebuild_readme()
        return all(r[-1] for r in self.rows)


def rebuild_readme():
    order = ["inclined", "janssen", "collapse", "silo", "drum"]
    parts = ["# Validation: dry granular flow\n",
             "Made by `contrib/validate.py` (ctest -L validation); every "
             "table row is a comparison with its band, and a case fails when "
             "a row fails. Sections appear once their case has been run.\n"]
    for c in order:
        p = os.path.join(DOC, c + ".md")
        if os.path.exists(p):
            parts.append(open(p).read())
    with open(os.path.join(DOC, "README.md"), "w") as f:
        f.write("\n".join(parts))


def inclined(args):
    """Threshold angle of an infinite layer: flows above atan(mu_s)."""
    mu = 0.5
    exact = math.degrees(math.atan(mu))
    angles = [25.0, 25.5, 26.0, 26.5, 27.0, 27.5, 28.0]
    prm = os.path.join(TOP, "prm", "inclined_layer", "inclined_layer.prm")
    rep = Report("inclined", "Inclined layer: threshold angle of flow",
                 "contrib/validate.py inclined --levels " + args.levels)
    fig, ax = plt.subplots(figsize=(6, 4))
    ok = True
    for level in args.level_list:
        accel = []
        for th in angles:
            s = run(args.sable, prm,
                    os.path.join(args.runs, "inclined", "l%d_%.1f" % (level, th)),
                    [gravity(th), "Mesh refinement/Initial global refinement=%d" % level,
                     "Time stepping/End time=0.4"] + args.set, args.np, args.reuse)
            t, v = s["time"], s["region_velocity_x"]
            # Mean acceleration over the second half of the run.
            i = next(k for k, x in enumerate(t) if x >= 0.2)
            accel.append((v[-1] - v[i]) / (t[-1] - t[i]))
        flowing = [th for th, a in zip(angles, accel) if a > 0.01]
        stopped = [th for th, a in zip(angles, accel) if a <= 0.01]
        threshold = 0.5 * (max(stopped) + min(flowing)) if flowing and stopped else float("nan")
        ax.plot(angles, accel, "o-", label="level %d" % level)
        ok &= rep.add("threshold angle (deg), level %d" % level, threshold, exact, 1.0,
                      absolute=True)
    th = [a * 0.01 + 24.5 for a in range(400)]
    ax.plot(th, [max(0, G * (math.sin(math.radians(x)) - mu * math.cos(math.radians(x))))
                 for x in th], "k--", label="rigid-plastic g(sin - mu cos)")
    ax.axvline(exact, color="gray", lw=0.8)
    ax.set_xlabel("slope angle (deg)")
    ax.set_ylabel("mean acceleration (m/s$^2$)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(DOC, "inclined.png"), dpi=120)
    rep.notes.append("Coulomb friction mu_s = 0.5 (atan = %.2f deg), a periodic "
                     "layer 0.05 m deep on a rough floor. A run counts as flowing "
                     "when its mean acceleration over 0.2-0.4 s exceeds 0.01 m/s^2; "
                     "the threshold is the midpoint between the steepest layer at "
                     "rest and the gentlest that flows (0.5 deg apart)." % exact)
    return rep.write() and ok


def janssen_pressure(z, W=0.1, mu_w=0.4, K=1.0, rho_b=0.6 * 2500):
    return rho_b * G * W / (2 * mu_w * K) * (1 - math.exp(-2 * mu_w * K * z / W))


def fit_janssen_k(zs, ps, lo=0.2, hi=5.0):
    """The K of the Janssen curve nearest to the points (zs, ps) in the least
    squares of the relative errors (golden-section search on log K)."""
    def cost(logk):
        k = math.exp(logk)
        return sum((p / janssen_pressure(z, K=k) - 1) ** 2 for z, p in zip(zs, ps))
    a, b = math.log(lo), math.log(hi)
    r = (math.sqrt(5) - 1) / 2
    for _ in range(100):
        c, d = b - r * (b - a), a + r * (b - a)
        if cost(c) < cost(d):
            b = d
        else:
            a = c
    k = math.exp(0.5 * (a + b))
    if not lo * 1.01 < k < hi / 1.01:
        raise RuntimeError("fitted Janssen K = %g is at the end of its bracket "
                           "[%g, %g]" % (k, lo, hi))
    return k


def janssen(args):
    """Base pressure against fill height in a slow discharge."""
    prm = os.path.join(TOP, "prm", "janssen_silo", "janssen_silo.prm")
    rep = Report("janssen", "Janssen silo: base pressure against fill height",
                 "contrib/validate.py janssen --levels " + args.levels)
    fills = [0.05, 0.1, 0.2, 0.3]
    fig, ax = plt.subplots(figsize=(6, 4))
    ok = True
    for level in args.level_list:
        h = 0.4 / 32 / 2 ** level
        zs, ps = [], []
        for H in fills:
            s = run(args.sable, prm,
                    os.path.join(args.runs, "janssen", "l%d_%.2f" % (level, H)),
                    ["Initial condition/Box/Upper corner=0.05,%g" % H,
                     "Mesh refinement/Initial global refinement=%d" % level,
                     "Postprocess/Region average/Upper corner=-0.0125,%g" % h,
                     "Time stepping/End time=0.2"] + args.set, args.np,
                    args.reuse)
            # Average over 0.1-0.2 s of the discharge; the fill height from
            # the solid volume in the slot (0.1 m wide, packed).
            idx = [k for k, t in enumerate(s["time"]) if t >= 0.1]
            p = sum(s["region_pressure"][k] for k in idx) / len(idx)
            z = sum(s["solid_volume"][k] for k in idx) / len(idx) / (0.1 * 0.6)
            zs.append(z)
            ps.append(p)
            # The region's centroid is h/2 above the floor.
            ok &= rep.add("p_base at fill %.3f m (Pa), level %d" % (z, level), p,
                          janssen_pressure(z - h / 2), 0.10)
        # K measured from the solution: the stress ratio whose Janssen curve
        # fits the measured base pressures best (least squares).
        K = fit_janssen_k([z - h / 2 for z in zs], ps)
        ok &= rep.add("stress ratio K fitted to p_base(z), level %d" % level,
                      K, 1.0, 0.10)
        ax.plot(zs, ps, "o", label="Sable, level %d (fitted K = %.2f)" % (level, K))
    z = [0.005 * k for k in range(1, 70)]
    ax.plot(z, [janssen_pressure(x) for x in z], "k-", label="Janssen, K = 1")
    ax.plot(z, [0.6 * 2500 * G * x for x in z], "k:", label="hydrostatic")
    ax.set_ylim(0, 3000)
    ax.set_xlabel("fill height z (m)")
    ax.set_ylabel("base pressure (Pa)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(DOC, "janssen.png"), dpi=120)
    rep.notes.append(
        "A slot W = 0.1 m, mu_w = 0.4, drained slowly through a 0.025 m orifice "
        "so that the wall friction is mobilised. The base pressure is the mean "
        "p_s of the bottom cell layer beside the orifice over 0.1-0.2 s of "
        "discharge, compared with Janssen's curve for K = 1 (the model's "
        "normal stress is p_s in every direction: its frictional stress is a "
        "traction on faces, with no deviatoric normal part). K is also "
        "measured from the solution: the K whose Janssen curve fits the four "
        "base pressures of a level best (least squares of the relative "
        "errors). Measured over the outer half of the floor instead (x < "
        "-W/4, at least half an orifice width from its edge; tried in "
        "session 11, not kept), the smallest fill passes at every level "
        "(0.3%, 4.9%, 5.9%, 1.2% at levels 0-3) but the fills of 0.2 and "
        "0.3 m rise 4.7-25.7% above Janssen, more with refinement (fitted "
        "K 0.90, 0.83, 0.77, 0.72): p_s is not uniform across the floor "
        "(lower beside the orifice, higher by the walls), so the agreement "
        "of the larger fills depends on where it is measured.")
    return rep.write() and ok


def collapse(args):
    """Runout and final height of a 2D column collapse."""
    prm = os.path.join(TOP, "prm", "column_collapse", "column_collapse.prm")
    rep = Report("collapse", "Column collapse: runout and final height",
                 "contrib/validate.py collapse --levels %s --jobs %d" %
                 (args.levels, args.jobs))
    Li = 0.05
    ratios = [0.5, 1, 2, 4, 8]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ok = True
    jobs = []
    for level in args.level_list:
        for a in ratios:
            Hi = a * Li
            Lx = Li * (1 + 2.6 * max(1.2 * a, 1.9 * a ** (2 / 3)))
            Ly = 1.25 * Hi
            # Cells of Li / 8 on the coarse mesh, refined at the surface to
            # Li / 2^(4 + level).
            nx, ny = max(2, round(Lx / (Li / 4))), max(2, round(Ly / (Li / 4)))
            jobs.append((level, a,
                         os.path.join(args.runs, "collapse", "l%d_a%g" % (level, a)),
                         ["Geometry/Box/Extents=%g,%g" % (Lx, Ly),
                          "Geometry/Box/Subdivisions=%d,%d" % (nx, ny),
                          "Initial condition/Box/Upper corner=%g,%g" % (Li, Hi),
                          "Mesh refinement/Maximum level=%d" % (2 + level),
                          "Mesh refinement/Initial global refinement=1",
                          # The deposit profile at stations 0.2 mm apart.
                          "Postprocess/Pile shape/Profile stations=%d" %
                          round(Lx / 2e-4),
                          "Time stepping/End time=%g" % (6 * math.sqrt(Hi / G))]))
    # The largest columns on the finest meshes first, so that the pool ends
    # together.
    results = run_all(args, prm, sorted(jobs, key=lambda j: (-j[0] * j[1], -j[1])))
    by_level, by_cells = {}, {}
    d = 1e-3  # the grain diameter
    for level in args.level_list:
        run_out, height, stops, cell_run_out = [], [], [], []
        by_level[level] = run_out
        by_cells[level] = cell_run_out
        for a in ratios:
            Hi = a * Li
            s = results[(level, a)]
            ke = s["kinetic_energy"]
            kmax = max(ke)
            imax = ke.index(kmax)
            # Stopped: the kinetic energy falls below 1% of its peak.
            stop = next((k for k in range(imax, len(ke)) if ke[k] < 0.01 * kmax),
                        len(ke) - 1)
            # The deposit at the end of the run (after it stopped), from its
            # profile A(x), the height of packed material over x: the front
            # where the deposit is one grain diameter deep, the final height
            # its highest point. A front taken from the cells (the last
            # cell more than half full) moves with the cell size, as a
            # thinner tongue of material becomes visible on a finer mesh.
            xs, A = read_profile(os.path.join(args.runs, "collapse",
                                              "l%d_a%g" % (level, a)))
            Lf = max(x for x, h in zip(xs, A) if h >= d)
            Hf = max(A)
            run_out.append((Lf - Li) / Li)
            height.append(Hf / Li)
            cell_run_out.append((s["front_position"][stop] - Li) / Li)
            stops.append(s["time"][stop] / math.sqrt(Hi / G))
        for a, r, hf, ts in zip(ratios, run_out, height, stops):
            if a < 1.8:
                ref = 1.2 * a
            elif a > 2.8:
                ref = 1.9 * a ** (2 / 3)
            else:
                lo, hi = 1.2 * a, 1.9 * a ** (2 / 3)
                ref = 0.5 * (lo + hi)
            ok &= rep.add("runout (Lf-Li)/Li, a = %g, level %d" % (a, level), r, ref,
                          0.15)
            href = a if a <= 1 else a ** 0.4
            ok &= rep.add("H_f / L_i, a = %g, level %d" % (a, level), hf, href, 0.10)
            rep.notes.append("a = %g, level %d: stopped at t = %.2f sqrt(H_i/g)." %
                             (a, level, ts))
        ax1.loglog(ratios, run_out, "o-", label="Sable, level %d" % level)
        ax2.loglog(ratios, height, "o-", label="Sable, level %d" % level)
    a = [0.3 + 0.05 * k for k in range(200)]
    ax1.loglog([x for x in a if x < 3.5], [1.2 * x for x in a if x < 3.5], "k--",
               label="1.2 a")
    ax1.loglog([x for x in a if x > 1.5], [1.9 * x ** (2 / 3) for x in a if x > 1.5],
               "k:", label="1.9 a^(2/3)")
    ax2.loglog([x for x in a if x <= 1], [x for x in a if x <= 1], "k--", label="a")
    ax2.loglog([x for x in a if x >= 1], [x ** 0.4 for x in a if x >= 1], "k:",
               label="a^0.4")
    for ax, yl in ((ax1, "runout (L_f - L_i)/L_i"), (ax2, "H_f / L_i")):
        ax.set_xlabel("aspect ratio a")
        ax.set_ylabel(yl)
        ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(DOC, "collapse.png"), dpi=120)
    rep.notes.append(
        "The front taken from the cells instead (the last cell more than half "
        "full, at the stop), by level %s: %s." % (
            ", ".join(str(level) for level in args.level_list),
            "; ".join("a = %g: %s" % (a, ", ".join("%.3g" % by_cells[level][k]
                                                    for level in args.level_list))
                      for k, a in enumerate(ratios))))
    if len(args.level_list) > 1:
        rep.notes.append("Runout by level %s: %s." % (
            ", ".join(str(level) for level in args.level_list),
            "; ".join("a = %g: %s" % (a, ", ".join("%.3g" % by_level[level][k]
                                                    for level in args.level_list))
                      for k, a in enumerate(ratios))))
    rep.notes.append(
        "mu(I) (mu_s 0.38, mu_2 0.64, I_0 0.279, d 1 mm), L_i = 0.05 m, rough "
        "floor, the left wall a symmetry plane, limited linear transport "
        "(prm/column_collapse). L_f and H_f are read from the deposit profile "
        "A(x) (the height of packed material over x, at stations 0.2 mm apart) "
        "at the end of the run, 6 sqrt(H_i/g): L_f where A is one grain "
        "diameter deep, H_f its highest point. At a = 2, between the branches, "
        "the reference is the midpoint of 1.2 a and 1.9 a^(2/3). The H_f law is "
        "a for a <= 1 and a^0.4 above, as usually quoted (the prefactors depend "
        "on the material). The time step is the prm's (at most 1e-3 s); the "
        "results are not converged in dt at a >= 4 (doc/theory.md, Time-step "
        "dependence of the dry cases).")
    return rep.write() and ok


def read_profile(out):
    """The deposit profile A(x) of a run (pile shape, Profile stations)."""
    with open(os.path.join(out, "height_profile.csv")) as f:
        rows = list(csv.DictReader(f))
    return [float(r["x"]) for r in rows], [float(r["profile"]) for r in rows]


def mean_rate(s, column, lo, hi):
    """The mean outflow rate over the steps whose column value is in [lo, hi]
    (nan over fewer than 10 steps)."""
    idx = [i for i in range(1, len(s["time"])) if lo <= s[column][i] <= hi]
    return (sum(s["outflow_volume"][i] for i in idx) / sum(s["dt"][i] for i in idx)
            if len(idx) >= 10 else float("nan"))


def silo(args):
    """Beverloo: discharge rate against orifice width."""
    prm = os.path.join(TOP, "prm", "silo_discharge", "silo_discharge.prm")
    rep = Report("silo", "Silo discharge: Beverloo scaling",
                 "contrib/validate.py silo --levels %s --jobs %d" %
                 (args.levels, args.jobs))
    # The orifice is made of the coarse floor faces (0.00625 m) whose centres
    # lie within W/2 of the axis, which is a line of vertices: W an even
    # number of them. The silo is 0.2 m wide: D/W >= 3.2.
    widths = [0.025, 0.0375, 0.05, 0.0625]
    d, k = 0.001, 1.5
    window = (0.15, 0.45)

    def sets(level, W, end):
        # The orifice's neighbourhood is refined adaptively (the shear
        # indicator): level L has cells of 0.00625 / 2^(1+L) m where the
        # grains accelerate, so the smallest orifice spans 8, 16, 32 cells.
        return ["Geometry/Silo/Orifice width=%g" % W,
                "Geometry/Silo/Horizontal subdivisions=32",
                "Geometry/Silo/Vertical subdivisions=56",
                "Mesh refinement/Initial global refinement=0",
                "Mesh refinement/Minimum level=0",
                "Mesh refinement/Maximum level=%d" % (1 + level),
                "Mesh refinement/Criteria=shear",
                "Mesh refinement/Refinement threshold=0.01",
                "Mesh refinement/Coarsening threshold=0.001",
                "Mesh refinement/Time steps between refinement=10",
                "Time stepping/End time=%g" % end]

    # The fill test: the largest orifice in a silo 1.2 m tall filled to
    # 1.1 m (3.3 Janssen lengths D / (2 mu_w)), run until it holds 21%.
    # In the 0.3 m silo of the width sweep the fill stays below one Janssen
    # length, the pressure at the orifice grows with the fill, and so did
    # the rate (by 20-24% while that silo emptied). Not at level 2 (several
    # hours on this machine).
    tall = ["Geometry/Silo/Height=1.2",
            "Geometry/Silo/Vertical subdivisions=192",
            "Initial condition/Box/Upper corner=0.1,1.1"]
    fill_levels = [level for level in args.level_list if level < 2]
    jobs = []
    for level in args.level_list:
        for W in widths:
            jobs.append((level, W, os.path.join(args.runs, "silo", "l%d_%g" % (level, W)),
                         sets(level, W, window[1])))
    for level in fill_levels:
        jobs.append((level, "tall", os.path.join(args.runs, "silo", "l%d_tall" % level),
                     sets(level, widths[-1], 3.6) + tall))
    # The tall silos (the longest runs), then the finest meshes first, so
    # that the pool ends together.
    results = run_all(args, prm, sorted(jobs, key=lambda j: (
        j[1] != "tall", -j[0], -(j[1] if j[1] != "tall" else 0))))

    fig, ax = plt.subplots(figsize=(6, 4))
    ok = True
    for level in args.level_list:
        rates = []
        for W in widths:
            rates.append(mean_rate(results[(level, W)], "time", *window))
        if level in fill_levels:
            s = results[(level, "tall")]
            v0 = s["solid_volume"][0]
            q80, q30 = (mean_rate(s, "solid_volume", lo * v0, hi * v0)
                        for lo, hi in ((0.75, 0.85), (0.25, 0.35)))
            ok &= rep.add("rate at 80%% / rate at 30%% fill, W = %g, 1.1 m fill, level %d" %
                          (widths[-1], level), q80 / q30, 1.0, 0.05)
            rep.notes.append("Level %d, 1.1 m fill: Q = %.4g m^2/s at 80%%, %.4g at 30%%." %
                             (level, q80, q30))
        x = [math.log(W - k * d) for W in widths]
        y = [math.log(q) for q in rates]
        n = len(x)
        mx, my = sum(x) / n, sum(y) / n
        slope = sum((a - mx) * (b - my) for a, b in zip(x, y)) / sum((a - mx) ** 2 for a in x)
        # C of Q = C phi_max sqrt(g) (W - k d)^(3/2) (Q a solid volume rate).
        C = [q / (0.6 * math.sqrt(G) * (W - k * d) ** 1.5) for W, q in zip(widths, rates)]
        ok &= rep.add("Beverloo exponent, level %d" % level, slope, 1.5, 0.15,
                      absolute=True)
        rep.notes.append("Level %d: Q = %s m^2/s for W = %s m; C = %s." % (
            level, ", ".join("%.4g" % q for q in rates),
            ", ".join("%g" % W for W in widths), ", ".join("%.3f" % c for c in C)))
        ax.loglog([W - k * d for W in widths], rates, "o-", label="Sable, level %d" % level)
    w = [0.02 + 0.001 * i for i in range(45)]
    ax.loglog(w, [0.6 * math.sqrt(G) * x ** 1.5 for x in w], "k--",
              label="$\\phi_{max} \\sqrt{g} (W - kd)^{3/2}$ (C = 1)")
    ax.set_xlabel("W - k d (m)")
    ax.set_ylabel("discharge rate Q (m$^2$/s, solid volume)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(DOC, "silo.png"), dpi=120)
    rep.notes.append(
        "2D slot in a silo 0.2 m wide filled to 0.3 m, mu(I) rheology, wall "
        "friction 0.3; k = 1.5 and d = 1 mm fixed, the exponent fitted by least "
        "squares in log-log to the mean rate over t = %g-%g s. The mesh is "
        "0.00625 m cells refined adaptively (shear) to level 1 + L around the "
        "orifice. Earlier sweeps (session 8, not rerun here): on uniform meshes "
        "with 2, 4 and 8 cells across the smallest orifice its rate was 4.8, "
        "3.0 and 1.45 times lower than at level 2 here, and the fitted "
        "exponent (2 to 8 cells) 2.8. The rate at 80%% and 30%% of the "
        "initial content is compared in a silo 1.2 m tall filled to 1.1 m "
        "(levels 0 and 1; W = 0.0625 m): in the 0.3 m silo of the sweep, "
        "below one Janssen length D / (2 mu_w) = 0.33 m, the pressure at the "
        "orifice grows with the fill, and in session 8 the rate rose by "
        "20-24%% while that silo emptied." % window)
    return rep.write() and ok


def drum(args):
    """Dynamic angle of repose against the Froude number."""
    prm = os.path.join(TOP, "prm", "rotating_drum", "rotating_drum.prm")
    rep = Report("drum", "Rotating drum: dynamic angle of repose",
                 "contrib/validate.py drum --levels %s --jobs %d" %
                 (args.levels, args.jobs))
    R = 0.1
    froude = [3e-4, 1e-3, 3e-3, 1e-2]
    fig, ax = plt.subplots(figsize=(6, 4))
    ok = True

    def wall_rate(fr):
        return math.sqrt(fr * G / R)

    def last_second(s, column):
        t = s["time"]
        return [s[column][i] for i, x in enumerate(t) if x >= t[-1] - 1.0]

    def mean(x):
        return sum(x) / len(x)

    def angle(s):
        return (mean(last_second(s, "surface_angle")),
                max(last_second(s, "surface_flatness")))

    def turning(s, fr):
        # The bed's rotation rate over the last second, in units of the wall's.
        return mean(last_second(s, "bed_rotation_rate")) / wall_rate(fr)

    def mesh(level):
        # Levels 0 and 1 are uniform (1280 and 5120 cells). From level 2 on
        # the mesh is adaptive: level-0 cells in the bed, refined to 4 +
        # level where the grains' strain rate is high (the flowing layer,
        # not the bed's rigid rotation) and at the free surface (uniform level
        # 2, 20480 cells, costs about five hours of one core for the
        # sweep). The thresholds: the finest cells wherever the shear rate
        # exceeds about 0.9/s (doc/theory.md, Level 2, adaptive: coarser
        # thresholds left the angle up to 1.5 deg above uniform level 2).
        if level < 2:
            return ["Mesh refinement/Initial global refinement=%d" % (4 + level)]
        return ["Mesh refinement/Initial global refinement=4",
                "Mesh refinement/Minimum level=4",
                "Mesh refinement/Maximum level=%d" % (4 + level),
                "Mesh refinement/Initial adaptive refinement=%d" % level,
                "Mesh refinement/Criteria=strain rate, free surface",
                "Mesh refinement/Refinement threshold=0.0016",
                "Mesh refinement/Coarsening threshold=0.0005",
                "Mesh refinement/Time steps between refinement=10"]

    jobs = []
    for level in args.level_list:
        for fr in froude:
            omega = wall_rate(fr)
            # Long enough for the bed to turn past the angle of repose and
            # settle: 1.5 rad of rotation, at least 3 s.
            end = max(3.0, 1.5 / omega)
            jobs.append((level, fr,
                         os.path.join(args.runs, "drum", "l%d_%g" % (level, fr)),
                         ["Boundary conditions/Angular velocity=%.6g" % omega] +
                         mesh(level) + ["Time stepping/End time=%g" % end]))
        # Doubling g at fixed Fr: Omega grows by sqrt 2.
        omega = math.sqrt(1e-3 * 2 * G / R)
        jobs.append((level, "2g", os.path.join(args.runs, "drum", "l%d_2g" % level),
                     ["Boundary conditions/Angular velocity=%.6g" % omega,
                      "Material/Gravity magnitude=%g" % (2 * G)] + mesh(level) +
                     ["Time stepping/End time=3"]))
    # An adaptive level is checked against the uniform mesh of its finest
    # cells at Fr = 1e-3 (one run: 20480 cells at level 2).
    for level in args.level_list:
        if level >= 2:
            omega = wall_rate(1e-3)
            jobs.append((level, "uniform",
                         os.path.join(args.runs, "drum", "l%d_uniform" % level),
                         ["Boundary conditions/Angular velocity=%.6g" % omega,
                          "Mesh refinement/Initial global refinement=%d" % (4 + level),
                          "Time stepping/End time=%g" % (1.5 / omega)]))
    # The slowest rotation on the finest mesh (the longest run) first.
    results = run_all(args, prm, sorted(jobs, key=lambda j: (
        -j[0], j[1] if j[1] not in ("2g", "uniform") else 1.0)))
    for level in args.level_list:
        angles = []
        for fr in froude:
            s = results[(level, fr)]
            a, flat = angle(s)
            angles.append(a)
            ok &= rep.add("surface flatness (rms / radius), Fr = %g, level %d" %
                          (fr, level), flat, 0.0, 0.05, absolute=True)
        rising = all(b >= a - 0.2 for a, b in zip(angles, angles[1:])) and \
            angles[-1] > angles[0]
        ok &= rep.add("angle rises with Fr (last minus first, deg), level %d" % level,
                      angles[-1] - angles[0], 0.0, 0.0, ok=rising, absolute=True)
        ax.semilogx(froude, angles, "o-", label="Sable, level %d%s" % (
            level, " (adaptive)" if level >= 2 else ""))
        rep.notes.append("Level %d: angle %s deg at Fr = %s; the bed turns at %s "
                         "Omega; %s cells over the last second." % (
            level, ", ".join("%.2f" % a for a in angles),
            ", ".join("%g" % fr for fr in froude),
            ", ".join("%.2f" % turning(results[(level, fr)], fr)
                      for fr in froude),
            ", ".join("%.0f" % mean(last_second(results[(level, fr)], "n_cells"))
                      for fr in froude)))
        a2, _ = angle(results[(level, "2g")])
        ok &= rep.add("angle with 2g at Fr = 1e-3 (deg), level %d" % level, a2,
                      angles[1], 1.0, absolute=True)
        if level >= 2:
            s = results[(level, "uniform")]
            au, _ = angle(s)
            ax.semilogx([1e-3], [au], "ks", label="Sable, level %d uniform" % level)
            ok &= rep.add("angle at Fr = 1e-3, adaptive against uniform level %d "
                          "(%.0f cells) (deg)" % (level, mean(s["n_cells"])),
                          angles[1], au, 1.0, absolute=True)
    ax.axhline(math.degrees(math.atan(0.38)), color="gray", lw=0.8,
               label="atan(mu_s)")
    ax.set_xlabel("Froude number")
    ax.set_ylabel("dynamic angle of repose (deg)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(DOC, "drum.png"), dpi=120)
    rep.notes.append("Half-filled drum R = 0.1 m, rough rotating wall, mu(I) "
                     "(mu_s 0.38) in the strain-rate stress form (the face form "
                     "resists the bed's rotation: doc/theory.md, The drum's "
                     "wall). The bed's rotation rate is the column "
                     "bed_rotation_rate over the last second. The angle is the "
                     "mean of the fitted surface line over the last second; "
                     "flatness is the rms distance of the surface cells from it "
                     "over the window radius. Levels 0 and 1 are uniform; level "
                     "2 is adaptive (level-0 cells in the bed, refined to "
                     "level 6 where the grains' strain rate exceeds about 0.9/s "
                     "and at the free surface, every 10 steps; criteria strain "
                     "rate and free surface, thresholds 0.0016 and 0.0005) "
                     "and is checked against a uniform level-2 run at Fr "
                     "= 1e-3 (doc/theory.md, Level 2, adaptive). The time step is "
                     "the prm's (at "
                     "most 2e-3 s); at the smallest Fr and dt = 5e-4 s the "
                     "surface avalanches (22.1-26.3 deg in 0.5 s windows at "
                     "level 0: doc/theory.md, The drum's wall).")
    return rep.write() and ok


CASES = {"inclined": inclined, "janssen": janssen, "collapse": collapse,
         "silo": silo, "drum": drum}


def main():
    global DOC
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("case", choices=sorted(CASES))
    p.add_argument("--sable", default=os.path.join(TOP, "build", "sable"))
    p.add_argument("--levels", default="0,1,2",
                   help="extra refinement levels to run (comma-separated)")
    p.add_argument("--np", type=int, default=1, help="MPI ranks per run")
    p.add_argument("--jobs", type=int, default=1,
                   help="runs at a time (each with --np ranks)")
    p.add_argument("--reuse", action="store_true",
                   help="read the finished runs of the same commands in --runs "
                        "instead of running them again")
    p.add_argument("--runs", default=os.path.join(TOP, "runs", "validation"))
    p.add_argument("--set", action="append", default=[],
                   metavar="ENTRY=VALUE",
                   help="a prm override for every run (as sable --set), "
                        "e.g. 'Friction/Stress form=strain rate'; repeatable")
    p.add_argument("--doc", default=os.path.join(TOP, "doc", "validation"),
                   help="where the tables and plots go (a trial with --set "
                        "belongs elsewhere than doc/validation)")
    args = p.parse_args()
    DOC = os.path.abspath(args.doc)
    args.level_list = [int(x) for x in args.levels.split(",")]
    args.sable = os.path.abspath(args.sable)
    os.makedirs(DOC, exist_ok=True)
    ok = CASES[args.case](args)
    print("validation %s: %s (see %s)" %
          (args.case, "pass" if ok else "FAIL",
           os.path.join(DOC, "README.md")))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
