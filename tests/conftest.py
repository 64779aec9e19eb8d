"""Shared fixtures: named tiny shapes, the real assets beside the project, seeded randomness."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from outlinebake.core.mesh import Mesh

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT.parent / "shared" / "assets"
EXAMPLES = ROOT / "examples"

#: under CI (``.ci/run`` sets CI=true) a missing test tool fails its test, never skips it
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def unavailable(reason: str, fix: str) -> None:
    """A test tool is missing: fail under CI (what ``.ci/run`` installs must be
    there), else skip saying how to install it (``fix``)."""
    if IN_CI:
        pytest.fail(f"CI=true but {reason}: {fix}")
    pytest.skip(f"{reason}; {fix}")


@pytest.fixture(autouse=True)
def _numpy_strict():
    """Seeded randomness and floating-point errors as exceptions, in every test."""
    old = np.seterr(all="raise", under="ignore")  # underflow to 0 is harmless
    np.random.seed(12345)
    yield
    np.seterr(**old)


def asset(rel: str) -> Path:
    p = ASSETS / rel
    if not p.exists():
        pytest.skip(f"test asset {rel} is not available beside the project ({ASSETS})")
    return p


def cube_mesh(name: str = "cube", size: float = 1.0) -> Mesh:
    """Unit cube centred on the origin, 8 vertices, 12 outward triangles."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]) * size
    f = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],  # -x
            [4, 6, 7],
            [4, 7, 5],  # +x
            [0, 4, 5],
            [0, 5, 1],  # -y
            [2, 3, 7],
            [2, 7, 6],  # +y
            [0, 2, 6],
            [0, 6, 4],  # -z
            [1, 5, 7],
            [1, 7, 3],  # +z
        ]
    )
    return Mesh(name, v, f)


def tetra_mesh(name: str = "tetra") -> Mesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return Mesh(name, v, f)


def translate(x: float, y: float, z: float) -> np.ndarray:
    """4x4 translation (column vectors)."""
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def rot_z(deg: float) -> np.ndarray:
    """4x4 rotation about z by ``deg`` degrees (column vectors)."""
    a = np.radians(deg)
    r = np.eye(4)
    r[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    return r


@pytest.fixture
def cube() -> Mesh:
    return cube_mesh()


@pytest.fixture
def tetra() -> Mesh:
    return tetra_mesh()
