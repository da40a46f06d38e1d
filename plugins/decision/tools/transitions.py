#!/usr/bin/env python3
"""Print the state transitions of a decision stream from a jsonl run log (frames.jsonl).

    python3 plugins/decision/tools/transitions.py out/frames.jsonl [mission.decision]
"""
import json
import sys

path = sys.argv[1]
stream = sys.argv[2] if len(sys.argv) > 2 else "mission.decision"
last = None
for line in open(path):
    rec = json.loads(line)
    s = rec["streams"].get(stream)
    if not s or not s.get("valid"):
        continue
    d = s["value"]
    frame = next((v["value"] for k, v in rec["streams"].items() if v.get("type") == "frame" and v.get("valid")), None)
    pos = frame["vehicle"]["position_m"] if frame else {"x": 0, "y": 0, "z": 0}
    if d["state"] != last:
        print("%6d t=%6.1f (%6.1f,%6.1f,%5.1f) %-9s %s" % (rec["sequence"], frame["time_s"] if frame else 0, pos["x"], pos["y"], pos["z"], d["state"], d["reason"][:200]))
        last = d["state"]
