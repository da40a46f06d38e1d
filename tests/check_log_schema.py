#!/usr/bin/python3
"""Validate a run's frames.jsonl and summary.json against docs/log-schema.json and docs/summary-schema.json.

usage: check_log_schema.py RUN_DIR DOCS_DIR [--expect-type TYPE ...]
Exits 1 naming the line and the failing path when a record does not match.
"""
import json
import sys

import jsonschema


def main():
    run_dir, docs_dir = sys.argv[1], sys.argv[2]
    expected = set(sys.argv[sys.argv.index("--expect-type") + 1:]) if "--expect-type" in sys.argv else set()
    line_schema = json.load(open(f"{docs_dir}/log-schema.json"))
    summary_schema = json.load(open(f"{docs_dir}/summary-schema.json"))
    line_validator = jsonschema.Draft7Validator(line_schema)
    seen_valid_types = set()
    lines = 0
    with open(f"{run_dir}/frames.jsonl") as frames:
        for number, line in enumerate(frames, 1):
            record = json.loads(line)
            errors = sorted(line_validator.iter_errors(record), key=lambda e: list(e.absolute_path))
            if errors:
                e = errors[0]
                print(f"frames.jsonl line {number}: {'/'.join(map(str, e.absolute_path))}: {e.message}")
                return 1
            seen_valid_types.update(s["type"] for s in record["streams"].values() if s["valid"])
            lines += 1
    summary = json.load(open(f"{run_dir}/summary.json"))
    jsonschema.validate(summary, summary_schema)
    if summary["frames"] != lines:
        print(f"summary.json says {summary['frames']} frames, frames.jsonl has {lines} lines")
        return 1
    if lines == 0:
        print("frames.jsonl is empty")
        return 1
    missing = expected - seen_valid_types
    if missing:
        print(f"no valid value of stream type(s) {sorted(missing)} was logged: the check would not cover them")
        return 1
    print(f"{lines} lines and summary.json match the schema; stream types seen: {sorted(seen_valid_types)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
