#!/usr/bin/python3
"""Golden values for lib/eval/statistics (issue 19): the Welch t-test, Cohen's d, one-way ANOVA and
Tukey HSD computed by SciPy and statsmodels on fixed data sets, written once to
tests/data/eval/stats_golden.json, which tests/eval/statistics_golden_test.cpp compares with
(the test needs no Python). Regenerate with the command stored in the file:

    /usr/bin/python3 scripts/stats_golden.py > tests/data/eval/stats_golden.json

(Debian: python3-scipy, python3-statsmodels.) The data sets are stored in the file too, so the
test never depends on NumPy's random streams.
"""
import itertools
import json
import sys

import numpy as np
import scipy
import scipy.stats
import statsmodels
from statsmodels.stats.multicomp import pairwise_tukeyhsd
from statsmodels.stats.oneway import anova_oneway


def datasets():
    # Textbook sets (R's sleep and PlantGrowth), then random ones shaped like results tables:
    # 2-8 groups of 3-40 values, normal, skewed and heavy-tailed, some with a shifted group.
    yield "sleep", [[0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0],
                    [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4]]
    yield "plant_growth", [[4.17, 5.58, 5.18, 6.11, 4.50, 4.61, 5.17, 4.53, 5.33, 5.14],
                           [4.81, 4.17, 4.41, 3.59, 5.87, 3.83, 6.03, 4.89, 4.32, 4.69],
                           [6.31, 5.12, 5.54, 5.50, 5.37, 5.29, 4.92, 6.15, 5.80, 5.26]]
    rng = np.random.RandomState(20261221)
    shapes = ["normal", "lognormal", "student3"]
    for i in range(12):
        k = int(rng.randint(2, 9))
        shape = shapes[i % 3]
        groups = []
        for g in range(k):
            n = int(rng.randint(3, 41))
            if shape == "normal":
                x = rng.normal(loc=rng.uniform(-2, 10), scale=rng.uniform(0.1, 3), size=n)
            elif shape == "lognormal":
                x = rng.lognormal(mean=rng.uniform(-1, 1), sigma=rng.uniform(0.2, 1), size=n)
            else:
                x = rng.standard_t(3, size=n) * rng.uniform(0.5, 2) + rng.uniform(0, 3)
            groups.append([float(round(v, 6)) for v in x])
        yield f"random_{i}_{shape}_k{k}", groups


def welch(a, b):
    a, b = np.asarray(a), np.asarray(b)
    r = scipy.stats.ttest_ind(a, b, equal_var=False)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    diff = a.mean() - b.mean()
    half = scipy.stats.t.ppf(0.975, df) * np.sqrt(va + vb)
    return {"t": float(r.statistic), "p": float(r.pvalue), "df": float(df), "mean_difference": float(diff),
            "ci95": [float(diff - half), float(diff + half)]}


def cohens_d(a, b):
    a, b = np.asarray(a), np.asarray(b)
    pooled = np.sqrt(((len(a) - 1) * a.var(ddof=1) + (len(b) - 1) * b.var(ddof=1)) / (len(a) + len(b) - 2))
    return float((a.mean() - b.mean()) / pooled)


def main():
    out = {
        "command": "/usr/bin/python3 scripts/stats_golden.py > tests/data/eval/stats_golden.json",
        "versions": {"python": sys.version.split()[0], "numpy": np.__version__, "scipy": scipy.__version__,
                     "statsmodels": statsmodels.__version__},
        "notes": [
            "welch: scipy.stats.ttest_ind(equal_var=False) for t and p; df (Welch-Satterthwaite) and the CI "
            "(scipy.stats.t.ppf(0.975, df), good to ~1e-9 in SciPy 1.10) by NumPy.",
            "cohens_d: the pooled-sd formula in NumPy (n - 1 weighted).",
            "anova: scipy.stats.f_oneway (f, p) and statsmodels.stats.oneway.anova_oneway(use_var='equal') (f, p).",
            "tukey: scipy.stats.tukey_hsd (statistic = mean_a - mean_b, pvalue, confidence_interval(0.95)) per pair "
            "a < b; statsmodels pairwise_tukeyhsd (meandiff = mean_b - mean_a, p-adj, confint) whose p-values and "
            "intervals come from an interpolated studentized-range table (psturng/qsturng: ~1e-3, p clipped to "
            "[0.001, 0.9]).",
        ],
        "datasets": [],
    }
    for name, groups in datasets():
        entry = {"name": name, "groups": groups, "welch": [], "anova": {}, "tukey": []}
        for a, b in itertools.combinations(range(len(groups)), 2):
            w = welch(groups[a], groups[b])
            w.update({"a": a, "b": b, "cohens_d": cohens_d(groups[a], groups[b])})
            entry["welch"].append(w)
        f = scipy.stats.f_oneway(*groups)
        sm = anova_oneway([np.asarray(g) for g in groups], use_var="equal")
        entry["anova"] = {"f": float(f.statistic), "p": float(f.pvalue), "statsmodels_f": float(sm.statistic),
                          "statsmodels_p": float(sm.pvalue)}
        tk = scipy.stats.tukey_hsd(*groups)
        ci = tk.confidence_interval(0.95)
        values = np.concatenate([np.asarray(g) for g in groups])
        labels = np.concatenate([[i] * len(g) for i, g in enumerate(groups)])
        smt = pairwise_tukeyhsd(values, labels, alpha=0.05)
        sm_pairs = list(itertools.combinations(range(len(groups)), 2))  # statsmodels' order
        for idx, (a, b) in enumerate(sm_pairs):
            entry["tukey"].append({
                "a": a, "b": b, "mean_difference": float(tk.statistic[a, b]), "p": float(tk.pvalue[a, b]),
                "ci95": [float(ci.low[a, b]), float(ci.high[a, b])],
                "statsmodels_meandiff": float(smt.meandiffs[idx]), "statsmodels_p": float(smt.pvalues[idx]),
                "statsmodels_ci95": [float(smt.confint[idx][0]), float(smt.confint[idx][1])]})
        out["datasets"].append(entry)
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
