#!/usr/bin/env python3
"""List Rust functions longer than N lines (outside tests/): crude, by indentation of the closing brace."""
import re, sys, pathlib
N = int(sys.argv[1]) if len(sys.argv) > 1 else 150
root = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else "crates")
pat = re.compile(r'^(\s*)(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)')
out = []
for f in root.rglob("*.rs"):
    if "/tests/" in str(f) or "/benches/" in str(f): continue
    lines = f.read_text().splitlines()
    in_test = False
    for i, l in enumerate(lines):
        if re.match(r'^\s*#\[cfg\(test\)\]', l): in_test = True
        m = pat.match(l)
        if not m or in_test: continue
        ind = m.group(1)
        if l.rstrip().endswith(";"): continue
        for j in range(i + 1, len(lines)):
            if lines[j] == ind + "}":
                n = j - i + 1
                if n > N: out.append((n, f"{f}:{i+1}", m.group(7)))
                break
for n, loc, name in sorted(out, reverse=True):
    print(f"{n:5d} {name:30s} {loc}")
print(f"{len(out)} functions over {N} lines", file=sys.stderr)
