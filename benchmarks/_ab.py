"""What the A/B benchmarks share (render_ab.py, outline_ab.py): the example scenes,
issue 16's ratio, and frames of two renderers alternating on one view."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: what both renderers draw in every timed frame
OUTPUTS = ("masked_ao", "full_ao")


def example_scenes() -> list[str]:
    """The example scenes, the default of ``--scenes``."""
    return [str(p) for p in sorted((ROOT / "examples" / "scenes").glob("*.glb"))]


def work(frame) -> float:
    """Seconds of the masked path: count + classify + masked AO + masked blur."""
    s = frame.pass_seconds
    return s("count") + s("classify") + s("masked_ao") + s("blur_masked")


def ratio(frame) -> float:
    """Issue 16's ratio: the masked path over full AO + full blur, of one frame."""
    s = frame.pass_seconds
    return work(frame) / (s("full_ao") + s("blur_full"))


def alternate(renderers: dict, camera, repeat: int) -> dict[str, list]:
    """``repeat`` timed frames of each renderer on ``camera`` after two untimed ones,
    alternating between them and which goes first, so that both see the same load."""
    for r in renderers.values():
        for _ in range(2):
            r.render(camera, outputs=OUTPUTS, read=False)
    names = list(renderers)
    frames: dict[str, list] = {k: [] for k in names}
    for k in range(repeat):
        for name in names if k % 2 == 0 else names[::-1]:
            frames[name].append(renderers[name].render(camera, outputs=OUTPUTS, read=False))
    return frames
