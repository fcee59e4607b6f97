#!/usr/bin/env python3
"""Cross-check of detect::pod_model (MIL-HDBK-1823A POD models) against independent fits.

Reads the JSON written by `cargo run --release --example pod_model_check -- OUT.json`
(data + the Rust fits) and refits the same data:

* hit/miss: statsmodels GLM, family Binomial with the Logit or Probit link, on a or ln a
  (IRLS to a parameter tolerance of 1e-13). Compared to 1e-6 relative: intercept, slope,
  their covariance (statsmodels' cov_params: the inverse expected information), the
  deviance, a50, a90, and a90/95 recomputed here from the profile likelihood with
  statsmodels itself (a one-regressor GLM with offset F^-1(0.9), no intercept, regressor
  x - x90, root of 2(llf - llf_profile) = z_0.95^2 by brentq); and which model has the
  smallest deviance.
* signal response (a-hat vs a): the censored-normal (Tobit) likelihood written out here and
  maximised by scipy.optimize's BFGS in (b0, b1, ln sigma) and polished by three Newton
  steps on central-difference derivatives;
  covariance = inverse of a central-difference Hessian in (b0, b1, sigma); a50, a90 from the
  handbook's mu = (ln a_dec - b0)/b1, sigma_p = sigma/b1, and a90/95 from the delta method
  on that Hessian's covariance. Coefficients, a50 and a90 to 1e-6 relative; the covariance
  and a90/95 (finite differences) to 1e-4.

With `--run DIR` it does the same on a results folder of `driveby run` (issue 12): every
(variability, noise level, speed, location, detector) group of DIR/pod_model.parquet is
refitted from the engine's own DIR/realisations.parquet (sizes = damage levels > 0 of the
group, hits = `detected` / `detected_scan`, a-hat = `di` / `di_scan`), with the same
comparisons; at least one hit/miss fit must have been compared.

Exit status 0 when everything agrees, 1 with a list of the mismatches otherwise.
Needs numpy, scipy and statsmodels (tested with statsmodels 0.15.0, scipy 1.17.1).
"""
import json
import math
import sys

import numpy as np
import statsmodels.api as sm
from scipy import optimize, special, stats

REL = 1e-6
REL_FD = 1e-4
Z95 = stats.norm.ppf(0.95)
Z90 = stats.norm.ppf(0.90)

failures = []


def check(what, got, want, rel=REL, scale=None):
    """|got - want| <= rel * (scale or |want|)."""
    ref = abs(want) if scale is None else scale
    tol = rel * max(ref, 1e-300)
    ok = abs(got - want) <= tol
    status = "ok  " if ok else "FAIL"
    print(f"{status} {what}: rust {got:.15g}, independent {want:.15g}, "
          f"difference {abs(got - want):.3g}, tolerance {tol:.3g}")
    if not ok:
        failures.append(what)


def transform(scale, a):
    return np.log(a) if scale == "log" else np.asarray(a, dtype=float)


def inverse(scale, x):
    return math.exp(x) if scale == "log" else x


def glm_link(name):
    return sm.families.links.Logit() if name == "logit" else sm.families.links.Probit()


def quantile(link, p):
    return math.log(p / (1 - p)) if link == "logit" else stats.norm.ppf(p)


def fit_glm(y, exog, link, offset=None):
    model = sm.GLM(y, exog, family=sm.families.Binomial(link=glm_link(link)), offset=offset)
    return model.fit(tol=1e-13, tol_criterion="params", maxiter=1000)


def hit_miss(data):
    a = np.asarray(data["sizes"], dtype=float)
    y = np.asarray(data["hits"], dtype=float)
    deviances = {}
    for fit in data["hit_miss"]["fits"]:
        link, scale = fit["link"], fit["scale"]
        name = f"hit/miss {link}/{scale}"
        if "error" in fit:
            print(f"skip {name}: {fit['error']}")
            continue
        x = transform(scale, a)
        res = fit_glm(y, sm.add_constant(x), link)
        b0, b1 = res.params
        cov = np.asarray(res.cov_params())
        check(f"{name} intercept", fit["intercept"], b0)
        check(f"{name} slope", fit["slope"], b1)
        for r in range(2):
            for c in range(2):
                check(f"{name} cov[{r}][{c}]", fit["covariance"][r][c], cov[r, c],
                      scale=math.sqrt(cov[r, r] * cov[c, c]))
        check(f"{name} deviance", fit["deviance"], res.deviance)
        check(f"{name} log-likelihood", fit["log_likelihood"], res.llf)
        deviances[(link, scale)] = res.deviance
        if b1 <= 0:
            continue
        q = quantile(link, 0.9)
        x90 = (q - b0) / b1
        check(f"{name} a50", fit["a50"], inverse(scale, -b0 / b1))
        check(f"{name} a90", fit["a90"], inverse(scale, x90))

        # a90/95: the largest x90 in {2(llf - llf(b)) <= z95^2}, by the profile likelihood:
        # for a trial x90 = t, b0 = q - b1 t, so eta = q + b1 (x - t): offset q, regressor x - t.
        c = Z95 ** 2

        def excess(t):
            prof = fit_glm(y, (x - t)[:, None], link, offset=np.full_like(x, q))
            return 2 * (res.llf - prof.llf) - c

        step = max(math.sqrt(cov[1, 1]) / abs(b1) * (1 + abs(x90)), 1e-3)
        hi = x90 + step
        while excess(hi) < 0:
            step *= 2
            hi = x90 + step
            if step > 1e6:
                raise SystemExit(f"{name}: no bracket for a90/95")
        t = optimize.brentq(excess, x90, hi, xtol=1e-14, rtol=1e-14, maxiter=500)
        if fit["a90_95"] is None:
            print(f"FAIL {name} a90/95: rust has none ({fit['limitation']}), statsmodels {inverse(scale, t)}")
            failures.append(f"{name} a90/95")
        else:
            check(f"{name} a90/95", fit["a90_95"], inverse(scale, t))
    best = min(deviances, key=deviances.get)
    want = data["hit_miss"]["best"]
    ok = (want["link"], want["scale"]) == best
    print(f"{'ok  ' if ok else 'FAIL'} best by deviance: rust {want['link']}/{want['scale']}, "
          f"independent {best[0]}/{best[1]}")
    if not ok:
        failures.append("best hit/miss model")


def signal_response(data):
    sr = data["signal_response"]
    assert sr["size_scale"] == "log" and sr["response_scale"] == "log"
    a = np.asarray(data["sizes"], dtype=float)
    di = np.asarray(data["di"], dtype=float)
    floor, sat, dec = sr["floor"], sr["saturation"], sr["decision"]
    x = np.log(a)
    below = di <= floor
    above = di >= sat
    exact = ~(below | above)
    y = np.where(exact, np.log(np.where(exact, di, 1.0)), 0.0)
    check("a-hat censored below (count)", sr["censored_below"], int(below.sum()), rel=0, scale=1)
    check("a-hat censored above (count)", sr["censored_above"], int(above.sum()), rel=0, scale=1)

    half_ln_2pi = 0.5 * math.log(2 * math.pi)
    ln_floor, ln_sat = math.log(floor), math.log(sat)
    x_exact, y_exact, x_below, x_above = x[exact], y[exact], x[below], x[above]

    def loglik(b0, b1, s):
        r = (y_exact - b0 - b1 * x_exact) / s
        l_exact = np.sum(-0.5 * r * r) - r.size * (math.log(s) + half_ln_2pi)
        l_below = special.log_ndtr((ln_floor - b0 - b1 * x_below) / s).sum()
        l_above = special.log_ndtr((b0 + b1 * x_above - ln_sat) / s).sum()
        return l_exact + l_below + l_above

    nll = lambda t: -loglik(t[0], t[1], math.exp(t[2]))
    ols = np.polyfit(x[exact], y[exact], 1)
    start = np.array([ols[1], ols[0], math.log(np.std(y[exact] - np.polyval(ols, x[exact])))])
    r = optimize.minimize(nll, start, method="BFGS", options={"gtol": 1e-10, "maxiter": 10000})
    f = lambda t: loglik(t[0], t[1], t[2])

    def information(theta):
        """-Hessian of loglik in (b0, b1, sigma) by central differences."""
        info = np.zeros((3, 3))
        for i in range(3):
            for j in range(3):
                hi_, hj = 1e-4 * (1 + abs(theta[i])), 1e-4 * (1 + abs(theta[j]))

                def at(di_, dj):
                    t = theta.copy()
                    t[i] += di_
                    t[j] += dj
                    return f(t)

                info[i, j] = -(at(hi_, hj) - at(hi_, -hj) - at(-hi_, hj) + at(-hi_, -hj)) / (4 * hi_ * hj)
        return info

    def gradient(theta):
        g = np.zeros(3)
        for i in range(3):
            h = 1e-6 * (1 + abs(theta[i]))
            e = np.zeros(3)
            e[i] = h
            g[i] = (f(theta + e) - f(theta - e)) / (2 * h)
        return g

    # Polish the optimiser's answer with Newton steps on the finite-difference derivatives.
    theta = np.array([r.x[0], r.x[1], math.exp(r.x[2])])
    for _ in range(3):
        theta = theta + np.linalg.solve(information(theta), gradient(theta))
    b0, b1, s = theta
    check("a-hat intercept", sr["intercept"], b0)
    check("a-hat slope", sr["slope"], b1)
    check("a-hat sigma", sr["sigma"], s)
    check("a-hat log-likelihood", sr["log_likelihood"], loglik(b0, b1, s), rel=1e-12)
    info = information(theta)
    cov = np.linalg.inv(info)
    for i in range(3):
        for j in range(3):
            check(f"a-hat cov[{i}][{j}]", sr["covariance"][i][j], cov[i, j], rel=REL_FD,
                  scale=math.sqrt(cov[i, i] * cov[j, j]))

    mu = (math.log(dec) - b0) / b1
    sp = s / b1
    check("a-hat a50", sr["a50"], math.exp(mu))
    check("a-hat a90", sr["a90"], math.exp(mu + Z90 * sp))
    jac = np.array([[-1 / b1, -mu / b1, 0.0], [0.0, -sp / b1, 1 / b1]])
    v = jac @ cov @ jac.T

    # a90/95: where Phi(z - z95 se(z)) = 0.9, z = (x - mu)/sp, solved by brentq.
    def lower_excess(z):
        se = math.sqrt((v[0, 0] + 2 * z * v[0, 1] + z * z * v[1, 1]) / sp ** 2)
        return z - Z95 * se - Z90

    z = optimize.brentq(lower_excess, Z90, Z90 + 50, xtol=1e-14)
    check("a-hat a90/95", sr["a90_95"], math.exp(mu + sp * z), rel=REL_FD)


def run_dir(d):
    """The `--run DIR` mode (module docs)."""
    import pyarrow.parquet as pq
    from pathlib import Path

    d = Path(d)
    real = pq.read_table(d / "realisations.parquet").to_pylist()
    models = pq.read_table(d / "pod_model.parquet").to_pylist()
    groups = {}
    for m in models:
        key = (m["variability"], m["noise_level"], m["speed_kmh"], m["location_index"],
               m["detector"])
        groups.setdefault(key, []).append(m)
    compared = 0
    for key, ms in sorted(groups.items()):
        var, eps, v, loc, det = key
        print(f"--- {var}, noise {eps}, {v} km/h, location {loc}, detector {det}")
        rs = [r for r in real if (r["variability"], r["noise_level"], r["speed_kmh"],
                                  r["location_index"]) == (var, eps, v, loc)
              and r["damage_level"] > 0]
        hit, di = ("detected", "di") if det == "cwt" else ("detected_scan", "di_scan")
        data = {"sizes": [r["damage_level"] for r in rs],
                "hits": [bool(r[hit]) for r in rs],
                "di": [r[di] for r in rs]}
        check(f"{key} observations", ms[0]["observations"], len(rs), rel=0, scale=1)
        fits, best = [], None
        for m in ms:
            if m["model"] != "hit_miss" or not m["link"]:
                continue
            if m["intercept"] is None:
                fits.append({"link": m["link"], "scale": m["size_scale"], "error": m["note"]})
                continue
            fit = {"link": m["link"], "scale": m["size_scale"], "intercept": m["intercept"],
                   "slope": m["slope"],
                   "covariance": [[m["cov_00"], m["cov_01"]], [m["cov_01"], m["cov_11"]]],
                   "deviance": m["deviance"], "log_likelihood": m["log_likelihood"],
                   "a50": m["a50"], "a90": m["a90"], "a90_95": m["a90_95"],
                   "limitation": m["note"]}
            fits.append(fit)
            if m["chosen"]:
                best = fit
        if best is not None:
            data["hit_miss"] = {"fits": fits, "best": best}
            hit_miss(data)
            compared += 1
        else:
            print(f"skip hit/miss: {[m['note'] for m in ms if m['model'] == 'hit_miss']}")
        for m in ms:
            if m["model"] == "signal_response" and m["intercept"] is not None:
                data["signal_response"] = {
                    "size_scale": m["size_scale"], "response_scale": m["response_scale"],
                    "floor": m["floor"], "saturation": math.inf, "decision": m["decision"],
                    "censored_below": m["censored_below"],
                    "censored_above": m["censored_above"],
                    "intercept": m["intercept"], "slope": m["slope"], "sigma": m["sigma"],
                    "log_likelihood": m["log_likelihood"],
                    "covariance": [[m["cov_00"], m["cov_01"], m["cov_02"]],
                                   [m["cov_01"], m["cov_11"], m["cov_12"]],
                                   [m["cov_02"], m["cov_12"], m["cov_22"]]],
                    "a50": m["a50"], "a90": m["a90"], "a90_95": m["a90_95"]}
                signal_response(data)
    if compared == 0:
        failures.append("no hit/miss fit in the run to compare")
    return compared


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--run":
        n = run_dir(sys.argv[2])
        if failures:
            print(f"{len(failures)} mismatches: {', '.join(failures)}")
            return 1
        print(f"all pod_model values of {n} hit/miss groups agree with statsmodels / scipy")
        return 0
    if len(sys.argv) != 2:
        raise SystemExit("usage: check_pod_model.py POD_MODEL_CHECK.json | --run DIR")
    with open(sys.argv[1]) as fh:
        data = json.load(fh)
    print(data["provenance"])
    hit_miss(data)
    signal_response(data)
    if failures:
        print(f"{len(failures)} mismatches: {', '.join(failures)}")
        return 1
    print("all pod_model values agree with statsmodels / scipy")
    return 0


if __name__ == "__main__":
    sys.exit(main())
