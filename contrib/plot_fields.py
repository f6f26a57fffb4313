#!/usr/bin/python3
"""Turn Sable's VTU output into PNG snapshots of phi_s and p_s (2D runs).

Usage: plot_fields.py OUTPUT_DIR [--times t1,t2,...] [--out PREFIX]
                      [--fields phi_s,p_s]

--fields names the panels: any scalar of the output (phi_s, p_s, p_f, k,
epsilon, nu_t, ...) or |name| for the magnitude of a vector (|v_f|, |v_s|).
Each cell shows the mean over its vertices.

Reads solution.pvd, the .pvtu records and their .vtu pieces as deal.II writes
them (zlib-compressed base64 binary), and draws each cell as a polygon
coloured by its value. Without --times it draws the last output.
"""
import argparse
import base64
import os
import struct
import sys
import xml.etree.ElementTree as ET
import zlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402


def decode(text, dtype):
    """Decode a zlib-compressed, base64 VTK DataArray (UInt32 header)."""
    raw = text.strip().encode()
    head = base64.b64decode(raw[:24])
    nblocks = struct.unpack("<I", head[:4])[0]
    header_len = 4 * (3 + nblocks)
    b64_header_len = ((header_len + 2) // 3) * 4
    header = base64.b64decode(raw[:b64_header_len])
    sizes = struct.unpack("<%dI" % (3 + nblocks), header[:header_len])
    data = base64.b64decode(raw[b64_header_len:])
    out, pos = b"", 0
    for size in sizes[3:]:
        out += zlib.decompress(data[pos:pos + size])
        pos += size
    fmt = {"Float32": "f", "Float64": "d", "Int32": "i", "UInt8": "B", "Int64": "q"}[dtype]
    n = len(out) // struct.calcsize(fmt)
    return struct.unpack("<%d%s" % (n, fmt), out)


def read_vtu(path):
    """Cells as lists of (x, y) and the cell data arrays of one piece."""
    root = ET.parse(path).getroot()
    piece = root.find(".//Piece")
    pts = piece.find("Points/DataArray")
    xyz = decode(pts.text, pts.get("type"))
    cells_el = piece.find("Cells")
    arrays = {a.get("Name"): a for a in cells_el.findall("DataArray")}
    conn = decode(arrays["connectivity"].text, arrays["connectivity"].get("type"))
    offs = decode(arrays["offsets"].text, arrays["offsets"].get("type"))
    polys, start = [], 0
    for end in offs:
        ids = conn[start:end]
        # VTK quads are already a loop (counter-clockwise).
        polys.append([(xyz[3 * i], xyz[3 * i + 1]) for i in ids])
        start = end
    values = {}
    pd = piece.find("PointData")
    if pd is not None:
        for a in pd.findall("DataArray"):
            data = decode(a.text, a.get("type"))
            n = int(a.get("NumberOfComponents", "1"))
            # Data are written per vertex of each patch (cell data repeated):
            # the mean over the cell's vertices, of the magnitude for vectors.
            mean, start = [], 0
            for end in offs:
                ids = conn[start:end]
                if n == 1:
                    mean.append(sum(data[i] for i in ids) / len(ids))
                else:
                    mean.append(sum(sum(data[n * i + c] ** 2
                                        for c in range(n)) ** 0.5
                                    for i in ids) / len(ids))
                start = end
            values[a.get("Name") if n == 1 else "|%s|" % a.get("Name")] = mean
    return polys, values


def read_output(directory, pvtu):
    polys, values = [], {}
    root = ET.parse(os.path.join(directory, pvtu)).getroot()
    for piece in root.findall(".//Piece"):
        p, v = read_vtu(os.path.join(directory, piece.get("Source")))
        polys += p
        for k, a in v.items():
            values.setdefault(k, []).extend(a)
    return polys, values


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("directory")
    ap.add_argument("--times", default="")
    ap.add_argument("--out", default="")
    ap.add_argument("--fields", default="phi_s,p_s")
    args = ap.parse_args()
    fields = args.fields.split(",")
    pvd = os.path.join(args.directory, "solution.pvd")
    if not os.path.exists(pvd):
        sys.exit("plot_fields: no solution.pvd in %s (was the run's Output/Format vtu?)" % args.directory)
    records = [(float(d.get("timestep")), d.get("file"))
               for d in ET.parse(pvd).getroot().iter("DataSet")]
    if args.times:
        wanted = [float(t) for t in args.times.split(",")]
        chosen = [min(records, key=lambda r: abs(r[0] - t)) for t in wanted]
    else:
        chosen = [records[-1]]
    prefix = args.out or os.path.join(args.directory, "snapshot")
    for time, pvtu in chosen:
        polys, values = read_output(args.directory, pvtu)
        fig, axes = plt.subplots(1, len(fields),
                                 figsize=(5 * len(fields), 4.5), squeeze=False)
        for ax, name, cmap in zip(axes[0], fields,
                                  ("viridis", "magma", "cividis", "plasma")):
            if name not in values:
                sys.exit("plot_fields: no field %s in %s (there are %s)"
                         % (name, pvtu, ", ".join(sorted(values))))
            pc = PolyCollection(polys, array=values[name], cmap=cmap, edgecolors="none")
            ax.add_collection(pc)
            ax.autoscale_view()
            ax.set_aspect("equal")
            ax.set_title("%s at t = %.3g s" % (name, time))
            fig.colorbar(pc, ax=ax, shrink=0.8)
        name = "%s-%06.3f.png" % (prefix, time)
        fig.tight_layout()
        fig.savefig(name, dpi=110)
        plt.close(fig)
        print(name)


if __name__ == "__main__":
    main()
