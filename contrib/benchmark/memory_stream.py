#!/usr/bin/python3
"""The machine's memory hierarchy, as a table: the time per element of an
in-place vector sum a += b (two doubles read, one written) against the
working set. A solver step whose work per cell is fixed still costs more
per cell once its vectors and matrices leave the caches; this table says
at which working set that happens here, and by how much (doc/performance.md,
the growth target of the scalable-solver issue).

    /usr/bin/python3 contrib/benchmark/memory_stream.py
"""
import argparse
import time

import numpy as np


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--max-mb", type=float, default=512,
                   help="largest working set (both vectors), in MB")
    p.add_argument("--repeat", type=int, default=5,
                   help="timed repetitions per size (the least is printed)")
    a = p.parse_args()
    print("| working set (MB) | doubles per vector | ns per element | GB/s |")
    print("|---|---|---|---|")
    mb = 0.5
    while mb <= a.max_mb:
        n = int(mb * 1e6 / 16)
        x = np.ones(n)
        y = np.ones(n)
        # Enough sums per timing that the clock's resolution does not matter.
        sums = max(3, int(4e8 / n))
        best = float("inf")
        for _ in range(a.repeat):
            t = time.perf_counter()
            for _ in range(sums):
                x += y
            best = min(best, (time.perf_counter() - t) / sums)
        # Bytes moved: read x and y, write x.
        print("| %g | %d | %.3g | %.3g |" % (mb, n, best / n * 1e9,
                                              24 * n / best / 1e9))
        mb *= 2


if __name__ == "__main__":
    main()
