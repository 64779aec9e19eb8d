"""How many real meshes `repair` makes usable: every mesh of ../shared/assets.

    python benchmarks/repair_corpus.py [--assets ../shared/assets]

"Usable" (the definition the libraries were compared by): the repair succeeds,
`check` finds no error in the result (closed, consistently wound, manifold,
outward), manifold3d accepts it, the surface moved at most 1 % of the
bounding-box diagonal and at most 1 % of the faces were dropped. Meshes that are
already clean count as usable without change. Prints the share of all meshes and
of the meshes that needed a repair, the reasons for refusals (first words of the
message, counted) and the time against reading the files, in the same run.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

from outlinebake.bake import discover_sources
from outlinebake.core.check import CheckOptions, check_mesh
from outlinebake.core.repair import repair_mesh
from outlinebake.errors import OutlinebakeError
from outlinebake.io import read_scene


def main() -> int:
    here = Path(__file__).resolve().parent
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--assets", type=Path, default=here.parent.parent / "shared" / "assets")
    args = ap.parse_args()
    if not args.assets.is_dir():
        print(f"no assets at {args.assets}", file=sys.stderr)
        return 2
    files = [p for p, _ in discover_sources([args.assets])[0]]
    t = time.perf_counter()
    scenes = [read_scene(f) for f in files]
    read_s = time.perf_counter() - t
    total = clean = usable = 0
    refused: collections.Counter = collections.Counter()
    t = time.perf_counter()
    for scene in scenes:
        for i, mesh in enumerate(scene.meshes):
            if not scene.nodes_of(i) or mesh.n_faces == 0:
                continue
            total += 1
            if check_mesh(mesh, CheckOptions()).is_closed:
                clean += 1
                usable += 1
                continue
            try:
                fixed, rep = repair_mesh(mesh)
            except OutlinebakeError as exc:
                text = str(exc).split(": ", 1)[-1]
                refused[" ".join(text.split()[:6])] += 1
                continue
            dropped = max(0, rep.faces_before - (rep.faces_after - rep.faces_added))
            ok = (
                check_mesh(fixed, CheckOptions()).is_closed
                and rep.manifold_accepted is not False
                and rep.hausdorff_relative <= 0.01
                and dropped <= 0.01 * rep.faces_before
            )
            usable += ok
            if not ok:
                refused["repaired but outside the usable limits"] += 1
    repair_s = time.perf_counter() - t
    print(f"{total} meshes in {len(files)} files; {clean} already clean")
    print(
        f"usable after repair: {usable} of {total} ({100 * usable / max(total, 1):.1f} %); "
        f"of those that needed it: {usable - clean} of {total - clean}"
    )
    print(
        f"time: repair + checks {repair_s:.1f} s, reading {read_s:.1f} s "
        f"({repair_s / max(read_s, 1e-9):.1f}x)"
    )
    print("not usable, by reason:")
    for reason, n in refused.most_common(12):
        print(f"  {n:4d}  {reason}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
