#!/usr/bin/env python3
"""Tets and their shape by distance to the shock front, for Medit meshes of the seed's 4.1.

    python3 benches/mmg/front.py bench-out/mmg/shock/cadapt-1.mesh bench-out/mmg/shock/mmg-1.mesh

For each mesh: the tets binned by |r - t| of their centroid (t = 0.6, or --t), with the
fraction whose eta' (seed eq. 10) exceeds 0.1 and the fraction that has an edge shorter than
0.5 (eq. 6). Then the edges binned by |r - t| of their mid-point, with the fraction whose eq. 6
length is in [0.7, 1.5], the fraction longer than 1.5 and the longest: how well each mesh
resolves the front, which the whole-mesh fractions weigh by how many tets each tool puts there.
Then the tets with a vertex within 0.03 of the front by side: all vertices inside
(r < t), all outside, or straddling, binned by the distance to the front of the vertex whose
metric measures the tet (Remark 3: the one nearest the front), in units of h_r(t) = 0.00125.
The metric is the seed's eqs. 17-18, evaluated at the vertices as cadapt does;
eta' uses the metric of the vertex of highest aspect ratio (Remark 3; among tied vertices the
lowest eta', as cadapt, so not the vertex order). Standard library only; a few seconds per 10^4 tets.
"""

import argparse
import math


def read_medit(path):
    """Vertices (x, y, z) and tets (0-based vertex indices) of a Medit .mesh file."""
    toks = open(path).read().split()
    verts, tets, i = [], [], 0
    while i < len(toks):
        if toks[i] == "Vertices":
            n = int(toks[i + 1])
            a = toks[i + 2 : i + 2 + 4 * n]
            verts = [tuple(float(a[4 * k + j]) for j in range(3)) for k in range(n)]
            i += 2 + 4 * n
        elif toks[i] == "Tetrahedra":
            n = int(toks[i + 1])
            a = toks[i + 2 : i + 2 + 5 * n]
            tets = [tuple(int(a[5 * k + j]) - 1 for j in range(4)) for k in range(n)]
            i += 2 + 5 * n
        else:
            i += 1
    return verts, tets


def shock(x, t):
    """Eqs. 17-18 as (metric 3x3 rows, aspect ratio)."""
    r = math.sqrt(sum(c * c for c in x))
    lt = 1.0 / 0.125**2
    if r < 1e-12:
        return [[lt, 0, 0], [0, lt, 0], [0, 0, lt]], 1.0
    e = [c / r for c in x]
    hr = 0.125 * (1.0 - math.exp(-3.0 * abs(r * r - t * t))) + 0.00125
    c = 1.0 / (hr * hr) - lt
    m = [[(lt if i == j else 0.0) + c * e[i] * e[j] for j in range(3)] for i in range(3)]
    return m, 0.125 / hr


def quad(m, d):
    return sum(d[i] * m[i][j] * d[j] for i in range(3) for j in range(3))


def det3(m):
    return (
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    )


def measuring_vertex(p, mets):
    """Remark 3 as cadapt applies it: the vertex of highest aspect ratio, where ratios within
    1e-9 of the highest tie, and among tied ones the vertex whose metric gives the tet at `p`
    the lowest eta', so that the choice does not depend on the order a tet lists its
    vertices in."""
    top = max(a for _, a in mets)
    tied = [k for k, (_, a) in enumerate(mets) if a * (1.0 + 1e-9) >= top]
    return min(tied, key=lambda k: eta_in(p, mets[k][0]))


def eta_in(p, m):
    """Eq. 10 of the tet at `p` in the constant metric `m` (unsigned volume squared)."""
    u, v, w = sub(p[1], p[0]), sub(p[2], p[0]), sub(p[3], p[0])
    vol = (
        u[0] * (v[1] * w[2] - v[2] * w[1])
        - u[1] * (v[0] * w[2] - v[2] * w[0])
        + u[2] * (v[0] * w[1] - v[1] * w[0])
    ) / 6.0
    s = sum(quad(m, sub(p[j], p[i])) for i, j in EDGES)
    return 15552.0 * vol * vol * det3(m) / s**3


def sub(a, b):
    return [a[i] - b[i] for i in range(3)]


def edge_length(a, b, ma, mb):
    """Eq. 6 with the two end metrics."""
    d = sub(b, a)
    la, lb = math.sqrt(quad(ma, d)), math.sqrt(quad(mb, d))
    if abs(la - lb) <= 1e-12 * max(la, lb):
        return la
    return (la - lb) / math.log(la / lb)


EDGES = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
SIDE_BINS = 6
BINS = [0.0, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, math.inf]


def bin_of(x, t):
    """Index in BINS of the distance |r - t| of point x to the front."""
    d = abs(math.sqrt(sum(c * c for c in x)) - t)
    return next(i for i in range(len(BINS) - 1) if d < BINS[i + 1])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--t", type=float, default=0.6, help="shock parameter (default %(default)s)")
    a = ap.parse_args()
    for path in a.meshes:
        verts, tets = read_medit(path)
        mets = [shock(x, a.t) for x in verts]
        rows = [[0, 0, 0] for _ in BINS[:-1]]
        edge_rows = [[0, 0, 0, 0.0] for _ in BINS[:-1]]
        seen = set()
        sides = {}
        good_all = 0
        for tv in tets:
            p = [verts[v] for v in tv]
            best = measuring_vertex(p, [mets[v] for v in tv])
            q = eta_in(p, mets[tv[best]][0])
            lengths = [edge_length(p[i], p[j], mets[tv[i]][0], mets[tv[j]][0]) for i, j in EDGES]
            short = min(lengths) < 0.5
            for (i, j), l in zip(EDGES, lengths):
                key = (min(tv[i], tv[j]), max(tv[i], tv[j]))
                if key in seen:
                    continue
                seen.add(key)
                row = edge_rows[bin_of([(p[i][k] + p[j][k]) / 2.0 for k in range(3)], a.t)]
                row[0] += 1
                row[1] += 0.7 <= l <= 1.5
                row[2] += l > 1.5
                row[3] = max(row[3], l)
            k = bin_of([sum(x[i] for x in p) / 4.0 for i in range(3)], a.t)
            rows[k][0] += 1
            rows[k][1] += q > 0.1
            rows[k][2] += short
            good_all += q > 0.1
            dv = [math.sqrt(sum(c * c for c in x)) - a.t for x in p]
            if min(abs(x) for x in dv) <= 0.03:
                side = "inside" if max(dv) < 0 else ("outside" if min(dv) > 0 else "straddling")
                key = (side, min(int(abs(dv[best]) / 0.00125), SIDE_BINS))
                s = sides.setdefault(key, [0, 0])
                s[0] += 1
                s[1] += q > 0.1
        print(f"{path}: {len(tets)} tets, {100.0 * good_all / max(len(tets), 1):.1f} % with eta' > 0.1")
        print("  |r - t|           tets   eta' > 0.1   an edge < 0.5")
        for k, (n, g, sh) in enumerate(rows):
            if n:
                print(f"  [{BINS[k]:<5}, {BINS[k + 1]:<5})  {n:8d}   {100.0 * g / n:8.1f} %   {100.0 * sh / n:8.1f} %")
        print("  |r - t|          edges   L' in [0.7, 1.5]   L' > 1.5   longest")
        for k, (n, g, lg, mx) in enumerate(edge_rows):
            if n:
                print(f"  [{BINS[k]:<5}, {BINS[k + 1]:<5})  {n:7d}   {100.0 * g / n:10.1f} %   {100.0 * lg / n:6.1f} %   {mx:7.2f}")
        print("  side        |r_A - t| / h_r     tets   eta' > 0.1")
        for side in ("inside", "straddling", "outside"):
            for k in range(SIDE_BINS + 1):
                if (side, k) in sides:
                    n, g = sides[(side, k)]
                    span = f"[{k}, {k + 1})" if k < SIDE_BINS else f">= {k}"
                    print(f"  {side:<11} {span:<16} {n:8d}   {100.0 * g / n:8.1f} %")


if __name__ == "__main__":
    main()
