#!/usr/bin/env python3
"""Search for single tets on the seed's shock front that are sized and well shaped.

    python3 benches/mmg/sized_tet.py [--trials N] [--seed S]      (needs numpy)

Each trial starts from a random regular tet of about unit metric size near the point
0.6 (1,1,1)/sqrt(3) of the front of `shock:0.6` and maximizes its eta' (seed eq. 10, in the
metric of the vertex of highest aspect ratio, Remark 3) by Nelder-Mead, with a penalty on
any edge whose eq. 6 length leaves [0.7, 1.5]. Prints each result: eta', the six lengths,
each vertex's distance to r = 0.6 in units of h_r = 0.00125, and the tet's tangential extent
in units of h_t = 0.125. It answers whether such a tet exists, not whether a mesh of them
does.
"""

import argparse

import numpy as np

T, HR, HT = 0.6, 0.00125, 0.125
N = np.ones(3) / np.sqrt(3.0)
T1 = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
T2 = np.cross(N, T1)
EDGES = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
REGULAR = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(8.0)


def metric(x):
    r = np.linalg.norm(x)
    e = x / r
    hr = 0.125 * (1.0 - np.exp(-3.0 * abs(r * r - T * T))) + 0.00125
    lt = 1.0 / HT**2
    return lt * np.eye(3) + (1.0 / hr**2 - lt) * np.outer(e, e), HT / hr


def points(z):
    """Local coordinates (radial in h_r, two tangential in h_t) to physical points."""
    return np.array([T * N + a * HR * N + b * HT * T1 + c * HT * T2 for a, b, c in z.reshape(4, 3)])


def measure(z):
    p = points(z)
    ms = [metric(x) for x in p]
    m = ms[int(np.argmax([a for _, a in ms]))][0]
    v = np.dot(p[1] - p[0], np.cross(p[2] - p[0], p[3] - p[0])) / 6.0
    s = sum((p[b] - p[a]) @ m @ (p[b] - p[a]) for a, b in EDGES)
    q = np.sign(v) * 15552.0 * v * v * np.linalg.det(m) / s**3
    lengths = []
    for a, b in EDGES:
        d = p[b] - p[a]
        la, lb = np.sqrt(d @ ms[a][0] @ d), np.sqrt(d @ ms[b][0] @ d)
        lengths.append(la if abs(la - lb) < 1e-12 * la else (la - lb) / np.log(la / lb))
    return q, np.array(lengths), p


def score(z):
    q, lengths, _ = measure(z)
    miss = np.clip(0.7 - lengths, 0, None) ** 2 + np.clip(lengths - 1.5, 0, None) ** 2
    return q - 20.0 * miss.sum()


def nelder_mead(f, x0, step=0.3, iters=3000):
    n = len(x0)
    xs = [x0] + [x0 + step * np.eye(n)[i] for i in range(n)]
    fs = [f(x) for x in xs]
    for _ in range(iters):
        order = np.argsort(fs)[::-1]
        xs, fs = [xs[i] for i in order], [fs[i] for i in order]
        c = np.mean(xs[:-1], axis=0)
        xr = c + (c - xs[-1])
        fr = f(xr)
        if fr > fs[0]:
            xe = c + 2.0 * (c - xs[-1])
            fe = f(xe)
            xs[-1], fs[-1] = (xe, fe) if fe > fr else (xr, fr)
        elif fr > fs[-2]:
            xs[-1], fs[-1] = xr, fr
        else:
            xc = c + 0.5 * (xs[-1] - c)
            fc = f(xc)
            if fc > fs[-1]:
                xs[-1], fs[-1] = xc, fc
            else:
                xs = [xs[0] + 0.5 * (x - xs[0]) for x in xs]
                fs = [f(x) for x in xs]
    i = int(np.argmax(fs))
    return xs[i]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    for _ in range(a.trials):
        off = np.array([rng.uniform(-2, 2), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)])
        rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        z = nelder_mead(score, ((REGULAR @ rot.T) * rng.uniform(0.6, 1.2) + off).ravel())
        q, lengths, p = measure(z)
        dr = (np.linalg.norm(p, axis=1) - T) / HR
        extent = np.ptp(z.reshape(4, 3)[:, 1:], axis=0).max()
        sized = lengths.min() >= 0.7 - 1e-3 and lengths.max() <= 1.5 + 1e-3
        print(
            f"eta' {q:6.3f}  {'sized' if sized else 'not sized'}  L' {np.round(lengths, 2)}  "
            f"|r - t| / h_r {np.round(dr, 2)}  tangential extent / h_t {extent:.2f}"
        )


if __name__ == "__main__":
    main()
