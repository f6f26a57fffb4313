#!/usr/bin/python3
"""Write a structured 2D quadrilateral mesh of a hopper in Gmsh MSH 2.2 (ASCII).

The hopper is a vertical bin of width W and height H on top of a converging
section whose straight walls make the angle ALPHA with the vertical and end in
a bottom orifice of width w:

        y = h_c + H  +-----[ chute ]----+   top        (physical 3; the
                     |                  |   chute 4 with --chute-width)
                     |       bin        |   bin sides  (physical 0)
                     |                  |
        y = h_c      +------------------+
                      \\                /    hopper walls (physical 0)
                       \\              /
        y = 0           +----------+        orifice    (physical 2)
                      x = -w/2   x = w/2

with h_c = (W - w) / (2 tan ALPHA) and the axis at x = 0. The quads carry the
physical surface tag 1. Every quad is numbered counter-clockwise, as Gmsh and
deal.II's GridIn::read_msh expect. Each element has two tags: the physical
tag, which deal.II turns into the boundary (or material) id, and the
elementary tag, which names the geometric piece it lies on.

The mesh has NX cells across, NY_BIN rows in the bin and NY_CONE rows in the
converging section. By default the rows of the converging section are spaced
geometrically, so that the cells keep about the same shape from the top of
the cone down to the narrow orifice; --uniform-cone spaces them evenly.

Usage:
  make_hopper_msh.py [--bin-width W] [--bin-height H] [--orifice-width w]
                     [--angle DEG] [--nx N] [--ny-bin N] [--ny-cone N]
                     [--uniform-cone] [--chute-width C] [-o FILE]

With --chute-width C the top edges whose midpoints lie within C/2 of the
axis get the physical tag 4 ("chute"): a charging opening in the roof.
"""
import argparse
import math
import sys

# Physical tags (deal.II boundary ids / material id).
WALL, ORIFICE, TOP, GRAINS, CHUTE = 0, 2, 3, 1, 4
# Elementary tags: the geometric piece each element lies on.
ENTITY = {"orifice": 1, "right cone": 2, "right bin": 3, "top": 4,
          "left bin": 5, "left cone": 6, "chute": 7, "surface": 1}


def row_heights(width, bin_height, orifice, angle, ny_bin, ny_cone, uniform):
    """Heights y_0 = 0 < y_1 < ... of the node rows and the half-width there."""
    slope = math.tan(angle)             # horizontal run per unit of height
    cone_height = (width - orifice) / (2 * slope)
    ys = []
    for j in range(ny_cone + 1):
        if uniform:
            ys.append(cone_height * j / ny_cone)
        else:
            # Half-widths in geometric progression from w/2 to W/2.
            half = 0.5 * orifice * (width / orifice) ** (j / ny_cone)
            ys.append((half - 0.5 * orifice) / slope)
    ys[-1] = cone_height                # exact, whatever the rounding
    for j in range(1, ny_bin + 1):
        ys.append(cone_height + bin_height * j / ny_bin)

    halves = [min(0.5 * orifice + y * slope, 0.5 * width) for y in ys]
    return ys, halves


def build(args):
    """Nodes (x, y), quads (4 node numbers) and boundary lines (2 nodes + tags)."""
    angle = math.radians(args.angle)
    ys, halves = row_heights(args.bin_width, args.bin_height,
                             args.orifice_width, angle, args.ny_bin,
                             args.ny_cone, args.uniform_cone)
    nx, ny = args.nx, len(ys) - 1

    def node(i, j):                     # Gmsh numbers nodes from 1
        return 1 + i + j * (nx + 1)

    nodes = [(halves[j] * (2 * i - nx) / nx, ys[j])
             for j in range(ny + 1) for i in range(nx + 1)]

    # Counter-clockwise: lower left, lower right, upper right, upper left.
    quads = [(node(i, j), node(i + 1, j), node(i + 1, j + 1), node(i, j + 1))
             for j in range(ny) for i in range(nx)]

    # Boundary lines, each oriented counter-clockwise around the domain.
    lines = []
    for i in range(nx):
        lines.append((node(i, 0), node(i + 1, 0), ORIFICE, ENTITY["orifice"]))
    for j in range(ny):
        piece = "right cone" if j < args.ny_cone else "right bin"
        lines.append((node(nx, j), node(nx, j + 1), WALL, ENTITY[piece]))
    for i in range(nx, 0, -1):
        middle = 0.5 * (nodes[node(i, ny) - 1][0] + nodes[node(i - 1, ny) - 1][0])
        if abs(middle) < 0.5 * args.chute_width:
            lines.append((node(i, ny), node(i - 1, ny), CHUTE, ENTITY["chute"]))
        else:
            lines.append((node(i, ny), node(i - 1, ny), TOP, ENTITY["top"]))
    for j in range(ny, 0, -1):
        piece = "left cone" if j <= args.ny_cone else "left bin"
        lines.append((node(0, j), node(0, j - 1), WALL, ENTITY[piece]))
    return nodes, quads, lines


def signed_area(nodes, quad):
    """Shoelace area of a quad: positive when it is counter-clockwise."""
    pts = [nodes[n - 1] for n in quad]
    return 0.5 * sum(pts[k][0] * pts[(k + 1) % 4][1] -
                     pts[(k + 1) % 4][0] * pts[k][1] for k in range(4))


def write_msh(out, nodes, quads, lines):
    """MSH 2.2 ASCII: element line = number, type, 2 tags, node numbers."""
    chute = any(line[2] == CHUTE for line in lines)
    out.write("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n")
    out.write("$PhysicalNames\n%d\n" % (5 if chute else 4))
    out.write('1 %d "walls"\n1 %d "orifice"\n1 %d "top"\n2 %d "grains"\n'
              % (WALL, ORIFICE, TOP, GRAINS))
    if chute:
        out.write('1 %d "chute"\n' % CHUTE)
    out.write("$EndPhysicalNames\n")
    out.write("$Nodes\n%d\n" % len(nodes))
    for k, (x, y) in enumerate(nodes, start=1):
        out.write("%d %.15g %.15g 0\n" % (k, x, y))
    out.write("$EndNodes\n")
    out.write("$Elements\n%d\n" % (len(lines) + len(quads)))
    number = 0
    for a, b, physical, entity in lines:          # type 1: 2-node line
        number += 1
        out.write("%d 1 2 %d %d %d %d\n" % (number, physical, entity, a, b))
    for q in quads:                               # type 3: 4-node quad
        number += 1
        out.write("%d 3 2 %d %d %d %d %d %d\n"
                  % ((number, GRAINS, ENTITY["surface"]) + q))
    out.write("$EndElements\n")


def main():
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--bin-width", type=float, default=0.3,
                    help="width W of the bin, in m")
    ap.add_argument("--bin-height", type=float, default=0.3,
                    help="height H of the vertical bin, in m")
    ap.add_argument("--orifice-width", type=float, default=0.05,
                    help="width w of the bottom orifice, in m")
    ap.add_argument("--angle", type=float, default=30.0,
                    help="angle of the hopper walls from the vertical, in degrees")
    ap.add_argument("--nx", type=int, default=12, help="cells across")
    ap.add_argument("--ny-bin", type=int, default=12,
                    help="cell rows in the bin")
    ap.add_argument("--ny-cone", type=int, default=14,
                    help="cell rows in the converging section")
    ap.add_argument("--uniform-cone", action="store_true",
                    help="space the rows of the converging section evenly "
                         "instead of geometrically")
    ap.add_argument("--chute-width", type=float, default=0.0,
                    help="width of a charging chute in the middle of the top "
                         "(physical tag 4), in m; 0 for none")
    ap.add_argument("-o", "--output", default="hopper.msh",
                    help="the .msh file to write ('-' for standard output)")
    args = ap.parse_args()

    if not 0 < args.orifice_width < args.bin_width:
        ap.error("need 0 < orifice width < bin width")
    if args.bin_height <= 0:
        ap.error("need a positive bin height")
    if not 0 < args.angle < 90:
        ap.error("need 0 < angle < 90 degrees")
    if not 0 <= args.chute_width < args.bin_width:
        ap.error("need 0 <= chute width < bin width")
    if min(args.nx, args.ny_bin, args.ny_cone) < 1:
        ap.error("need at least one cell in each direction")

    nodes, quads, lines = build(args)
    assert all(signed_area(nodes, q) > 0 for q in quads), "a quad is clockwise"

    if args.output == "-":
        write_msh(sys.stdout, nodes, quads, lines)
    else:
        with open(args.output, "w") as out:
            write_msh(out, nodes, quads, lines)
    top = max(y for _, y in nodes)
    print("%s: %d nodes, %d quads, %d boundary lines; x in [%g, %g], "
          "y in [0, %.6g] (converging section up to y = %.6g)"
          % (args.output, len(nodes), len(quads), len(lines),
             -args.bin_width / 2, args.bin_width / 2, top, top - args.bin_height),
          file=sys.stderr)


if __name__ == "__main__":
    main()
