#!/usr/bin/env python3
"""Write every mesh of a class-folder data set as a point file of its surface.

    scripts/mesh_to_points.py SRC DST [--points 2048] [--seed 1] [--copies 1]

SRC/<Class>/<name>.obj|.off  ->  DST/<Class>/<name>.xyz: `--points` area-weighted uniform samples
of the mesh's triangles (polygons fan-triangulated), one "x y z" line each. For experiments with
point-file collections (README, "Training from point files"); pure Python, no numpy.

--copies K > 1 writes K jittered copies <name>_<k>.xyz instead, each its own sampling, turned by
a random rotation, stretched by 0.9-1.1 along each axis and moved by Gaussian noise of 0.5% of
its bounding box's diagonal: many samples from a small collection, for training-scale
measurements (README, "Training past one machine's kernel matrix"). The copies of one mesh are
not independent objects: cross-validation over them is optimistic.
"""
import argparse
import bisect
import math
import pathlib
import random
import sys


def read_obj(path):
    vertices, faces = [], []
    for line in path.read_text(errors="replace").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            vertices.append(tuple(float(x) for x in parts[1:4]))
        elif parts[0] == "f":
            corners = []
            for token in parts[1:]:
                index = int(token.split("/")[0])
                corners.append(index - 1 if index > 0 else len(vertices) + index)
            faces.append(corners)
    return vertices, faces


def read_off(path):
    tokens = [line.split("#")[0].split() for line in path.read_text(errors="replace").splitlines()]
    tokens = [t for t in tokens if t]
    header = tokens[0]
    if header[0].endswith("OFF") and len(header) > 1:
        counts, rest = header[1:], tokens[1:]
    else:
        counts, rest = tokens[1], tokens[2:]
    nv, nf = int(counts[0]), int(counts[1])
    vertices = [tuple(float(x) for x in rest[i][:3]) for i in range(nv)]
    faces = [[int(x) for x in rest[nv + i][1:1 + int(rest[nv + i][0])]] for i in range(nf)]
    return vertices, faces


def triangles(vertices, faces):
    for face in faces:
        for k in range(1, len(face) - 1):
            yield vertices[face[0]], vertices[face[k]], vertices[face[k + 1]]


def area(a, b, c):
    u = [b[i] - a[i] for i in range(3)]
    v = [c[i] - a[i] for i in range(3)]
    x = u[1] * v[2] - u[2] * v[1]
    y = u[2] * v[0] - u[0] * v[2]
    z = u[0] * v[1] - u[1] * v[0]
    return 0.5 * (x * x + y * y + z * z) ** 0.5


def surface(vertices, faces):
    """The triangles and their cumulative areas, for sample()."""
    tris = list(triangles(vertices, faces))
    cumulative, total = [], 0.0
    for t in tris:
        total += area(*t)
        cumulative.append(total)
    if total <= 0.0:
        raise ValueError("no triangle with area")
    return tris, cumulative


def sample(tris, cumulative, count, rng):
    total = cumulative[-1]
    points = []
    for _ in range(count):
        a, b, c = tris[min(bisect.bisect_left(cumulative, rng.random() * total), len(tris) - 1)]
        r1, r2 = rng.random(), rng.random()
        s = r1 ** 0.5
        wa, wb, wc = 1.0 - s, s * (1.0 - r2), s * r2
        points.append(tuple(wa * a[i] + wb * b[i] + wc * c[i] for i in range(3)))
    return points


def random_rotation(rng):
    """A uniformly random rotation matrix (Shoemake's quaternion method)."""
    u1, u2, u3 = rng.random(), rng.random(), rng.random()
    a, b = (1 - u1) ** 0.5, u1 ** 0.5
    w, x, y, z = a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2), \
        b * math.sin(2 * math.pi * u3), b * math.cos(2 * math.pi * u3)
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def jitter(points, rng):
    r = random_rotation(rng)
    stretch = [0.9 + 0.2 * rng.random() for _ in range(3)]
    lo = [min(p[i] for p in points) for i in range(3)]
    hi = [max(p[i] for p in points) for i in range(3)]
    sigma = 0.005 * sum((hi[i] - lo[i]) ** 2 for i in range(3)) ** 0.5
    out = []
    for p in points:
        q = [sum(r[i][j] * p[j] for j in range(3)) * stretch[i] for i in range(3)]
        out.append(tuple(q[i] + rng.gauss(0.0, sigma) for i in range(3)))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("src", type=pathlib.Path)
    parser.add_argument("dst", type=pathlib.Path)
    parser.add_argument("--points", type=int, default=2048)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--copies", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    written = 0
    for mesh in sorted(args.src.glob("*/*")):
        reader = {".obj": read_obj, ".off": read_off}.get(mesh.suffix.lower())
        if reader is None:
            continue
        (args.dst / mesh.parent.name).mkdir(parents=True, exist_ok=True)
        try:
            tris, cumulative = surface(*reader(mesh))
            for k in range(args.copies):
                points = sample(tris, cumulative, args.points, rng)
                name = mesh.stem + (f"_{k}" if args.copies > 1 else "") + ".xyz"
                if args.copies > 1:
                    points = jitter(points, rng)
                (args.dst / mesh.parent.name / name).write_text(
                    "".join(f"{x:.6g} {y:.6g} {z:.6g}\n" for x, y, z in points))
                written += 1
        except (ValueError, IndexError) as error:
            print(f"{mesh}: skipped ({error})", file=sys.stderr)
            continue
    print(f"wrote {written} point files to {args.dst}", file=sys.stderr)


if __name__ == "__main__":
    main()
