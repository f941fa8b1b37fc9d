"""Reads `kinogram-sim eval` JSON on stdin; prints one row of boundary scores:
F1@0.1s, chance@0.1s, F1@0.3s, chance@0.3s, predicted, true, PCK."""
import json
import sys

e = json.load(sys.stdin)
b = e["boundaries"]
a, c = b["at_0_1s"], b["at_0_3s"]
fmt = lambda v: "-" if v is None else "%.3f" % v
pck = e["pose"]["pck"]
print(fmt(a["f1"]), fmt(a["chance_f1"]), fmt(c["f1"]), fmt(c["chance_f1"]), b["n_pred"], b["n_true"], fmt(pck))
