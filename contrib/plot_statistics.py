#!/usr/bin/python3
"""Plot time series from Sable's statistics.csv.

Usage: plot_statistics.py STATISTICS_CSV [COLUMN ...] [--out FILE.png]

Without columns it draws solid_volume, max_solid_fraction, max_solid_pressure,
max_solid_speed, dt and qp_kkt_residual against time, one panel each (the
residual and dt on a log scale). Several files may be given before the
columns to compare runs; each gets its own line, labelled by its folder.
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

DEFAULT = ["solid_volume", "max_solid_fraction", "max_solid_pressure",
           "max_solid_speed", "dt", "qp_kkt_residual"]
LOG = {"dt", "qp_kkt_residual", "qp_transport_mismatch", "solid_volume_error"}


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit("plot_statistics: %s has no rows" % path)
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


def main():
    args = sys.argv[1:]
    out = None
    if "--out" in args:
        i = args.index("--out")
        out = args[i + 1]
        del args[i:i + 2]
    files = [a for a in args if a.endswith(".csv")]
    columns = [a for a in args if not a.endswith(".csv")] or DEFAULT
    if not files:
        sys.exit(__doc__)
    data = [(os.path.basename(os.path.dirname(os.path.abspath(f))), read(f))
            for f in files]
    for name, d in data:
        missing = [c for c in columns if c not in d]
        if missing:
            sys.exit("plot_statistics: %s has no column(s) %s; it has: %s"
                     % (name, ", ".join(missing), ", ".join(d)))
    n = len(columns)
    fig, axes = plt.subplots((n + 1) // 2, 2 if n > 1 else 1,
                             figsize=(10, 2.6 * ((n + 1) // 2)), squeeze=False)
    for ax, col in zip(axes.flat, columns):
        for name, d in data:
            ax.plot(d["time"], d[col], label=name)
        if col in LOG:
            ax.set_yscale("log")
        ax.set_xlabel("time (s)")
        ax.set_title(col)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    if len(data) > 1:
        axes.flat[0].legend()
    fig.tight_layout()
    out = out or os.path.join(os.path.dirname(os.path.abspath(files[0])),
                              "statistics.png")
    fig.savefig(out, dpi=100)
    print(out)


if __name__ == "__main__":
    main()
