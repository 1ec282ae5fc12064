"""SALib's sobol.analyze on hhra's design outputs (cargo xtask salib-check).

Reads DIR/meta.json, x.bin (rows x inputs, the design's parameter values), y.bin (rows x
columns, the outputs: phi2 at every output time, then the metrics) and hhra's S1 and ST
(columns x factors: the inputs, then the groups), all little-endian float64. For every
output column it runs SALib.analyze.sobol.analyze (calc_second_order=False) on the
individual problem (A, AB_1..AB_k, B) and on the grouped one (A, the AB of each group
and of every other parameter alone, in SALib's order of group names, B), and fails
unless every S1 and ST agrees with hhra's to meta["agreement"]. Columns without variance
(phi2 at t = 0) are skipped: SALib returns 0 there, hhra NaN.
"""

import json
import sys
import warnings

import numpy as np
from SALib.analyze import sobol

d = sys.argv[1]
meta = json.load(open(f"{d}/meta.json"))
n, cols, names, groups = meta["base"], meta["columns"], meta["names"], meta["groups"]
k, slots, factors = len(names), meta["slots"], meta["factors"]
x = np.fromfile(f"{d}/x.bin", dtype="<f8").reshape(n * slots, k)
y = np.fromfile(f"{d}/y.bin", dtype="<f8").reshape(n * slots, cols)
s1 = np.fromfile(f"{d}/hhra_s1.bin", dtype="<f8").reshape(cols, factors)
st = np.fromfile(f"{d}/hhra_st.bin", dtype="<f8").reshape(cols, factors)

# the design: AB_i is A with column i from B, every other column A's
xs = x.reshape(n, slots, k)
a, b = xs[:, 0, :], xs[:, -1, :]
for i in range(k):
    expect = a.copy()
    expect[:, i] = b[:, i]
    assert np.array_equal(xs[:, 1 + i, :], expect), f"AB_{names[i]} is not A with its column from B"
assert np.all(a != b), "A and B share a value"

# the grouped problem: SALib's groups are a name per parameter
group_of = {}
for g in groups:
    for m in g:
        group_of[m] = "+".join(g)
labels = [group_of.get(p, p) for p in names]
order = list(dict.fromkeys(labels))  # SALib's order: first appearance
slot_of = {p: 1 + i for i, p in enumerate(names)}
for gi, g in enumerate(groups):
    slot_of["+".join(g)] = k + 1 + gi
grouped_slots = [0] + [slot_of[name] for name in order] + [slots - 1]
group_pos = {"+".join(g): k + gi for gi, g in enumerate(groups)}

individual = {"num_vars": k, "names": names, "bounds": [[0, 1]] * k}
grouped = dict(individual, groups=labels)
worst = 0.0
checked = 0
ys = y.reshape(n, slots, cols)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    for c in range(cols):
        if not np.isfinite(s1[c, 0]):
            assert np.ptp(ys[:, [0, -1], c]) == 0.0, f"column {c}: hhra NaN where the output varies"
            continue
        yi = np.concatenate([ys[:, : k + 1, c], ys[:, -1:, c]], axis=1).ravel()
        r = sobol.analyze(individual, yi, calc_second_order=False, num_resamples=2, seed=1)
        worst = max(worst, np.max(np.abs(r["S1"] - s1[c, :k])), np.max(np.abs(r["ST"] - st[c, :k])))
        if groups:
            yg = ys[:, grouped_slots, c].ravel()
            rg = sobol.analyze(grouped, yg, calc_second_order=False, num_resamples=2, seed=1)
            for name, pos in group_pos.items():
                j = order.index(name)
                worst = max(worst, abs(rg["S1"][j] - s1[c, pos]), abs(rg["ST"][j] - st[c, pos]))
        checked += 1
print(f"SALib {sobol.__name__}: {checked} output columns, {k} parameters and {len(groups)} groups; largest |hhra - SALib| over S1 and ST = {worst:.2e} (bar {meta['agreement']:.0e})")
if not worst <= meta["agreement"]:
    sys.exit(f"hhra and SALib differ by {worst:.3e}")
