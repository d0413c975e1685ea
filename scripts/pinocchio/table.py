#!/usr/bin/env python3
"""The comparison table of run.sh: table.py OUT_DIR ARM_FILE.

Reads OUT_DIR/rtarm.jsonl (cargo bench lines, all arms) and
OUT_DIR/pinocchio-{native,baseline}.jsonl (bench.cpp lines), one line per
name and round, and prints the median and the minimum over rounds.
"""

import json
import sys
import tomllib
from statistics import median

out, arm_file = sys.argv[1], sys.argv[2]
with open(arm_file, "rb") as f:
    arm = tomllib.load(f)["arm"]["name"]


def rounds(name, keep=lambda r: True):
    by = {}
    with open(f"{out}/{name}") as f:
        for r in (json.loads(line) for line in f if line.strip()):
            if keep(r):
                by.setdefault(r["name"], []).append(r["ns_per_call"])
    return by


rt = rounds("rtarm.jsonl", lambda r: r["arm"] == arm)
pn = {v: rounds(f"pinocchio-{v}.jsonl") for v in ("native", "baseline")}
terms = [("τ", "inverse_dynamics", "rnea"), ("M(q)", "mass_matrix", "crba"),
         ("g(q)", "gravity", "computeGeneralizedGravity"), ("q̈ forward", "forward_dynamics", "aba")]
for stat in (median, min):
    print(f"\n{arm}, ns per call, {stat.__name__} over {len(pn['native']['rnea'])} rounds "
          "(each round: the bench's median of 11 runs)")
    print("| term (Pinocchio call) | Pinocchio -march=native | Pinocchio x86-64 | rtarm generic | rtarm customized "
          "| Pinocchio native ÷ rtarm generic | Pinocchio native ÷ rtarm customized |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for term, rt_name, pin_name in terms:
        p, b = stat(pn["native"][pin_name]), stat(pn["baseline"][pin_name])
        g, c = (stat(rt[k]) if k in rt else None for k in (f"{rt_name}/generic", f"{rt_name}/customized"))
        ns = lambda x: f"{x:.1f}" if x else "-"
        ratio = lambda x: f"{p / x:.2f}×" if x else "-"
        print(f"| {term} ({pin_name}) | {p:.1f} | {b:.1f} | {ns(g)} | {ns(c)} | {ratio(g)} | {ratio(c)} |")
