#!/usr/bin/env python3
"""Checks problems_check's answers (C++ through the installed libfop) against the Rust `fop`
command's on the same files, bit for bit: every number is parsed to a float and compared
by its bits (float.hex), so 0.0 and -0.0 differ; status names, steps and counts exactly.

    compare.py FOP_BINARY CXX_OUT.jsonl FILE...
"""
import json
import math
import os
import subprocess
import sys


def bits(x):
    return None if x is None else float(x).hex()


def same(a, b):
    """Equal as JSON values, floats by their bits."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if isinstance(a, float) or isinstance(b, float):
            return bits(a) == bits(b) and not (math.isnan(float(a)) or math.isnan(float(b)))
        return a == b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def rust(fop, command, path):
    # The C++ program solves one problem at a time; `fop solve` runs JSON Lines one problem
    # per SIMD lane unless told otherwise, with other bits (FMA): compare like with like.
    extra = ["--one-at-a-time"] if command == "solve" else []
    r = subprocess.run([fop, command, *extra, path], capture_output=True, text=True)
    if r.returncode not in (0, 1):
        sys.exit(f"compare.py: fop {command} {path} failed ({r.returncode}): {r.stderr}")
    return [json.loads(l) for l in r.stdout.splitlines() if l.strip()]


def main():
    fop, cxx_out, files = sys.argv[1], sys.argv[2], sys.argv[3:]
    cxx = {}
    for l in open(cxx_out):
        d = json.loads(l)
        cxx[(d["kind"], d["file"], d["line"])] = d
    fields = {
        "solve": ["status", "value", "lower_bound", "dual", "newton_steps", "forces",
                  "forces_global"],
        "closure": ["force_closure", "closure_measure", "closure_measure_lower", "fops",
                    "newton_steps"],
        "worst_case": ["status", "worst_case", "lower_bound", "vertex", "fops",
                       "newton_steps", "short_circuited"],
    }
    commands = {"solve": "solve", "closure": "closure", "worst_case": "worst-case"}
    checked, failures = 0, []
    for path in files:
        name = os.path.basename(path)
        for kind, command in commands.items():
            if kind == "closure" and "closure" not in name:
                continue
            if kind == "worst_case" and not any(
                k == "worst_case" and f == name for (k, f, _) in cxx
            ):
                continue
            for r in rust(fop, command, path):
                key = (kind, name, r["line"])
                c = cxx.get(key)
                if c is None:
                    failures.append(f"{key}: no C++ answer")
                    continue
                for f in fields[kind]:
                    if not same(r.get(f), c.get(f)):
                        failures.append(f"{key} {f}: Rust {r.get(f)!r} C++ {c.get(f)!r}")
                if kind == "closure" and r.get("failure"):
                    fr = r["failure"]
                    if fr["unit"] != c.get("failure_unit") or not same(
                        fr["certificate"], c.get("certificate")
                    ):
                        failures.append(f"{key} failure: Rust {fr!r} C++ {c!r}")
                if kind == "solve" and r["status"] == "infeasible":
                    if not same(r["dual"], c.get("certificate")):
                        failures.append(f"{key} certificate: Rust {r['dual']!r} C++ {c.get('certificate')!r}")
                checked += 1
    if checked != len(cxx):
        failures.append(f"{len(cxx)} C++ answers but {checked} Rust answers")
    for f in failures:
        print("MISMATCH", f)
    print(f"compare.py: {checked} answers, {checked - len(failures)} agree bit for bit")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
