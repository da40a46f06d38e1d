#!/usr/bin/env python3
"""Print the Markdown parameter tables of the decision plugins from `safeland plugins --json`.

    safeland plugins --json | python3 plugins/decision/tools/param_tables.py
"""
import json
import sys

SHARED = None
types = [t for t in json.load(sys.stdin) if t["type_id"].startswith("safeland.decision.")]
by_id = {t["type_id"]: t for t in types}
names = [set(p["name"] for p in t["params"]) for t in types]
shared = set.intersection(*names) if names else set()


def fmt_range(p):
    if p["choices"]:
        return " \\| ".join(p["choices"])
    lo, hi = p["min"], p["max"]
    if lo is None and hi is None:
        return ""
    g = lambda v: ("%g" % v) if v is not None else ""
    return "%s .. %s" % (g(lo), g(hi))


def table(params):
    out = ["| name | type | default | range | unit | doc |", "|---|---|---|---|---|---|"]
    for p in params:
        out.append("| `%s` | %s | %s | %s | %s | %s |" % (p["name"], p["type"], p["default"], fmt_range(p), p["unit"], p["doc"]))
    return "\n".join(out)


first = types[0]
print("### Mission parameters (all three plugins)\n")
print(table([p for p in first["params"] if p["name"] in shared]))
for t in types:
    print("\n### `%s`\n" % t["type_id"])
    print(t["summary"] + "\n")
    print(table([p for p in t["params"] if p["name"] not in shared]))
