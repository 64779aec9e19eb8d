"""Check a broken mesh, repair it, and prove the repair: the library calls under the CLI.

A sphere with a hole punched into it is open (OB001). `repair_mesh` fills the
hole and passes the result through manifold3d; the repaired mesh checks clean,
keeps its single part, and moved by a tiny fraction of its size.

Run:  python examples/check_and_repair.py
"""

from __future__ import annotations

import trimesh

import outlinebake as ob


def holed_sphere() -> ob.Mesh:
    s = trimesh.creation.icosphere(subdivisions=3)
    keep = s.triangles_center[:, 2] < 0.95  # cut a cap off the top
    return ob.Mesh("holed_sphere", s.vertices, s.faces[keep])


def main() -> dict:
    mesh = holed_sphere()
    before = ob.check_mesh(mesh)
    codes = {f.code for f in before.findings}
    assert "OB001" in codes, codes

    fixed, report = ob.repair_mesh(mesh)
    after = ob.check_mesh(fixed)
    assert after.is_closed and not after.findings, after.findings
    assert after.stats["components"] == 1
    assert after.stats["volume"] > 0
    summary = report.to_dict()
    print(f"before: {sorted(codes)}; after: clean; faces {mesh.n_faces} -> {fixed.n_faces}")
    return summary


if __name__ == "__main__":
    main()
