#!/usr/bin/env python3
"""Ideal point sets at the seed's 4.1 front, measured as cadapt measures meshes.

    python3 benches/mmg/lattice.py      # needs numpy and scipy; about a minute

Points near r = t = 0.6 on ABC-stacked layers of a hexagonal lattice in metric-straightened
coordinates (tangential: geodesic distance on the sphere over h_t; radial: s = the integral
of dr / h_r(r) from t), spacing a (tangential, in h_t) and b (between layers, in s). They are
connected by a Delaunay tetrahedralization in those coordinates, where the metric is the
identity up to the sphere's curvature: the mesh a metric-conforming mesher aims at. The tets
of the patch's core (|s| < 4.5, about 0.01 on either side of the front) are measured in
physical space with the seed's metric (eqs. 17-18): eta' (eq. 10) in the metric of the vertex
of highest aspect ratio (Remark 3; among tied vertices the lowest eta', as cadapt), edge
lengths by eq. 6. ARCHITECTURE.md ("The curvature
limit") quotes the table.
"""

import itertools

import numpy as np
from scipy.spatial import Delaunay

T = 0.6
H_T = 0.125
CENTRE = np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0)
TAN_1 = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
TAN_2 = np.cross(CENTRE, TAN_1)


def h_r(r):
    """Eq. 18's radial size."""
    return 0.125 * (1.0 - np.exp(-3.0 * np.abs(r * r - T * T))) + 0.00125


# s(r) tabulated (trapezoids) for its inverse.
R_TABLE = np.linspace(T - 0.08, T + 0.08, 40001)
_f = 1.0 / h_r(R_TABLE)
S_TABLE = np.concatenate([[0.0], np.cumsum((_f[1:] + _f[:-1]) / 2.0 * np.diff(R_TABLE))])
S_TABLE -= np.interp(T, R_TABLE, S_TABLE)


def metric(p):
    """Eqs. 17-18 at points p (n x 3): metric tensors and aspect ratios."""
    r = np.linalg.norm(p, axis=-1, keepdims=True)
    e = p / r
    h = h_r(r[..., 0])
    lt = 1.0 / H_T**2
    c = 1.0 / h**2 - lt
    m = lt * np.eye(3) + c[..., None, None] * e[..., :, None] * e[..., None, :]
    return m, H_T / h


def to_physical(x):
    """Straightened coordinates (u, v in h_t along the sphere, s) to points."""
    u, v = x[:, 0] * H_T / T, x[:, 1] * H_T / T
    angle = np.sqrt(u * u + v * v)
    safe = np.maximum(angle, 1e-15)[:, None]
    d = np.where(angle[:, None] > 1e-15, (u[:, None] * TAN_1 + v[:, None] * TAN_2) / safe, 0.0)
    dirs = np.cos(angle)[:, None] * CENTRE + np.sin(angle)[:, None] * d
    return dirs * np.interp(x[:, 2], S_TABLE, R_TABLE)[:, None]


def lattice(a, b, half=6.0, layers=7):
    """ABC-stacked hexagonal layers at s = k b, |k| <= layers, within |u|, |v| <= half."""
    shifts = [(0.0, 0.0), (0.5, np.sqrt(3.0) / 6.0), (0.0, np.sqrt(3.0) / 3.0)]
    n = int(2 * half / a)
    pts = []
    for k in range(-layers, layers + 1):
        du, dv = shifts[k % 3]
        for j in range(-n, n + 1):
            for i in range(-n, n + 1):
                u = (i + 0.5 * (j % 2) + du) * a
                v = (j * np.sqrt(3.0) / 2.0 + dv) * a
                if abs(u) <= half and abs(v) <= half:
                    pts.append((u, v, k * b))
    return np.array(pts)


def measure(p, tets, core):
    """eta' of `tets` and eq. 6 lengths of the edges with both ends in `core`."""
    m, aspect = metric(p)
    q = p[tets]
    # Remark 3 as cadapt applies it: the highest aspect ratio, ratios within 1e-9 of it tied
    # (points on one layer tie exactly), and among tied vertices the lowest eta', so the
    # choice does not follow the order Delaunay lists a tet's vertices in.
    a = aspect[tets]
    tied = a * (1.0 + 1e-9) >= a.max(axis=1, keepdims=True)
    vol = np.einsum("ni,ni->n", q[:, 1] - q[:, 0], np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 0])) / 6.0
    eta = np.full(len(tets), np.inf)
    for k in range(4):
        mk = m[tets[:, k]]
        squares = 0.0
        for i, j in itertools.combinations(range(4), 2):
            d = q[:, j] - q[:, i]
            squares = squares + np.einsum("ni,nij,nj->n", d, mk, d)
        eta_k = 15552.0 * vol**2 * np.linalg.det(mk) / squares**3
        eta = np.where(tied[:, k], np.minimum(eta, eta_k), eta)
    pairs = [tets[:, [i, j]] for i, j in itertools.combinations(range(4), 2)]
    edges = np.unique(np.sort(np.concatenate(pairs), axis=1), axis=0)
    edges = edges[core[edges[:, 0]] & core[edges[:, 1]]]
    d = p[edges[:, 1]] - p[edges[:, 0]]
    la = np.sqrt(np.einsum("ni,nij,nj->n", d, m[edges[:, 0]], d))
    lb = np.sqrt(np.einsum("ni,nij,nj->n", d, m[edges[:, 1]], d))
    with np.errstate(all="ignore"):
        lengths = np.where(np.abs(la - lb) < 1e-9 * np.maximum(la, lb), la, (la - lb) / np.log(la / lb))
    return eta, lengths


def main():
    print("a = tangential spacing / h_t, b = layer spacing in s; the core |s| < 4.5")
    print("  a     b   core tets  eta' > 0.1  median eta'  edges in [0.7, 1.5]  < 0.7   > 1.5")
    for a in [0.25, 0.35, 0.5, 0.7, 1.0]:
        for b in [0.6, 0.8, 1.0]:
            x = lattice(a, b)
            tets = Delaunay(x).simplices
            p = to_physical(x)
            q = p[tets]
            vol = np.einsum("ni,ni->n", q[:, 1] - q[:, 0], np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 0]))
            tets = np.where(vol[:, None] < 0, tets[:, [0, 2, 1, 3]], tets)
            core = (np.abs(x[:, 0]) < 3.0) & (np.abs(x[:, 1]) < 3.0) & (np.abs(x[:, 2]) < 4.5)
            inner = core[tets].all(axis=1)
            eta, lengths = measure(p, tets[inner], core)
            band = np.mean((lengths >= 0.7) & (lengths <= 1.5))
            print(
                f"{a:5.2f} {b:5.1f} {inner.sum():9d} {100 * np.mean(eta > 0.1):9.1f} % {np.median(eta):11.2f}"
                f" {100 * band:16.1f} % {100 * np.mean(lengths < 0.7):6.1f} % {100 * np.mean(lengths > 1.5):6.1f} %"
            )


if __name__ == "__main__":
    main()
