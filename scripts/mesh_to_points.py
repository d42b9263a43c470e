#!/usr/bin/env python3
"""Write every mesh of a class-folder data set as a point file of its surface.

    scripts/mesh_to_points.py SRC DST [--points 2048] [--seed 1]

SRC/<Class>/<name>.obj|.off  ->  DST/<Class>/<name>.xyz: `--points` area-weighted uniform samples
of the mesh's triangles (polygons fan-triangulated), one "x y z" line each. For experiments with
point-file collections (README, "Training from point files"); pure Python, no numpy.
"""
import argparse
import bisect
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


def sample(vertices, faces, count, rng):
    tris = list(triangles(vertices, faces))
    cumulative, total = [], 0.0
    for t in tris:
        total += area(*t)
        cumulative.append(total)
    if total <= 0.0:
        raise ValueError("no triangle with area")
    points = []
    for _ in range(count):
        a, b, c = tris[min(bisect.bisect_left(cumulative, rng.random() * total), len(tris) - 1)]
        r1, r2 = rng.random(), rng.random()
        s = r1 ** 0.5
        wa, wb, wc = 1.0 - s, s * (1.0 - r2), s * r2
        points.append(tuple(wa * a[i] + wb * b[i] + wc * c[i] for i in range(3)))
    return points


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("src", type=pathlib.Path)
    parser.add_argument("dst", type=pathlib.Path)
    parser.add_argument("--points", type=int, default=2048)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    written = 0
    for mesh in sorted(args.src.glob("*/*")):
        reader = {".obj": read_obj, ".off": read_off}.get(mesh.suffix.lower())
        if reader is None:
            continue
        out = args.dst / mesh.parent.name / (mesh.stem + ".xyz")
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            points = sample(*reader(mesh), args.points, rng)
        except (ValueError, IndexError) as error:
            print(f"{mesh}: skipped ({error})", file=sys.stderr)
            continue
        out.write_text("".join(f"{x:.6g} {y:.6g} {z:.6g}\n" for x, y, z in points))
        written += 1
    print(f"wrote {written} point files to {args.dst}", file=sys.stderr)


if __name__ == "__main__":
    main()
