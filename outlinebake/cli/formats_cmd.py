"""``outlinebake formats``: the file formats outlinebake reads and writes."""

from __future__ import annotations

import argparse
import json

from ..io.registry import formats


def register(sub) -> None:
    p = sub.add_parser(
        "formats",
        help="list the readable and writable file formats",
        description="List the mesh formats outlinebake reads and writes, "
        "by suffix.\n\nexample:\n  outlinebake formats --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    rows = [
        {
            "name": f.name,
            "suffixes": [s.lstrip(".") for s in f.suffixes],
            "read": f.reader is not None,
            "write": f.writer is not None,
            "description": f.description,
        }
        for f in formats()
    ]
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            mode = ("r" if r["read"] else "-") + ("w" if r["write"] else "-")
            print(f"{r['name']:<6} {mode}  {', '.join(r['suffixes']):<22} {r['description']}")
    return 0
