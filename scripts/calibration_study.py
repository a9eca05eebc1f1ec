#!/usr/bin/env python3
"""Can any per-step map of the predicted sigmas make a unimodal Gaussian both cover right and
keep its NLL? Reads the dumps written by `SIGMA_PROBE_NPY=PREFIX cargo run --release -p
trajrisk-model --example sigma_probe -- RUN CACHE val|test raw` and prints, per horizon (1-5 s):

1. the raw sigmas: 1-sigma / 2-sigma coverage (Mahalanobis distance <= 1 / <= 2), per-axis
   |z| <= 1, mean NLL, and how the lateral errors are spread (median and share over 1 m);
2. the maximum-likelihood power map `sigma' = f_out + exp(a) * (sigma - f_in)^b`, one (a, b) per
   axis and step, fitted on validation (the richest monotone per-step recalibration we tried;
   f_in = the model's sigma floor, f_out = 2 mm), scored on test;
3. the same family, restricted to maps whose validation coverage is within [0.33, 0.45] and
   [0.83, 0.90], with the lowest validation NLL among them, scored on test;
4. an oracle bound for a manoeuvre-mode model: the windows split by what they will do (a lateral
   move of more than half a lane by 5 s, read from the truth), one maximum-likelihood variance
   scale per axis, step and class: the coverage of the lane keepers alone and the kurtosis of
   their standardised errors (3 for a Gaussian);
5. a heavier-tailed law on the same outputs: a bivariate Student t with the network's means and
   covariance shape, its scale `c` and degrees of freedom `nu` fitted per step by NLL on
   validation, scored on test by the coverage of its own highest-density ellipses of mass
   0.393 and 0.865 (for a t, `d² <= c nu ((1 - p)^(-2/nu) - 1)`) and by its NLL.

Section 5 is what `trajrisk_model::calibration` now ships (`calibration_law = "student_t"`,
with a coverage fit and an axis ratio on top; the model's README compares them).

Usage: python3 scripts/calibration_study.py VAL_PREFIX TEST_PREFIX [floor_m]
(numpy only; the constrained search takes a few minutes on two cores.)
"""
import sys
from math import lgamma, log, pi

import numpy as np

HORIZONS = [4, 9, 14, 19, 24]  # future step indices of 1..5 s at 0.2 s


def load(prefix):
    return np.load(f"{prefix}_g.npy")


def nll_d2(gx, gy, r, ex, ey):
    zx, zy = ex / gx, ey / gy
    om = 1 - r * r
    d2 = (zx * zx - 2 * r * zx * zy + zy * zy) / om
    nll = np.log(2 * np.pi) + np.log(gx) + np.log(gy) + 0.5 * np.log(om) + 0.5 * d2
    return nll, d2


def mapped(s, a, b, f_in, f_out):
    return f_out + np.exp(a) * np.maximum(s - f_in, 1e-5) ** b


def columns(g, k):
    mx, my, sx, sy, r, tx, ty = (g[:, k, i] for i in range(7))
    return sx, sy, r, tx - mx, ty - my


def score(g, k, p, f_in, f_out):
    sx, sy, r, ex, ey = columns(g, k)
    nll, d2 = nll_d2(mapped(sx, *p[0], f_in, f_out), mapped(sy, *p[1], f_in, f_out), r, ex, ey)
    return (d2 <= 1).mean(), (d2 <= 4).mean(), nll.mean()


IDENTITY = ((0.0, 1.0), (0.0, 1.0))
A = np.linspace(-4, 3, 71)
B = np.linspace(0.5, 2.5, 21)


def fit_ml(g, k, f_in, f_out):
    sx, sy, r, ex, ey = columns(g, k)
    p = [(0.0, 1.0), (0.0, 1.0)]
    for _ in range(3):
        for axis in (0, 1):
            best = (np.inf, None)
            for b in B:
                for a in A:
                    q = list(p)
                    q[axis] = (a, b)
                    gx, gy = mapped(sx, *q[0], f_in, f_out), mapped(sy, *q[1], f_in, f_out)
                    v = nll_d2(gx, gy, r, ex, ey)[0].mean()
                    if v < best[0]:
                        best = (v, (a, b))
            p[axis] = best[1]
    return tuple(p)


def fit_constrained(g, k, f_in, f_out, c1=(0.33, 0.45), c2=(0.83, 0.90)):
    sx, sy, r, ex, ey = columns(g, k)
    grid = [(a, b) for a in A[::2] for b in B[::2]]
    xs = [(p, ex / mapped(sx, *p, f_in, f_out), np.log(mapped(sx, *p, f_in, f_out))) for p in grid]
    ys = [(p, ey / mapped(sy, *p, f_in, f_out), np.log(mapped(sy, *p, f_in, f_out))) for p in grid]
    om = 1 - r * r
    best = (np.inf, None)
    for px, zx, lx in xs:
        for py, zy, ly in ys:
            d2 = (zx * zx - 2 * r * zx * zy + zy * zy) / om
            cov1 = (d2 <= 1).mean()
            if not c1[0] <= cov1 <= c1[1]:
                continue
            cov2 = (d2 <= 4).mean()
            if not c2[0] <= cov2 <= c2[1]:
                continue
            v = (lx + ly + 0.5 * np.log(om) + 0.5 * d2).mean() + np.log(2 * np.pi)
            if v < best[0]:
                best = (v, (px, py))
    return best[1]


def main():
    val, test = load(sys.argv[1]), load(sys.argv[2])
    f_in = float(sys.argv[3]) if len(sys.argv) > 3 else 0.02
    f_out = 0.002
    print(f"{val.shape[0]} validation, {test.shape[0]} test windows; sigma floor {f_in} m")
    print("h | raw test: cov1 cov2 |zx|<=1 |zy|<=1 NLL, median |e_y| m, share |e_y|>1 m"
          " | ML map: val cov1 cov2 NLL; test cov1 cov2 NLL"
          " | coverage-constrained map: val NLL; test cov1 cov2 NLL")
    for k in HORIZONS:
        sx, sy, r, ex, ey = columns(test, k)
        raw = score(test, k, IDENTITY, 0.0, 0.0)
        raw_val = score(val, k, IDENTITY, 0.0, 0.0)
        zx1, zy1 = (np.abs(ex / sx) <= 1).mean(), (np.abs(ey / sy) <= 1).mean()
        line = (f"{(k + 1) * 0.2:.0f} s | {raw[0]:.3f} {raw[1]:.3f} {zx1:.3f} {zy1:.3f} {raw[2]:.2f},"
                f" {np.median(np.abs(ey)):.3f}, {(np.abs(ey) > 1).mean():.3f}")
        p = fit_ml(val, k, f_in, f_out)
        v, t = score(val, k, p, f_in, f_out), score(test, k, p, f_in, f_out)
        line += f" | {v[0]:.3f} {v[1]:.3f} {v[2]:.2f} (raw {raw_val[2]:.2f}); {t[0]:.3f} {t[1]:.3f} {t[2]:.2f}"
        q = fit_constrained(val, k, f_in, f_out)
        if q is None:
            line += " | no map in the family meets both ranges on validation"
        else:
            v, t = score(val, k, q, f_in, f_out), score(test, k, q, f_in, f_out)
            line += f" | {v[2]:.2f}; {t[0]:.3f} {t[1]:.3f} {t[2]:.2f}"
        print(line, flush=True)
    print("h | oracle classes (lane change: |true y at 5 s| > 1.75 m; test share "
          f"{(np.abs(test[:, 24, 6]) > 1.75).mean():.3f}): keepers' test cov1 cov2, kurtosis of z_x z_y")
    for k in HORIZONS:
        keep_v = np.abs(val[:, 24, 6]) <= 1.75
        keep_t = np.abs(test[:, 24, 6]) <= 1.75
        sx, sy, r, ex, ey = columns(val[keep_v], k)
        cx, cy = np.mean((ex / sx) ** 2), np.mean((ey / sy) ** 2)
        sx, sy, r, ex, ey = columns(test[keep_t], k)
        zx, zy = ex / (sx * np.sqrt(cx)), ey / (sy * np.sqrt(cy))
        d2 = (zx * zx - 2 * r * zx * zy + zy * zy) / (1 - r * r)
        kurt = [np.mean(z ** 4) / np.mean(z ** 2) ** 2 for z in (zx, zy)]
        print(f"{(k + 1) * 0.2:.0f} s | {(d2 <= 1).mean():.3f} {(d2 <= 4).mean():.3f}, {kurt[0]:.0f} {kurt[1]:.0f}")
    student_t_table(val, test)


def t_nll(d2, log_det_half, c, nu):
    """-log density of a bivariate t with scale matrix c Sigma, at squared distance d2 under Sigma."""
    const = lgamma((nu + 2) / 2) - lgamma(nu / 2) - log(nu * pi)
    return -const + log_det_half + np.log(c) + (nu + 2) / 2 * np.log1p(d2 / (c * nu))


def student_t_table(val, test):
    print("h | Student t fitted on validation (c, nu): test HPD-0.393 and HPD-0.865 coverage, NLL"
          " (raw Gaussian NLL)")
    for k in HORIZONS:
        fits = []
        for g in (val, test):
            sx, sy, r, ex, ey = columns(g, k)
            zx, zy = ex / sx, ey / sy
            d2 = (zx * zx - 2 * r * zx * zy + zy * zy) / (1 - r * r)
            fits.append((d2, np.log(sx) + np.log(sy) + 0.5 * np.log(1 - r * r)))
        (d2v, lv), (d2t, lt) = fits
        best = (np.inf, None)
        for nu in [0.5, 0.75, 1, 1.5, 2, 3, 4, 6, 10, 30]:
            for c in np.exp(np.linspace(-5, 3, 81)):
                v = t_nll(d2v, lv, c, nu).mean()
                if v < best[0]:
                    best = (v, (c, nu))
        c, nu = best[1]
        radius = [nu * ((1 - p) ** (-2 / nu) - 1) for p in (0.3935, 0.8647)]
        cov = [(d2t / c <= q).mean() for q in radius]
        gauss = (np.log(2 * np.pi) + lt + 0.5 * d2t).mean()
        print(f"{(k + 1) * 0.2:.0f} s | ({c:.3f}, {nu}): {cov[0]:.3f} {cov[1]:.3f}"
              f" {t_nll(d2t, lt, c, nu).mean():.2f} ({gauss:.2f})")


if __name__ == "__main__":
    main()
