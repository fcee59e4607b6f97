#!/usr/bin/env python3
"""Golden vectors for the `pywt` discretisation, straight from PyWavelets.

Writes pywt_mexh.json: for precision 10 and 12 and scales 10, 25.5 and 50 (and scale 50.05625
at precision 10, where 16a is not an integer), the coefficients of
pywt.cwt(x, [a], 'mexh', precision=p, method='conv') on the deterministic signal
    x[n] = sin(2*pi*n/37) + 0.5*cos(2*pi*n/11) + (1.0 if 40 <= n < 52 else 0.0),  n = 0..127
(tests/wavelet_cpu.rs rebuilds the same x). Run: python3 make_pywt_golden.py
"""
import json
import math

import numpy as np
import pywt

N = 128


def signal():
    return np.array(
        [
            math.sin(2 * math.pi * n / 37)
            + 0.5 * math.cos(2 * math.pi * n / 11)
            + (1.0 if 40 <= n < 52 else 0.0)
            for n in range(N)
        ],
        dtype=np.float64,
    )


def main():
    x = signal()
    cases = []
    # (10, 50.05625): 16a = 800.9 is not an integer; numpy's arange(16a + 1) then has
    # ceil(16a + 1) = 802 elements and the last (j = 1023 < M) is kept: 802 taps, where
    # "k = 0..floor(16a)" would give 801.
    grid = [(p, a) for p in (10, 12) for a in (10.0, 25.5, 50.0)] + [(10, 50.05625)]
    for precision, scale in grid:
        coef, _ = pywt.cwt(x, [scale], "mexh", precision=precision, method="conv")
        cases.append(
            {
                "precision": precision,
                "scale": scale,
                "coefficients": [float(v) for v in coef[0]],
            }
        )
    doc = {
        "provenance": (
            f"pywt.cwt(x, [scale], 'mexh', precision=p, method='conv'), PyWavelets "
            f"{pywt.__version__}, numpy {np.__version__}; script tests/data/golden/"
            "make_pywt_golden.py"
        ),
        "signal": "x[n] = sin(2 pi n/37) + 0.5 cos(2 pi n/11) + (1 if 40 <= n < 52 else 0), n = 0..127",
        "len": N,
        "cases": cases,
    }
    with open("pywt_mexh.json", "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
