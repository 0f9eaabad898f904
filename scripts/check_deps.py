#!/usr/bin/env python3
"""Fails when a workspace crate depends on something docs/ARCHITECTURE.md does not allow.

The allowed edges live in the table of docs/ARCHITECTURE.md (columns: crate | may depend on
(workspace) | must never pull in). This reads `cargo metadata`, walks each crate's full
normal-dependency closure, and reports every edge that breaks the table.

It also checks each crate's `rust-version` (the oldest Rust it claims to build with): no lower
than the highest `rust-version` any locked dependency of it declares, over its normal and build
dependencies, so the claim stays true as dependencies move.
"""
import json
import re
import subprocess
import sys
from pathlib import Path

root = Path(__file__).resolve().parent.parent
doc = (root / "docs" / "ARCHITECTURE.md").read_text()

rules = {}
for line in doc.splitlines():
    m = re.match(r"^\|\s*`(vti-[a-z-]+)`\s*\|([^|]*)\|([^|]*)\|", line)
    if not m:
        continue
    crate, allowed, forbidden = m.group(1), m.group(2), m.group(3)
    names = lambda s: set(re.findall(r"`([A-Za-z0-9_-]+)`", s))
    rules[crate] = (names(allowed), names(forbidden))

proc = subprocess.run(["cargo", "metadata", "--format-version", "1"], cwd=root, capture_output=True, text=True)
if proc.returncode != 0:
    print("dependency check: cargo metadata failed:\n" + proc.stderr)
    sys.exit(1)
meta = json.loads(proc.stdout)
packages = {p["id"]: p for p in meta["packages"]}
workspace = {packages[i]["name"] for i in meta["workspace_members"]}
nodes = {n["id"]: n for n in meta["resolve"]["nodes"]}
name_of = lambda pid: packages[pid]["name"]



def closure(start, kinds):
    """Every package `start` reaches over dependencies of `kinds` (None: normal, "build")."""
    seen, stack = set(), [start]
    while stack:
        pid = stack.pop()
        for dep in nodes[pid]["deps"]:
            if any(k["kind"] in kinds for k in dep["dep_kinds"]) and dep["pkg"] not in seen:
                seen.add(dep["pkg"])
                stack.append(dep["pkg"])
    return seen


errors = []
for crate in sorted(workspace):
    if crate not in rules:
        errors.append(f"{crate}: not listed in docs/ARCHITECTURE.md")
for crate, (allowed, forbidden) in sorted(rules.items()):
    ids = [pid for pid in nodes if name_of(pid) == crate and crate in workspace]
    if not ids:
        errors.append(f"docs/ARCHITECTURE.md lists {crate}, which is not a workspace member")
        continue
    start = ids[0]
    # Direct workspace edges (normal dependencies only).
    for dep in nodes[start]["deps"]:
        dname = name_of(dep["pkg"])
        if any(k["kind"] is None for k in dep["dep_kinds"]) and dname in workspace and dname not in allowed:
            errors.append(f"{crate} -> {dname}: not an allowed edge (allowed: {', '.join(sorted(allowed)) or 'none'})")
    # Transitive closure for forbidden crates.
    pulled = {name_of(p) for p in closure(start, (None,))}
    for bad in sorted(forbidden & pulled):
        errors.append(f"{crate} pulls in {bad}, which docs/ARCHITECTURE.md forbids for it")


def version(v):
    """A rust-version as (major, minor, patch); unset is the oldest."""
    parts = [int(x) for x in v.split(".")] if v else []
    return tuple(parts + [0] * (3 - len(parts)))


for crate in sorted(workspace):
    start = next(pid for pid in nodes if name_of(pid) == crate)
    seen = closure(start, (None, "build"))
    claimed = packages[start].get("rust_version")
    need = max(seen, key=lambda p: version(packages[p].get("rust_version")), default=None)
    if need is not None and version(packages[need].get("rust_version")) > version(claimed):
        dep = packages[need]
        errors.append(
            f"{crate}: rust-version {claimed or 'unset'}, but {dep['name']} {dep['version']} needs Rust {dep['rust_version']}"
        )

if errors:
    print("dependency check FAILED:", *errors, sep="\n  ")
    sys.exit(1)
print(f"dependency check: {len(rules)} crates follow docs/ARCHITECTURE.md, and their rust-versions cover their dependencies'")
