#!/usr/bin/env python3
"""Executed floating-point arithmetic inside `Solver::solve_inner`, from a callgrind profile
taken with `--dump-instr=yes --toggle-collect=*solve_inner*`: every executed instruction is
classified by its mnemonic in the binary's disassembly (objdump), so the counts are exact.

    flops-solve.py PROFILE BINARY SOLVES [ITERATIONS]

BINARY is the profiled `fop`, best the `profiling` build (release code with debug info):
`cargo build --profile profiling -p fop-cli` writes target/profiling/fop.

Prints per solve (and per iteration when ITERATIONS, the mean iteration count, is given):
all instructions, floating-point arithmetic instructions, and the flops they perform
(packed ymm = 4 lanes, xmm = 2, scalar = 1; a fused multiply-add counts 2). Lanes of a
partly filled chunk of contacts are counted as executed, so "flops" is the arithmetic the
machine did, not only the useful part.
"""
import collections
import re
import subprocess
import sys

profile, binary, solves = sys.argv[1], sys.argv[2], float(sys.argv[3])
iterations = float(sys.argv[4]) if len(sys.argv) > 4 else None

# Executed count per instruction address. A cost line is "ADDR [LINE] COUNT" (the header's
# `positions:` says whether LINE is there), ADDR absolute (0x…) or relative to the last
# (+N, -N, *); a line after "calls=" is the call's inclusive cost and is skipped.
counts = collections.Counter()
addr = 0
skip = False
positions = 1
for line in open(profile):
    if line.startswith("positions:"):
        positions = len(line.split()) - 1
        continue
    if line.startswith("calls="):
        skip = True
        continue
    fields = line.split()
    if len(fields) != positions + 1 or not re.match(r"^(0x[0-9a-f]+|[+-]\d+|\*)$", fields[0]):
        continue
    a = fields[0]
    if a.startswith("0x"):
        addr = int(a, 16)
    elif a[0] in "+-":
        addr += int(a)
    if skip:
        skip = False
        continue
    counts[addr] += int(fields[-1])

# Mnemonic per address.
mnemonic = {}
dump = subprocess.run(
    ["objdump", "-d", "--no-show-raw-insn", binary], capture_output=True, text=True, check=True
).stdout
for line in dump.split("\n"):
    m = re.match(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
    if m:
        mnemonic[int(m.group(1), 16)] = (m.group(2), m.group(3))

ARITH = re.compile(
    r"^v?(add|sub|mul|div|sqrt|min|max|fn?madd\d*|fn?msub\d*|fmaddsub\d*|fmsubadd\d*)(p|s)d$"
)
total = sum(counts.values())
arith = 0
flops = 0
kinds = collections.Counter()
for a, c in counts.items():
    op, args = mnemonic.get(a, ("?", ""))
    m = ARITH.match(op)
    if not m:
        continue
    if m.group(2) == "p":
        lanes = 4 if "ymm" in args else 8 if "zmm" in args else 2
    else:
        lanes = 1
    per = 2 if "madd" in m.group(1) or "msub" in m.group(1) else 1
    arith += c
    flops += c * lanes * per
    kinds[f"{m.group(1)}{m.group(2)}d x{lanes}"] += c


def show(label, div):
    print(
        f"{label}: {total / div / 1e3:.1f} k instructions, {arith / div / 1e3:.1f} k of them "
        f"floating-point arithmetic, {flops / div / 1e3:.1f} k flops "
        f"({flops / total:.2f} flops per instruction)"
    )


show("per solve", solves)
if iterations:
    show("per iteration", solves * iterations)
print("arithmetic instructions by kind, per solve:")
for k, c in kinds.most_common(12):
    print(f"  {c / solves:8.0f}  {k}")
