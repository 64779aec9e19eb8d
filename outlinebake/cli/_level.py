"""Scenes made of several files or folders (levels) for `verify`, `preview` and `bench`.

One file is read as it always was; several files, or a folder (recursively,
whatever ``bake`` would bake there), are one scene: a level
(:func:`~outlinebake.io.level.read_level`). Its outlines are baked in memory,
or come from a bake output folder (``--outlines build/level``: the side-cars
mirrored under it, ``NAME.outline.glb`` per source) or from one side-car.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

from ..core.mesh import Scene
from ..errors import InputError

log = logging.getLogger("outlinebake.level")


def is_level(inputs: Sequence[str | Path]) -> bool:
    """Several inputs, or one folder (or glob): a level. One file: a scene as before."""
    return len(inputs) != 1 or not Path(inputs[0]).is_file()


def level_sources(inputs: Sequence[str | Path]) -> list[tuple[Path, Path]]:
    """The ``(file, base)`` pairs of a level, as ``bake`` finds them; an input that
    gives no file is an error (a typo must not shrink the level silently)."""
    from ..bake import discover_sources

    pairs, problems = discover_sources(inputs)
    if problems:
        raise InputError("; ".join(f"{p.source}: {p.error}" for p in problems))
    if not pairs:
        raise InputError(f"{', '.join(str(i) for i in inputs)}: no mesh files found")
    return pairs


def display_path(inputs: Sequence[str | Path]) -> Path:
    """What stands for the inputs in messages and titles: the one input, else their
    common folder."""
    import os

    if len(inputs) == 1:
        return Path(inputs[0])
    try:
        return Path(os.path.commonpath([str(Path(i).resolve()) for i in inputs]))
    except ValueError:
        return Path(inputs[0])


def level_root(pairs: Sequence[tuple[Path, Path]]) -> Path:
    """The folder a level's node paths are relative to: the common folder of the bases
    (files named one by one have their own folder as base)."""
    import os

    try:
        return Path(os.path.commonpath([str(b.resolve()) for _, b in pairs]))
    except ValueError:
        return pairs[0][1]


def read_inputs(inputs: Sequence[str | Path]) -> tuple[Scene, list[tuple[Path, Path]] | None]:
    """The scene of the inputs, and its ``(file, base)`` pairs when it is a level."""
    from ..io.level import level_name, read_level
    from ..io.registry import read_scene

    if not is_level(inputs):
        return read_scene(inputs[0]), None
    pairs = level_sources(inputs)
    root = level_root(pairs)
    scene = read_level(
        [(f, root) for f, _ in pairs], source=level_name([str(i) for i in inputs], len(pairs))
    )
    log.info("level: %d files, %d meshes, %d faces", len(pairs), len(scene.meshes), scene.n_faces)
    return scene, pairs


def sidecar_for(source: Path, bases: Sequence[Path], out_dir: Path) -> Path | None:
    """The side-car ``bake -o out_dir`` wrote for ``source`` (glTF first), mirrored from
    the first of ``bases`` that has one, or None."""
    from ..bake import BakeOptions, sidecar_paths

    for base in bases:
        for p in sidecar_paths(source, base, out_dir, BakeOptions()):
            if Path(p).is_file():
                return Path(p)
    return None


def load_inputs_outlines(
    outlines: Path,
    inputs: Sequence[str | Path],
    pairs: list[tuple[Path, Path]] | None,
    records: list | None = None,
) -> Scene:
    """The outlines of the inputs' scene: one side-car as before, or a bake output
    folder (one side-car per source, node paths prefixed as the level's). Warns
    (once) when the side-cars of a level record mixed per-file extents. ``records``,
    when given, receives the extents each side-car read records."""
    from ..io.level import combine_scenes, level_prefix, sidecar_extents, warn_mixed_extents
    from ..io.sidecars import load_outlines

    records = [] if records is None else records
    if not outlines.is_dir():
        scene = load_outlines(outlines, inputs[0] if pairs is None else None)
        rec = sidecar_extents(outlines)
        if rec is not None:
            records.append(rec)
        return scene
    if pairs is None:
        src = Path(inputs[0])
        pairs, prefixed = [(src, src.parent)], False
    else:
        prefixed = True
    root = level_root(pairs)
    parts, missing = [], []
    for src, base in pairs:
        # mirrored as bake mirrors these inputs, or as a bake of the level's folder
        car = sidecar_for(src, (base, root), outlines)
        if car is None:
            missing.append(src)
            continue
        try:
            parts.append((level_prefix(src, root) if prefixed else "", load_outlines(car, src)))
        except InputError:  # a source all of whose meshes got no outline
            missing.append(src)
            continue
        rec = sidecar_extents(car)
        if rec is not None:
            records.append(rec)
    if not parts:
        raise InputError(
            f"--outlines {outlines}: holds no side-car of the "
            f"{len(pairs)} source file(s) (bake them with "
            f"'outlinebake bake ... -o {outlines}')"
        )
    if missing:
        log.warning(
            "--outlines %s: no side-car for %d of %d files (first: %s); their "
            "meshes get no outline",
            outlines,
            len(missing),
            len(pairs),
            missing[0],
        )
    warn_mixed_extents(records)
    if not prefixed:
        return parts[0][1]
    return combine_scenes(parts, source=str(outlines))
