#!/usr/bin/env python3
"""Speed-up from 1 to 2 ranks of one solid-pressure step, measured fairly on
a machine whose speed drifts: runs sable-benchmark alternately on 1 and on 2
ranks (--pairs times), takes the least time of every column over all runs of
a rank count, and prints the speed-up of transport + QP assembly + AS warm (a
step of a running simulation, without friction) and of the Poisson solve
alone.

    contrib/benchmark/speedup.py --benchmark build/sable-benchmark --max 512
"""
import argparse
import os
import subprocess
import sys


def columns(text):
    """cells -> (transport, QP assembly, assemble, AMG setup, CG, Poisson
    total, AS warm) from a sable-benchmark table, by the names in its header
    row. A table of a build before the column "QP assembly" gives it as 0
    (such a build did not time the QP's assembly: its steps are shorter)."""
    out = {}
    names = None
    for line in text.splitlines():
        f = [x.strip() for x in line.strip().strip("|").split("|")]
        if f and f[0] == "cells":
            names = f
            continue
        if names is None or len(f) != len(names) or not f[0].isdigit():
            continue
        cell = dict(zip(names, f))
        poisson = next(v for k, v in cell.items() if k.startswith("Poisson:"))
        parts, total = poisson.split("=")
        out[int(f[0])] = tuple([float(cell["transport"]),
                                float(cell.get("QP assembly", 0.))] +
                               [float(x) for x in parts.split("+")] +
                               [float(total.split("(")[0]),
                                float(cell["AS warm (outer)"].split("(")[0])])
    return out


def rows(text):
    """cells -> (transport + QP assembly, Poisson total, AS warm) from a
    benchmark table."""
    return {k: (v[0] + v[1], v[5], v[6]) for k, v in columns(text).items()}


def main():
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--benchmark", default="build/sable-benchmark")
    p.add_argument("--pairs", type=int, default=3)
    p.add_argument("--max", type=int, default=512)
    p.add_argument("--dim", type=int, default=2)
    p.add_argument("--geometry", default="box")
    p.add_argument("--grain-weight", type=int, default=2)
    a = p.parse_args()
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    args = [a.benchmark, "--max", str(a.max), "--dim", str(a.dim),
            "--geometry", a.geometry, "--grain-weight", str(a.grain_weight),
            "--ipopt-max", "0", "--cold-max", "0"]
    best = {1: {}, 2: {}}
    for _ in range(a.pairs):
        for n in (1, 2):
            cmd = (["mpirun", "-np", "2"] if n == 2 else []) + args
            r = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit("sable-benchmark failed:\n" + r.stderr)
            for cells, t in rows(r.stdout).items():
                old = best[n].get(cells, t)
                best[n][cells] = tuple(min(x, y) for x, y in zip(old, t))
    print("# %dD %s, grain cell weight %d: least of %d alternating runs per "
          "rank count (each itself the least of 3)" %
          (a.dim, a.geometry, a.grain_weight, a.pairs))
    print("| cells | step 1 rank | step 2 ranks | speed-up | efficiency "
          "| Poisson 1 rank | Poisson 2 ranks | Poisson speed-up |")
    print("|---|---|---|---|---|---|---|---|")
    for cells in sorted(best[1]):
        t1, p1, w1 = best[1][cells]
        t2, p2, w2 = best[2][cells]
        s = (t1 + w1) / (t2 + w2)
        print("| %d | %.3g | %.3g | %.2f | %.0f%% | %.3g | %.3g | %.2f |" %
              (cells, t1 + w1, t2 + w2, s, 50 * s, p1, p2, p1 / p2))


if __name__ == "__main__":
    main()
