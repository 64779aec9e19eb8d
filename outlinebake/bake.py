"""``bake``: the batch pipeline that writes glTF and USD outline side-cars.

For every asset: read it, check it, repair it if asked (or fail it with the
check's findings), compute the outline of every distinct mesh once (instances
share it), and write ``NAME.outline.glb`` and ``NAME.outline.usda`` next to
the source or mirrored under an output folder.

Guarantees:

- one failing asset never stops the others; its result says why;
- every write is atomic and happens only after the asset is fully computed
  and its source is unchanged; a source file is never touched;
- the cache (content hash of the source and everything it references, the
  options, the tool version) records an asset only after all its side-cars
  are written, so an interrupted run is picked up where it stopped;
- side-cars are byte-identical whatever the number of workers.

With ``--concave bake`` every drawn mesh also gets its own ambient occlusion,
ray-traced on the mesh alone in its own space (once per distinct mesh,
:mod:`outlinebake.core.bakeao`; Embree when ``embreex`` is installed, trimesh's
ray casting otherwise), bounded by the outline's extent. It is written as a
mesh ``<mesh>_ao`` holding the welded source geometry: in the glTF side-car
with the AO as a float RGB grey ``COLOR_0`` on a child node of every node that
draws the source mesh (identity transform, so it sits where the source does);
in the USD side-car as ``primvars:ambientOcclusion`` (vertex interpolation)
on a Mesh prim beside ``<mesh>_outline``.

Jobs run in-process (``jobs=1``), in a process pool, or on a Dask cluster.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import logging
import os
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._version import __version__
from .bake_options import BakeOptions
from .batch import discover_inputs
from .config import Config
from .core.bakeao import AO_SUFFIX, BakeAOOptions, mesh_self_ao
from .core.check import CheckOptions, Severity, check_scene
from .core.ladder import Rung
from .core.mesh import Mesh, Node, Scene
from .core.options import option_values
from .core.outline import OutlineOptions
from .core.outline_result import OutlineResult
from .core.regions import ConcaveOptions
from .core.repair import RepairOptions
from .core.scene_outline import OUTLINE_SUFFIX, MeshOutline, SceneOutlineOptions, iter_outlines
from .core.wrap import WrapOptions
from .errors import OutlinebakeError, ReadError, WriteError
from .io.registry import (
    atomic_path,
    check_regular_file,
    format_for,
    open_regular,
    os_reason,
    read_bytes,
    read_scene,
    remove_stale_temps,
)

log = logging.getLogger(__name__)

CACHE_VERSION = 1

#: how pool workers start: "fork" where the platform has it (no second import of
#: pxr, trimesh and numba per worker), else "spawn"
_POOL_START = "fork" if os.name == "posix" and os.uname().sysname == "Linux" else "spawn"


def _pool_worker_start(parent_pid: int | None = None) -> None:
    """Start-up of a pool worker: it dies with its parent; compiled kernels run single-threaded.

    A worker must not outlive the run that started it (a parent killed with
    SIGKILL cannot tell its workers to stop): on Linux the kernel sends the
    worker SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere a thread watches the parent's pid.

    numba's thread pool must not be used in a forked child (the parent's pool
    threads are not there, and its workqueue would hang), and the workers
    already use the cores; the outline kernels also check this themselves
    (``core.kernels.parallel.parallel_ok``).
    """
    from .core.kernels import parallel

    _die_with_parent(parent_pid)
    parallel.serial_only()
    keep_freed_memory()


_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int | None) -> str:
    """Make this process end when ``parent_pid`` ends; returns how ("prctl", "thread", "")."""
    import signal
    import sys

    how = ""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                how = "prctl"
        except (OSError, AttributeError):  # pragma: no cover - no prctl after all
            how = ""
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)  # the parent died before the death signal was armed
    if not how and parent_pid is not None:
        import threading

        def watch() -> None:
            while True:
                time.sleep(0.5)
                if os.getppid() != parent_pid:
                    os._exit(1)

        threading.Thread(target=watch, name="outlinebake-parent-watch", daemon=True).start()
        how = "thread"
    return how


#: set by run_jobs' SIGINT handler: a Ctrl-C that a library (pxr) caught and
#: printed instead of letting it through still stops the run
_INTERRUPTED = False


def _on_sigint(signum, frame) -> None:
    global _INTERRUPTED
    _INTERRUPTED = True
    raise KeyboardInterrupt


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if Ctrl-C was pressed during this run, even if swallowed."""
    if _INTERRUPTED:
        raise KeyboardInterrupt


#: glibc ``mallopt`` parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_TUNED = False


def keep_freed_memory() -> bool:
    """Let this process's allocator keep freed memory for reuse (glibc only).

    By default glibc maps every block over 32 MB afresh and returns it when freed,
    so each of the big temporaries of an outline (a 1 M-face mesh has dozens of
    10-100 MB arrays) costs a page fault and a zeroed page per 4 KB, every time:
    about 0.5 s of a 3.5 s bake of a 1 M-face asset (``benchmarks/bake.py``
    with and without). With blocks up to 1 GiB taken from the heap and the heap
    never trimmed below 2 GiB, freed memory is reused instead; the process keeps
    its peak memory until it exits, which suits a batch run. :func:`bake` and its
    pool workers call this; ``OUTLINEBAKE_KEEP_FREED_MEMORY=0`` turns it off.
    Returns whether the allocator was tuned (now or before).
    """
    global _TUNED
    if _TUNED:
        return True
    if os.environ.get("OUTLINEBAKE_KEEP_FREED_MEMORY", "1") == "0":
        return False
    import ctypes
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        ok = libc.mallopt(_M_MMAP_THRESHOLD, 1 << 30) == 1
        ok = libc.mallopt(_M_TRIM_THRESHOLD, 2 << 30) == 1 and ok
    except (OSError, AttributeError):  # pragma: no cover - not glibc after all
        return False
    _TUNED = ok
    return ok


@dataclass(frozen=True)
class AssetJob:
    """Everything one worker needs to bake one asset (picklable): its options resolved
    for this file (``check``: the config's overrides and ``--class`` applied), so a
    worker never reads the configuration."""

    source: str
    outputs: tuple[str, ...]
    bake: BakeOptions
    outline: OutlineOptions
    check: CheckOptions = field(default_factory=CheckOptions)
    repair: RepairOptions = field(default_factory=RepairOptions)
    force: bool = False
    cache_dir: str | None = None
    concave: ConcaveOptions = field(default_factory=ConcaveOptions)
    bakeao: BakeAOOptions = field(default_factory=BakeAOOptions)
    wrap: WrapOptions = field(default_factory=WrapOptions)


class AssetStatus(str, enum.Enum):
    """What happened to an asset; the report writes the value (``"built"``, ...)."""

    BUILT = "built"  #: its side-cars were written
    CACHED = "cached"  #: the cache says its side-cars are up to date
    FAILED = "failed"  #: nothing was written; ``error`` says why
    PLANNED = "planned"  #: ``--dry-run``: it would be baked

    def __str__(self) -> str:
        return self.value

    __format__ = str.__format__


@dataclass
class AssetResult:
    """What happened to one asset (``status``) and what it wrote and found."""

    source: str
    status: AssetStatus
    outputs: list[str] = field(default_factory=list)
    error: str | None = None
    findings: list[dict] = field(default_factory=list)
    meshes: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @property
    def faces_in(self) -> int:
        return sum(m.get("faces_in", 0) for m in self.meshes)

    @property
    def faces_out(self) -> int:
        return sum(m.get("faces_out", 0) for m in self.meshes)


@dataclass
class BakeRun:
    """The results of a run, in input order, and the time it took."""

    results: list[AssetResult]
    seconds: float
    jobs: int
    #: files of another 3D format (FBX, Collada, ...) the inputs' folders hold, not baked
    other_3d: list[str] = field(default_factory=list)

    @property
    def failed(self) -> list[AssetResult]:
        return [r for r in self.results if r.status is AssetStatus.FAILED]

    def summary(self) -> dict:
        by = {s.value: sum(r.status is s for r in self.results) for s in AssetStatus}
        return {
            "assets": len(self.results),
            **by,
            "meshes": sum(len(r.meshes) for r in self.results),
            "faces_in": sum(r.faces_in for r in self.results),
            "faces_out": sum(r.faces_out for r in self.results),
            "warnings": sum(len(r.warnings) for r in self.results),
            "seconds": round(self.seconds, 3),
            "jobs": self.jobs,
        }

    def to_dict(self) -> dict:
        return {
            "version": 1,
            "tool": {"name": "outlinebake", "version": __version__},
            "summary": self.summary(),
            "assets": [r.to_dict() for r in self.results],
            **({"not_read": list(self.other_3d)} if self.other_3d else {}),
        }


# --------------------------------------------------------------------------- inputs


def discover_sources(
    inputs: Iterable[str | os.PathLike], *, other_3d: list[str] | None = None
) -> tuple[list[tuple[Path, Path]], list[AssetResult]]:
    """Sources to bake as ``(file, base)`` pairs (see
    :func:`~outlinebake.batch.discover_inputs`, which also fills ``other_3d``)."""
    pairs, problems = discover_inputs(inputs, sidecars_ok=False, other_3d=other_3d)
    return pairs, [AssetResult(s, AssetStatus.FAILED, error=reason) for s, reason in problems]


def sidecar_stem(source: Path) -> str:
    """``NAME`` of ``NAME.outline.glb``: the file name without its format suffix."""
    name = source.name
    fmt = format_for(source)
    suffix = max((s for s in fmt.suffixes if name.lower().endswith(s)), key=len)
    return name[: len(name) - len(suffix)]


def sidecar_paths(
    source: Path, base: Path, out_dir: Path | None, options: BakeOptions
) -> tuple[str, ...]:
    """Where the side-cars of ``source`` go (next to it, or mirrored under ``out_dir``)."""
    folder = source.parent
    if out_dir is not None:
        try:
            rel = source.parent.resolve().relative_to(base.resolve())
        except ValueError:
            rel = Path()
        folder = out_dir / rel
    stem = sidecar_stem(source)
    out = []
    if options.gltf:
        out.append(str(folder / f"{stem}.outline.glb"))
    if options.usd:
        out.append(str(folder / f"{stem}.outline.{options.usd_format}"))
    return tuple(out)


def shard(items: Sequence[Any], spec: str | None) -> list[Any]:
    """The ``I/N`` slice (1-based) of ``items``: every N-th item starting at I."""
    if not spec:
        return list(items)
    try:
        i, n = (int(x) for x in spec.split("/"))
    except ValueError:
        raise ValueError(f"--shard expects I/N with 1 <= I <= N, got {spec!r}") from None
    if not 1 <= i <= n:
        raise ValueError(f"--shard expects I/N with 1 <= I <= N, got {spec!r}")
    return list(items)[i - 1 :: n]


# --------------------------------------------------------------------------- hashing / cache


def _sha256_file(path: Path) -> str:
    """SHA-256 of a regular file; a FIFO, a device or an unreadable file is a ReadError
    (checked before anything is opened for reading, so nothing blocks or reads forever)."""
    h = hashlib.sha256()
    with open_regular(path) as fh:
        try:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        except OSError as exc:
            raise ReadError(path, os_reason(exc)) from None
    return h.hexdigest()


def _real(p: Path) -> Path:
    """``p`` with symlinks resolved as far as they go (a loop or a dangling link stays)."""
    return Path(os.path.realpath(p))


def source_files(source: Path) -> list[Path]:
    """The source and every file it references (glTF buffers and images, USD layers).

    Raises ReadError when the source itself is not a readable regular file (a
    FIFO, a device, a dangling symlink, a loop): nothing is read from it then.
    Only regular files are listed among the references.
    """
    check_regular_file(source)
    files = [source]
    suffix = source.suffix.lower()
    try:
        if suffix == ".gltf":
            doc = json.loads(read_bytes(source).decode("utf-8"))
            for kind in ("buffers", "images"):
                for item in doc.get(kind) or []:
                    uri = item.get("uri") if isinstance(item, dict) else None
                    if uri and not uri.startswith("data:"):
                        from urllib.parse import unquote

                        p = source.parent / unquote(uri)
                        if p.is_file():
                            files.append(p)
        elif suffix in (".usd", ".usda", ".usdc"):
            from pxr import UsdUtils

            from .io.usd import _diagnostics

            with _diagnostics():  # pxr's warnings go to the debug log, not stderr
                layers, assets, _ = UsdUtils.ComputeAllDependencies(str(source))
            for layer in layers:
                real = layer.realPath
                if real and Path(real).is_file():
                    files.append(Path(real))
            for a in assets:
                if a and Path(a).is_file():
                    files.append(Path(a))
    except Exception as exc:  # noqa: BLE001 - hashing references is best effort
        log.debug("could not list the references of %s: %s", source, exc)
    unique = sorted({_real(p) for p in files}, key=lambda p: os.fsencode(p))
    return [_real(source)] + [p for p in unique if p != _real(source)]


def content_hash(source: Path) -> tuple[str, str]:
    """SHA-256 of the source file, and of the source plus everything it references."""
    files = source_files(source)
    own = _sha256_file(files[0])
    h = hashlib.sha256(own.encode())
    for p in files[1:]:
        h.update(os.fsencode(p.name))  # a file name need not be UTF-8
        h.update(_sha256_file(p).encode())
    return own, h.hexdigest()


def _options_dict(job: AssetJob, check_options) -> dict:
    def plain(obj):
        d = option_values(obj)
        return {
            k: (
                v.value
                if isinstance(v, Severity)
                else {kk: getattr(vv, "value", vv) for kk, vv in v.items()}
                if isinstance(v, dict)
                else v
            )
            for k, v in d.items()
        }

    out = {
        "bake": plain(job.bake),
        "outline": plain(job.outline),
        "concave": plain(job.concave),
        "check": plain(check_options),
    }
    if job.concave.mode == "bake" or job.bakeao.self_ao != "off":  # only where it matters
        out["bakeao"] = plain(job.bakeao)
    if not job.bake.strict:  # the ladder repairs and wraps
        out["repair"] = plain(job.repair)
        out["wrap"] = plain(job.wrap)
    return out


def _cache_file(job: AssetJob) -> Path | None:
    if not job.cache_dir:
        return None
    key = hashlib.sha1(os.fsencode(_real(Path(job.source)))).hexdigest()[:20]
    return Path(job.cache_dir) / f"{key}.json"


def _cache_key(full_hash: str, options: dict) -> str:
    from ._deps import output_versions  # a new manifold3d (numba, ...) may change outlines

    blob = json.dumps(
        {
            "v": CACHE_VERSION,
            "tool": __version__,
            "source": full_hash,
            "options": options,
            "libraries": output_versions(),
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def _cache_hit(job: AssetJob, key: str) -> bool:
    cf = _cache_file(job)
    if cf is None or not cf.is_file():
        return False
    try:
        entry = json.loads(cf.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if entry.get("key") != key or sorted(entry.get("outputs", {})) != sorted(job.outputs):
        return False
    return all(
        Path(p).is_file() and _sha256_file(Path(p)) == digest
        for p, digest in entry["outputs"].items()
    )


def _cache_store(job: AssetJob, key: str) -> None:
    cf = _cache_file(job)
    if cf is None:
        return
    try:
        cf.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(cf, f"cannot make the cache folder: {os_reason(exc)}") from None
    entry = {
        "key": key,
        "source": str(_real(Path(job.source))),
        "outputs": {p: _sha256_file(Path(p)) for p in job.outputs},
    }
    with atomic_path(cf) as tmp:
        tmp.write_text(json.dumps(entry, indent=1, sort_keys=True), encoding="utf-8")


# --------------------------------------------------------------------------- one asset


def bake_asset(job: AssetJob) -> AssetResult:
    """Bake one asset. Never raises for a bad asset: failures come back as data."""
    t0 = time.perf_counter()
    result = AssetResult(job.source, AssetStatus.FAILED, outputs=list(job.outputs))
    try:
        _bake_asset(job, result)
    except OutlinebakeError as exc:
        result.status = AssetStatus.FAILED
        result.error = exc.reason if isinstance(exc, ReadError) else str(exc)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001 - one broken asset must not stop the run
        log.debug("unexpected error baking %s", job.source, exc_info=True)
        result.status, result.error = AssetStatus.FAILED, f"unexpected {type(exc).__name__}: {exc}"
    if result.status is AssetStatus.FAILED:
        result.outputs = []  # nothing was written for it
    result.seconds = round(time.perf_counter() - t0, 4)
    return result


def _bake_asset(job: AssetJob, result: AssetResult) -> None:
    src = Path(job.source)
    own_hash, full_hash = content_hash(src)
    check_options = job.check
    options = _options_dict(job, check_options)
    key = _cache_key(full_hash, options)
    if not job.force and _cache_hit(job, key):
        result.status = AssetStatus.CACHED
        return

    scene = read_scene(src)
    reports = check_scene(scene, check_options, file=str(src))
    tracer = _ao_tracer() if job.concave.mode == "bake" else _self_ao_tracer(job, result)
    outlines_of = _outlines_strict if job.bake.strict else _outlines_ladder
    built = outlines_of(job, scene, reports, check_options, result, tracer)
    if built is None:
        return
    outlines, mesh_meta, baked = built

    provenance = {
        "tool": "outlinebake",
        "version": __version__,
        "options": options,
        "source": {"name": src.name, "sha256": own_hash, "content_sha256": full_hash},
    }

    # the source must not have changed while we worked: else nothing is written
    if content_hash(src)[1] != full_hash:
        result.error = "the source changed during the run; nothing written (rerun to bake it)"
        return
    _write_outputs(
        job, scene, outlines, mesh_meta, provenance, src, baked if tracer is not None else None
    )
    _cache_store(job, key)
    result.status = AssetStatus.BUILT


def _scene_outline_options(job: AssetJob, check_options) -> SceneOutlineOptions:
    """The options of :func:`~outlinebake.core.scene_outline.iter_outlines` for ``job``."""
    return SceneOutlineOptions(
        outline=job.outline,
        concave=job.concave,
        repair=job.repair,
        wrap=job.wrap,
        check=check_options,
        max_fill_area=job.bake.max_fill_area,
        strict=job.bake.strict,
    )


def _outlines_ladder(
    job: AssetJob, scene: Scene, reports, check_options, result: AssetResult, tracer
) -> tuple[list, list, list]:
    """The default: every drawn mesh gets an outline by the first rung of the ladder
    that proves it (:func:`~outlinebake.core.scene_outline.iter_outlines`); the check's
    findings become warnings, and one mesh never fails the asset."""
    into: tuple[list, list, list] = ([], [], [])
    for m in iter_outlines(scene, _scene_outline_options(job, check_options), reports=reports):
        if m.rung is None:  # no node draws it
            _record_none(into)
            continue
        rep = reports[m.index]
        result.warnings += [
            f"mesh '{rep.name}': {f.code} {f.message}"
            for f in rep.findings
            if f.severity in (Severity.ERROR, Severity.WARNING)
        ]
        result.warnings += m.warnings
        if m.outline is None:
            _record_none(into)
            result.meshes.append(
                {
                    "name": m.name,
                    "nodes": m.nodes,
                    "rung": str(m.rung),
                    "reason": m.reason,
                    "faces_in": scene.meshes[m.index].n_faces,
                    "faces_out": 0,
                    "seconds": m.seconds,
                }
            )
            continue
        _record(
            job,
            scene,
            scene.meshes[m.index],
            m,
            check_options.mesh_class,
            tracer,
            result,
            into,
            ladder=True,
        )
        result.meshes[-1]["seconds"] = m.seconds  # the report's, not the side-car's
    return into


def _record_none(into: tuple[list, list, list]) -> None:
    for column in into:
        column.append(None)


def _record(
    job: AssetJob,
    scene: Scene,
    mesh: Mesh,
    m: MeshOutline,
    cls: str | None,
    tracer,
    result: AssetResult,
    into: tuple[list, list, list],
    *,
    ladder: bool,
) -> None:
    """Append the outline of ``mesh`` (``m``), its side-car metadata, its baked AO
    (``--concave bake``) and its report entry; warn about self-intersections and thinned
    slabs. ``ladder``: the metadata records the rung and its reason."""
    outlines, mesh_meta, baked = into
    shell, orep = m.outline, m.report
    assert shell is not None and orep is not None
    meta = {
        "source_mesh": mesh.name,
        "class": orep.mesh_class if cls in (None, "auto") else cls,
        "kind": orep.kind,
        "concave": job.concave.mode,
        "extent": m.extent,
        "clearance": orep.min_clearance,
        "faces_in": mesh.n_faces,
        "faces_out": shell.n_faces,
        "simplify_achieved": orep.simplify_achieved,
        "merged_faces": orep.merged_faces,
        "merge_deviation": orep.merge_deviation,
        "self_intersections": orep.self_intersections,
    }
    if m.scale != 1.0:
        # the outline is in the mesh's own units: "extent" (scene units) over this
        meta["node_scale"] = m.scale
    if ladder:
        meta.update(rung=str(m.rung), reason=m.reason)
    if orep.slabs is not None:
        meta.update(
            patches=orep.slabs.patches, slabs=orep.slabs.slabs, crease_edges=orep.slabs.crease_edges
        )
    if orep.wrap is not None:
        meta.update(method=orep.wrap.method, alpha=orep.wrap.alpha)
    outlines.append(
        shell.replace(
            name=f"{mesh.name}{OUTLINE_SUFFIX}", metadata={"extras": {"outlinebake": meta}}
        )
    )
    mesh_meta.append(meta)
    entry = {"name": mesh.name, "nodes": m.nodes, **meta}
    ao, keep = (
        mesh_self_ao(
            mesh,
            orep.kind,
            orep.extent,
            tracer,
            job.bakeao,
            weld_tolerance=job.outline.weld_tolerance,
            every=job.concave.mode == "bake",
        )
        if tracer is not None
        else (None, False)
    )
    # self-ao all / auto: a mesh that darkens no vertex below self-ao-below ships no AO
    baked.append(ao.mesh(f"{mesh.name}{AO_SUFFIX}") if keep and ao is not None else None)
    if ao is not None:
        entry["baked_ao"] = {**ao.stats(), "kept": keep}
    result.meshes.append(entry)
    if orep.self_intersections:
        result.warnings.append(
            f"mesh '{mesh.name}': outline has "
            f"{orep.self_intersections} self-intersecting faces "
            "(deep concavity; lower the extent)"
        )
    if orep.thinned_patches:
        result.warnings.append(
            f"mesh '{mesh.name}': {orep.thinned_patches} slabs were "
            "thinned where they folded over (patches narrower than "
            "the extent)"
        )


def _strict_gate(
    job: AssetJob, scene: Scene, reports, cls: str | None, result: AssetResult
) -> list[Mesh] | None:
    """``--strict``: the meshes to outline, or None when a mesh that is not closed fails
    the asset with the check's findings (with ``--repair`` it is repaired instead)."""
    from .core.repair import repair_mesh

    meshes = list(scene.meshes)
    for i, rep in enumerate(reports):
        errors = [f for f in rep.findings if f.severity is Severity.ERROR]
        if not errors:
            continue
        if cls == "open" and job.concave.mode == "split":
            continue  # open surfaces get slabs
        if cls == "open":
            result.findings += [
                {"mesh": rep.name, "code": f.code, "message": f.message} for f in errors
            ]
            result.error = _needs_closed(rep.name, job.concave.mode)
            return None
        if job.bake.repair:
            repair_opts = dataclasses.replace(job.repair, mesh_class=cls)
            fixed, rrep = repair_mesh(meshes[i], repair_opts)
            meshes[i] = fixed
            result.warnings.append(f"mesh '{rep.name}' repaired: {rrep.summary()}")
        else:
            result.findings += [
                {"mesh": rep.name, "code": f.code, "message": f.message, "count": f.count}
                for f in errors
            ]
    if result.findings:
        codes = sorted({f["code"] for f in result.findings})
        result.error = (
            f"not closed ({', '.join(codes)}); fix the source, run with --repair, "
            "or mark the mesh open in the config"
        )
        return None
    for rep in reports:
        result.warnings += [
            f"mesh '{rep.name}': {f.code} {f.message}"
            for f in rep.findings
            if f.severity is Severity.WARNING
        ]
    return meshes


def _outlines_strict(
    job: AssetJob, scene: Scene, reports, check_options, result: AssetResult, tracer
) -> tuple[list, list, list] | None:
    """``--strict``: a mesh that is not closed fails the asset (:func:`_strict_gate`);
    an outline that is not proven fails it."""
    meshes = _strict_gate(job, scene, reports, check_options.mesh_class, result)
    if meshes is None:
        return None
    into: tuple[list, list, list] = ([], [], [])
    for m in iter_outlines(
        scene.replace_meshes(meshes), _scene_outline_options(job, check_options), reports=reports
    ):
        if m.rung is None:  # no node draws it
            _record_none(into)
            continue
        if m.rung is Rung.NONE:  # not closed, and only --concave split outlines that
            result.error = _needs_closed(m.name, job.concave.mode)
            return None
        if not m.proven:
            assert m.report is not None  # every rung but none has an outline and its result
            raise OutlinebakeError(_not_proven(m.name, m.report, job.outline))
        _record(
            job,
            scene,
            meshes[m.index],
            m,
            check_options.mesh_class,
            tracer,
            result,
            into,
            ladder=False,
        )
    return into


def _not_proven(mesh: str, orep: OutlineResult, outline: OutlineOptions) -> str:
    """Why a mesh's outline failed its proof, and what to change (``--strict``)."""
    from .core.ladder import why_not_proven

    advice = (
        "lower --simplify or --extent"
        if outline.simplify > 0 or outline.max_error
        else "lower --extent"
    )
    if not orep.closed:
        advice = "bake without --strict to wrap the mesh instead"
    return f"the outline of mesh '{mesh}' does not enclose it ({why_not_proven(orep)}): {advice}"


def _needs_closed(mesh: str, mode: str) -> str:
    return (
        f"mesh '{mesh}' is open and --concave {mode} needs closed meshes: use --concave "
        "split (slabs), or close it (outlinebake repair)"
    )


def _self_ao_tracer(job: AssetJob, result: AssetResult) -> Callable[..., Any] | None:
    """The ray tracer of ``self-ao`` (Embree), or None when it is off or Embree is
    missing (then a warning says so: the side-car has no self-occlusion)."""
    if job.bakeao.self_ao == "off":
        return None
    from .render.reference import has_embree, raytraced_ao

    if not has_embree():
        result.warnings.append(
            f"self-ao {job.bakeao.self_ao}: no baked self-occlusion without Embree "
            '(pip install "outlinebake[raytrace]")'
        )
        return None
    return raytraced_ao


def _ao_tracer() -> Callable[..., Any]:
    """The ray tracer of ``--concave bake``: Embree, else trimesh's ray casting.

    Raises MissingDependencyError (naming ``pip install "outlinebake[raytrace]"``)
    when neither is available; the asset then fails with that message.
    """
    import functools

    from .render.reference import has_embree, raytraced_ao

    if not has_embree():
        try:
            import rtree  # noqa: F401  (trimesh's ray casting needs it)
        except (ImportError, OSError):
            from .errors import MissingDependencyError

            raise MissingDependencyError(
                "--concave bake ray-traces AO and needs Embree: "
                'pip install "outlinebake[raytrace]" (or rtree, for trimesh\'s much slower '
                "ray casting)"
            ) from None
    return functools.partial(raytraced_ao, allow_slow=True)


def _gltf_scene(scene: Scene, shells: list[Mesh], baked: list[Mesh | None] | None) -> Scene:
    """The glTF side-car's scene: the outlines, and each baked-AO mesh on child nodes.

    Every node that draws a mesh with baked AO gets a child node named like the
    AO mesh (``<mesh>_ao``, made unique among the node paths) with the same world
    transform, drawing the AO mesh; the AO meshes follow the outlines.
    """
    out = scene.replace_meshes(shells)
    if not baked or not any(b is not None for b in baked):
        return out
    meshes = list(shells)
    index: dict[int, int] = {}
    for i, b in enumerate(baked):
        if b is not None:
            index[i] = len(meshes)
            meshes.append(b)
    taken = {n.path for n in scene.nodes}
    nodes = list(scene.nodes)
    for node in scene.nodes:
        if node.mesh is None or node.mesh not in index:
            continue
        base = f"{node.path.rstrip('/')}/{meshes[index[node.mesh]].name or 'mesh'}"
        path, n = base, 1
        while path in taken:
            path, n = f"{base}_{n}", n + 1
        taken.add(path)
        nodes.append(Node(path, node.transform, index[node.mesh]))
    return scene.replace(meshes=tuple(meshes), nodes=tuple(nodes))


def _write_outputs(
    job: AssetJob,
    scene: Scene,
    outlines: list[Mesh | None],
    mesh_meta: list[dict | None],
    provenance: dict,
    src: Path,
    baked: list[Mesh | None] | None = None,
) -> None:
    from .io.gltf_write import write_gltf
    from .io.usd_sidecar import write_usd_sidecar

    for out in job.outputs:
        out_path = Path(out)
        try:
            out_path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise WriteError(
                out_path, f"cannot make the folder {out_path.parent}: {os_reason(exc)}"
            ) from None
        # temporary files of this side-car left by a killed run; never those of a
        # run still going (the owner's pid is in the name)
        remove_stale_temps(out_path)
        with atomic_path(out_path) as tmp:
            if out_path.suffix.lower() == ".glb":
                # a mesh no node draws has no outline: an empty mesh, which the writer skips
                shells = [
                    o if o is not None else scene.meshes[i].replace(faces=scene.meshes[i].faces[:0])
                    for i, o in enumerate(outlines)
                ]
                write_gltf(
                    tmp, _gltf_scene(scene, shells, baked), extras={"outlinebake": provenance}
                )
            else:
                write_usd_sidecar(
                    tmp,
                    scene,
                    outlines,
                    provenance=provenance,
                    mesh_provenance=mesh_meta,
                    source_layer=str(src) if format_for(src).name == "usd" else None,
                    ao=baked,
                )
            # a Ctrl-C that a library swallowed while writing: the temporary file
            # is removed and the run stops, instead of going on as if built
            raise_if_interrupted()


# --------------------------------------------------------------------------- the run


def plan_jobs(
    pairs: Sequence[tuple[Path, Path]],
    config: Config,
    bake: BakeOptions,
    outline: OutlineOptions,
    *,
    out_dir: Path | None,
    mesh_class: str | None = None,
    force: bool = False,
    cache_dir: Path | None = None,
    concave: ConcaveOptions | None = None,
    bakeao: BakeAOOptions | None = None,
    wrap: WrapOptions | None = None,
) -> list[AssetJob]:
    """One job per ``(file, base)`` pair, with the options ``config`` gives that file
    (``mesh_class``: ``--class``, over the config's overrides)."""
    cache = cache_dir or (out_dir or Path.cwd()) / ".outlinebake-cache"
    concave = concave or config.options("concave")
    bakeao = bakeao or config.options("bakeao", BakeAOOptions)
    wrap = wrap or config.options("wrap", WrapOptions)
    repair = config.options("repair")
    jobs = []
    for f, base in pairs:
        check = config.check_options_for(f)
        if mesh_class:
            check = dataclasses.replace(check, mesh_class=mesh_class)
        jobs.append(
            AssetJob(
                str(f),
                sidecar_paths(f, base, out_dir, bake),
                bake,
                outline,
                check,
                repair,
                force,
                str(cache),
                concave,
                bakeao,
                wrap,
            )
        )
    return jobs


def run_jobs(
    jobs: Sequence[AssetJob],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    on_done: Callable[[AssetResult], None] | None = None,
) -> BakeRun:
    """Run jobs in-process, in a process pool, or on a Dask cluster; results in job order."""
    t0 = time.perf_counter()
    results: list[AssetResult | None] = [None] * len(jobs)

    def done(i: int, r: AssetResult) -> None:
        results[i] = r
        if on_done:
            on_done(r)

    global _INTERRUPTED
    import signal
    import threading

    _INTERRUPTED = False
    main = threading.current_thread() is threading.main_thread()
    # Ctrl-C, and SIGTERM (a CI job cancelled) the same way: the asset in hand is
    # abandoned (its temporary files removed), finished ones stay cached
    hooked = {
        sig: old
        for sig, old, default in (
            (signal.SIGINT, signal.getsignal(signal.SIGINT), signal.default_int_handler),
            (signal.SIGTERM, signal.getsignal(signal.SIGTERM), signal.SIG_DFL),
        )
        if main and old is default
    }
    for sig in hooked:
        signal.signal(sig, _on_sigint)
    try:
        if scheduler:
            _run_dask(jobs, scheduler, done)
        elif workers <= 1 or len(jobs) <= 1:
            for i, job in enumerate(jobs):
                r = bake_asset(job)
                raise_if_interrupted()
                done(i, r)
        else:
            import multiprocessing as mp

            with ProcessPoolExecutor(
                max_workers=min(workers, len(jobs)),
                mp_context=mp.get_context(_POOL_START),
                initializer=_pool_worker_start,
                initargs=(os.getpid(),),
            ) as pool:
                _share_cold_compile(pool, workers)
                futures = {pool.submit(bake_asset, job): i for i, job in enumerate(jobs)}
                try:
                    for fut in as_completed(futures):
                        done(futures[fut], fut.result())
                        raise_if_interrupted()
                except KeyboardInterrupt:
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
    finally:
        for sig, old in hooked.items():
            signal.signal(sig, old)
    return BakeRun(
        [r for r in results if r is not None],
        time.perf_counter() - t0,
        1 if scheduler else max(1, workers),
    )


def _share_cold_compile(pool: ProcessPoolExecutor, workers: int) -> None:
    """On a cold start (kernels missing from numba's cache), have the pool's workers
    compile the recorded kernels between them first, each a share, and wait: without
    it every worker compiles every kernel its first asset needs, at the same time."""
    from concurrent.futures import wait

    from .core import _jit

    shares = _jit.cold_shares(workers)
    if shares:
        wait([pool.submit(_jit.precompile, share) for share in shares])


def _run_dask(jobs: Sequence[AssetJob], address: str, done) -> None:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        from .errors import MissingDependencyError

        raise MissingDependencyError(
            "--scheduler needs Dask: pip install 'outlinebake[dask]'"
        ) from None
    with Client(address) as client:
        futures = client.map(bake_asset, list(jobs), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures):
            done(index[fut.key], fut.result())


def bake(
    inputs: Iterable[str | os.PathLike],
    config: Config | None = None,
    *,
    bake_options: BakeOptions | None = None,
    outline_options: OutlineOptions | None = None,
    concave_options: ConcaveOptions | None = None,
    bakeao_options: BakeAOOptions | None = None,
    wrap_options: WrapOptions | None = None,
    out_dir: str | os.PathLike | None = None,
    workers: int = 1,
    force: bool = False,
    dry_run: bool = False,
    shard_spec: str | None = None,
    scheduler: str | None = None,
    mesh_class: str | None = None,
    cache_dir: str | os.PathLike | None = None,
    on_start: Callable[[int], None] | None = None,
    on_done: Callable[[AssetResult], None] | None = None,
) -> BakeRun:
    """Bake every asset under ``inputs``; the library call behind ``outlinebake bake``.

    ``bakeao_options`` (rays per vertex, seed, ``self-ao``) apply with ``--concave bake``
    and to the meshes ``self-ao`` traces (every kind with ``all``, the default; the
    wraps with ``auto``).
    The process's allocator is tuned to reuse freed memory (:func:`keep_freed_memory`).
    """
    config = config or Config()
    bake_options = bake_options or config.options("bake")
    outline_options = outline_options or config.options("outline")
    keep_freed_memory()
    other_3d: list[str] = []
    pairs, problems = discover_sources(inputs, other_3d=other_3d)
    pairs = shard(pairs, shard_spec)
    jobs = plan_jobs(
        pairs,
        config,
        bake_options,
        outline_options,
        out_dir=Path(out_dir) if out_dir else None,
        mesh_class=mesh_class,
        force=force,
        cache_dir=Path(cache_dir) if cache_dir else None,
        concave=concave_options,
        bakeao=bakeao_options,
        wrap=wrap_options,
    )
    if on_start:
        on_start(len(jobs))
    if dry_run:
        return BakeRun(
            problems + [AssetResult(j.source, AssetStatus.PLANNED, list(j.outputs)) for j in jobs],
            0.0,
            workers,
            other_3d,
        )
    run = run_jobs(jobs, workers=workers, scheduler=scheduler, on_done=on_done)
    run.results = problems + run.results
    run.other_3d = other_3d
    return run
