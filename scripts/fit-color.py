#!/usr/bin/env python3
"""The polynomials of glsl/include/color.glsl's sRGB curves (and their
mirror in tests/common/reference.rs): prints the coefficients and their
worst errors against the exact curves in float64.

On lavapipe pow() is log2 and exp2 in software, the larger part of a Lab
conversion; a polynomial of the same accuracy at 8 bits costs a few FMAs.

    /usr/bin/python3 scripts/fit-color.py
"""
import numpy as np


def fit(f, a, b, deg, relative):
    # Least squares on Chebyshev nodes: close to the minimax polynomial.
    n = 8000
    k = np.arange(n)
    x = np.cos(np.pi * (k + 0.5) / n) * (b - a) / 2 + (a + b) / 2
    w = 1 / f(x) if relative else np.ones_like(x)
    return np.polynomial.polynomial.polyfit(x, f(x), deg, w=w).astype(np.float32)


def horner32(c, x):
    x = x.astype(np.float32)
    r = np.full_like(x, c[-1])
    for a in c[-2::-1]:
        r = (r * x + a).astype(np.float32)
    return r


def to_linear(c):
    return ((c + 0.055) / 1.055) ** 2.4


def cube_root_curve(t):
    # linear -> sRGB's c^(1/2.4) as t^(5/3) of t = c^(1/4) (two square roots).
    return t ** (5.0 / 3.0)


def main():
    lin = fit(to_linear, 0.04045, 1.0, 7, relative=True)
    enc = fit(cube_root_curve, 0.0031308**0.25, 1.0, 6, relative=False)
    print("to linear (c in 0.04045..1, degree 7, low order first):")
    print("  " + ", ".join("%.9e" % v for v in lin))
    print("to sRGB (t = c^(1/4) in 0.2365..1, degree 6, low order first):")
    print("  " + ", ".join("%.9e" % v for v in enc))

    c8 = np.arange(11, 256) / 255.0
    y = horner32(lin, c8).astype(np.float64)
    rel = np.max(np.abs(y / to_linear(c8) - 1))
    lightness = lambda v: 116 * np.cbrt(v) - 16  # noqa: E731
    dl = np.max(np.abs(lightness(y) - lightness(to_linear(c8))))
    print("to linear at the 8-bit codes: relative error %.2e, grey lightness %.2e" % (rel, dl))
    t = np.linspace(0.0031308**0.25, 1.0, 400001)
    e = np.max(np.abs(horner32(enc, t).astype(np.float64) - cube_root_curve(t)))
    print("to sRGB: absolute error %.2e (%.1e of an 8-bit step)" % (e, e * 1.055 * 255))


if __name__ == "__main__":
    main()
