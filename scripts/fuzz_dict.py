#!/usr/bin/env python3
"""Write the libFuzzer dictionaries of the YAML fuzz targets, from what the project declares, so
that no key is written down a second time:
  pipeline.dict  type ids, parameter and port names and choices of this build's plugins
                 (`safeland plugins --json`), and the loader's own keys (as `safeland validate`
                 lists them as allowed for an unknown key);
  scenario.dict  every key the shipped scenarios (configs/scenarios/*.yaml) use.
Usage: fuzz_dict.py --safeland BIN --out DIR/pipeline.dict   (scenario.dict is written beside it)"""
import argparse
import json
import pathlib
import re
import subprocess
import tempfile

ap = argparse.ArgumentParser()
ap.add_argument("--safeland", required=True)
ap.add_argument("--out", required=True)
args = ap.parse_args()
root = pathlib.Path(__file__).resolve().parent.parent


def entry(word):
    return '"' + word.replace("\\", "\\\\").replace('"', '\\"') + '"'


def allowed_keys(yaml_text):
    """The keys `safeland validate` names as allowed next to an unknown one."""
    with tempfile.NamedTemporaryFile("w", suffix=".yaml") as f:
        f.write(yaml_text)
        f.flush()
        r = subprocess.run([args.safeland, "validate", f.name], capture_output=True, text=True)
    m = re.search(r"\(allowed: ([^)]*)\)", r.stderr)
    if not m:
        raise SystemExit(f"fuzz_dict.py: no list of allowed keys in: {r.stderr}")
    return [k.strip() for k in m.group(1).split(",")]


words = set(allowed_keys("zz_unknown_key: 1\n"))
words |= set(allowed_keys("schema_version: 1\nstages: {a: {zz_unknown_key: 1}}\n"))
plugins = json.loads(subprocess.run([args.safeland, "plugins", "--json"], capture_output=True, text=True, check=True).stdout)
for p in plugins:
    words.add(p["type_id"])
    for port in p.get("inputs", []) + p.get("outputs", []):
        words.add(port["name"])
    for par in p.get("params", []):
        words.add(par["name"])
        words.update(c for c in par.get("choices", []) if c)
out = pathlib.Path(args.out)
out.parent.mkdir(parents=True, exist_ok=True)
out.write_text("".join(f"{entry(w)}\n" for w in sorted(words) if w))

scenario_words = set()
for f in sorted((root / "configs" / "scenarios").glob("*.yaml")):
    scenario_words.update(re.findall(r"^[\s-]*([A-Za-z_][A-Za-z0-9_]*):", f.read_text(), re.M))
(out.parent / "scenario.dict").write_text("".join(f"{entry(w)}\n" for w in sorted(scenario_words)))
print(f"fuzz_dict.py: {len(words)} pipeline words, {len(scenario_words)} scenario words in {out.parent}")
