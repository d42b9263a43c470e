#!/usr/bin/env python3
"""A real depth capture with and without the rim of table a segmentation leaves (README, "The
table under the object").

Reads PCL's table_scene_mug_stereo_textured.pcd (an organised 640x480 binary_compressed cloud;
../shared/data/real-captures), finds the table's plane (seeded RANSAC, 1 cm), takes the largest
cluster above it (the mug: 1 cm grid, flood fill), and writes three ASCII PCD files to OUT:
mug_alone.pcd (the cluster), mug_rim30.pcd and mug_rim60.pcd (the cluster with the table's points
within 1.3 / 1.6 times the mug's radius of its axis, as a loose segmentation leaves them). It
prints the plane as gsh-client's --support-plane wants it (a b c d distance, the camera's side
positive). Standard library only.

  python3 scripts/table_rim_capture.py ../shared/data/real-captures/table_scene_mug_stereo_textured.pcd OUT
"""
import math
import random
import struct
import sys


def lzf_decompress(data):
    out = bytearray()
    i = 0
    while i < len(data):
        ctrl = data[i]
        i += 1
        if ctrl < 32:  # a literal run of ctrl + 1 bytes
            out += data[i:i + ctrl + 1]
            i += ctrl + 1
            continue
        length = ctrl >> 5
        ref = len(out) - ((ctrl & 31) << 8) - 1
        if length == 7:
            length += data[i]
            i += 1
        ref -= data[i]
        i += 1
        for k in range(length + 2):
            out.append(out[ref + k])
    return bytes(out)


def read_xyz(path):
    raw = open(path, 'rb').read()
    marker = b'DATA binary_compressed\n'
    header = raw[:raw.index(marker)].decode()
    fields = dict(line.split(' ', 1) for line in header.splitlines() if line and not line.startswith('#'))
    assert fields['FIELDS'].split()[:3] == ['x', 'y', 'z'] and fields['SIZE'].split()[:3] == ['4', '4', '4']
    n = int(fields['POINTS'])
    start = raw.index(marker) + len(marker)
    compressed, _ = struct.unpack('<II', raw[start:start + 8])
    data = lzf_decompress(raw[start + 8:start + 8 + compressed])  # field by field: all x, all y, ...
    xs, ys, zs = (struct.unpack('<%df' % n, data[4 * n * k:4 * n * (k + 1)]) for k in range(3))
    return [p for p in zip(xs, ys, zs) if all(math.isfinite(c) for c in p)]


def table_plane(points, rng):
    sample = rng.sample(points, min(5000, len(points)))
    best = None
    for _ in range(300):
        a, b, c = rng.sample(sample, 3)
        u = [b[i] - a[i] for i in range(3)]
        v = [c[i] - a[i] for i in range(3)]
        n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
        length = math.sqrt(sum(x * x for x in n))
        if length == 0.0:
            continue
        n = [x / length for x in n]
        d = -sum(n[i] * a[i] for i in range(3))
        count = sum(1 for p in sample if abs(sum(n[i] * p[i] for i in range(3)) + d) < 0.01)
        if best is None or count > best[0]:
            best = (count, n, d)
    _, n, d = best
    return (n, d) if d > 0 else ([-x for x in n], -d)  # the camera (origin) on the + side


def largest_cluster(points, cell=0.01):
    grid = {}
    for p in points:
        grid.setdefault(tuple(int(math.floor(c / cell)) for c in p), []).append(p)
    seen, best = set(), []
    for key in grid:
        if key in seen:
            continue
        stack, members = [key], []
        seen.add(key)
        while stack:
            q = stack.pop()
            members += grid[q]
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        r = (q[0] + dx, q[1] + dy, q[2] + dz)
                        if r in grid and r not in seen:
                            seen.add(r)
                            stack.append(r)
        if len(members) > len(best):
            best = members
    return best


def write_pcd(path, points):
    with open(path, 'w') as f:
        f.write('# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n')
        f.write('WIDTH %d\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS %d\nDATA ascii\n' % (len(points), len(points)))
        for p in points:
            f.write('%g %g %g\n' % p)


def main():
    points = read_xyz(sys.argv[1])
    out = sys.argv[2]
    n, d = table_plane(points, random.Random(1))
    height = lambda p: sum(n[i] * p[i] for i in range(3)) + d
    mug = largest_cluster([p for p in points if 0.01 < height(p) < 0.3])
    centre = [sum(p[i] for p in mug) / len(mug) for i in range(3)]

    def radial(p):  # distance from the mug's axis (the plane's normal through its centroid)
        w = [p[i] - centre[i] for i in range(3)]
        along = sum(w[i] * n[i] for i in range(3))
        return math.sqrt(max(0.0, sum(x * x for x in w) - along * along))

    radius = max(radial(p) for p in mug)
    write_pcd('%s/mug_alone.pcd' % out, mug)
    for reach in (30, 60):
        rim = [p for p in points if abs(height(p)) <= 0.01 and radial(p) <= radius * (1 + reach / 100)]
        write_pcd('%s/mug_rim%d.pcd' % (out, reach), mug + rim)
        print('mug_rim%d.pcd: %d mug points, %d table points' % (reach, len(mug), len(rim)))
    print('--support-plane %.6f %.6f %.6f %.6f 0.01' % (n[0], n[1], n[2], d))


if __name__ == '__main__':
    main()
