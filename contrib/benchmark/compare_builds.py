#!/usr/bin/env python3
"""Compare two (or more) builds of sable-benchmark on one mesh size, fairly on
a machine whose speed drifts: runs every build on 1 and on 2 ranks in turn,
--rounds times (the order of the builds reversed every other round), and
prints the least time of every column per build and rank count, with the
1 -> 2 rank speed-up of a step: the least transport, QP assembly and AS warm
times summed (possibly from different runs, as in speedup.py; a build older
than the column "QP assembly" did not time it, counts it as 0 and so is not
comparable), and the median and
range of the speed-ups of the rounds (each a 1-rank and a 2-rank run seconds
apart, in one phase of the machine). With --ceiling, every
round also runs the first build named as two independent serial copies side
by side (sable-benchmark --independent 1), and the least step of those copies
against the least one-rank step tells how much of one process's speed this
machine gives each of two at the time: the ceiling of a 2-rank speed-up.

    contrib/benchmark/compare_builds.py --cells 262144 \\
        old=/tmp/base/build/sable-benchmark new=build/sable-benchmark
"""
import argparse
import math
import os
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from speedup import columns  # noqa: E402  (the table's one parser)

COLUMNS = ["transport", "QP assembly", "assemble", "AMG setup", "CG",
           "AS warm"]


def parse(text, cells):
    """The COLUMNS of the row for @p cells of a sable-benchmark table."""
    row = columns(text).get(cells)
    return None if row is None else list(row[:5]) + [row[6]]


def step(v):
    """A step of a running simulation (without friction) from the COLUMNS:
    transport + QP assembly + AS warm."""
    return v[0] + v[1] + v[5]


def spread(numerators, denominators):
    """Median, least and largest of the ratios of two lists of run times,
    taken pairwise (the runs of one round)."""
    r = sorted(x / y for x, y in zip(numerators, denominators))
    return statistics.median(r), r[0], r[-1]


def main():
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--cells", type=int, default=262144,
                   help="the row to compare (a 2D box of side sqrt(cells))")
    p.add_argument("--ceiling", action="store_true",
                   help="also time two independent serial copies each round")
    p.add_argument("builds", nargs="+", help="label=path/to/sable-benchmark")
    a = p.parse_args()
    if any("=" not in b for b in a.builds):
        sys.exit("builds are given as label=path/to/sable-benchmark")
    builds = [b.split("=", 1) for b in a.builds]
    side = int(round(math.sqrt(a.cells)))
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    best = {}
    # The step of every run, in order: a 1-rank and a 2-rank run of a round
    # are seconds apart, so their ratio sees one phase of the machine.
    steps = {}
    # Rank count 0 stands for the first build's two independent copies.
    for k in range(a.rounds):
        order = builds if k % 2 == 0 else builds[::-1]
        jobs = []
        for label, binary in order:
            jobs += [(label, binary, n) for n in (1, 2)]
            # (Right after the same build's 1-rank run, in the same phase.)
            if a.ceiling and label == builds[0][0]:
                jobs.append((label, binary, 0))
        for label, binary, n in jobs:
            cmd = ((["mpirun", "-np", "2"] if n != 1 else []) +
                   [binary, "--max", str(side), "--ipopt-max", "0",
                    "--cold-max", "0"] +
                   (["--independent", "1"] if n == 0 else []))
            r = subprocess.run(cmd, env=env, capture_output=True, text=True)
            row = parse(r.stdout, a.cells)
            if r.returncode != 0:
                sys.exit("%s failed:\n%s" % (" ".join(cmd), r.stderr))
            if row is None:
                sys.exit("%s printed no row of %d cells (the box has "
                         "4096 * 4^k cells)" % (" ".join(cmd), a.cells))
            old = best.get((label, n), row)
            best[(label, n)] = [min(x, y) for x, y in zip(old, row)]
            steps.setdefault((label, n), []).append(step(row))
    print("# %d cells: least of %d alternating rounds per build and rank count"
          % (a.cells, a.rounds))
    print("| build | ranks | " + " | ".join(COLUMNS) + " | step |")
    print("|---" * (len(COLUMNS) + 3) + "|")
    for label, _ in builds:
        for n in (1, 2):
            v = best[(label, n)]
            print("| %s | %d | " % (label, n) +
                  " | ".join("%.3g" % x for x in v) +
                  " | %.3g |" % step(v))
    for label, _ in builds:
        one, two = best[(label, 1)], best[(label, 2)]
        s = step(one) / step(two)
        median, least, largest = spread(steps[(label, 1)], steps[(label, 2)])
        print("%s: speed-up %.2f, efficiency %.0f%%; per round: median %.2f "
              "(%.0f%%), %.2f to %.2f" % (label, s, 50 * s, median,
                                          50 * median, least, largest))
    if a.ceiling:
        label = builds[0][0]
        one, copies = best[(label, 1)], best[(label, 0)]
        print("%s as two independent serial copies: step %.3g, %.2f of the "
              "speed of one alone (a 2-rank speed-up of at most %.2f); per "
              "round: median %.2f, %.2f to %.2f"
              % (label, step(copies),
                 (step(one)) / (step(copies)),
                 2 * (step(one)) / (step(copies)),
                 *spread(steps[(label, 1)], steps[(label, 0)])))


if __name__ == "__main__":
    main()
