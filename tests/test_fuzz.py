"""Fuzz: mutated glTF, GLB, OBJ, PLY, STL and USDA files through ``check`` and ``bake``.

A fixed corpus, generated from a seed: valid files of each format (a cube,
written by outlinebake itself or spelled out), each mutated by byte flips,
truncation, duplicated or deleted spans, interesting numbers put in place of
numbers, and (for glTF JSON) fields set to hostile values. Every mutant sits
in a folder beside a good GLB and goes through ``check DIR`` and
``bake DIR -o OUT -j 1``. For every case:

- the exit code is 0, 1 or 2, within a time bound (30 s a command);
- nothing looks like a traceback or a Python exception name, and every line
  that names the mutant is one line;
- the good GLB in the same batch is still checked ``ok`` and baked.

The corpus runs in one child process, which captures file descriptors 1 and 2
per command (pxr writes to them from C++) and gets SIGALRM after the bound, so
a hang fails this test instead of stalling the suite. ``OUTLINEBAKE_FUZZ_CASES``
sets the number of mutants per format (default 25: about 30 s on two cores).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

from conftest import ROOT

CASES = int(os.environ.get("OUTLINEBAKE_FUZZ_CASES", "25"))
SEED = 20261216
BOUND_S = 30

CHILD = textwrap.dedent(r"""
    import base64, contextlib, json, os, re, signal, sys, tempfile, time
    from pathlib import Path
    import numpy as np

    sys.path.insert(0, os.path.join(sys.argv[1], "tests"))
    from conftest import cube_mesh
    from outlinebake.cli import main
    from outlinebake.core.mesh import Node, Scene
    from outlinebake.io import write_scene

    work = Path(sys.argv[2]); n_cases = int(sys.argv[3]); seed = int(sys.argv[4])
    bound = int(sys.argv[5])
    rng = np.random.RandomState(seed)
    cube = cube_mesh()
    scene = Scene((cube,), (Node("/root", np.eye(4), None), Node("/root/cube", np.eye(4), 0)))

    seeds = {}
    for suffix in ("glb", "stl", "ply", "usda"):
        p = work / f"seed.{suffix}"
        write_scene(p, scene)
        seeds[suffix] = p.read_bytes()
    seeds["obj"] = ("".join("v %r %r %r\n" % tuple(v) for v in cube.vertices)
                    + "".join("f %d %d %d\n" % tuple(f + 1) for f in cube.faces)).encode()
    v = np.asarray(cube.vertices, np.float32).tobytes()
    f = np.asarray(cube.faces, np.uint16).tobytes()
    buf = v + f
    seeds["gltf"] = json.dumps({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "root", "children": [1]}, {"name": "cube", "mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(buf).decode()}],
        "bufferViews": [{"buffer": 0, "byteLength": len(v)},
                        {"buffer": 0, "byteOffset": len(v), "byteLength": len(f)}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3",
                       "min": [-0.5] * 3, "max": [0.5] * 3},
                      {"bufferView": 1, "componentType": 5123, "count": 36,
                       "type": "SCALAR"}]}, indent=1).encode()

    INTS = [b"0", b"-1", b"1", b"255", b"65536", b"2147483648", b"4294967295",
            b"1000000000000", b"1e308", b"-1e308", b"nan", b"inf", b"3.5"]

    def mutate(data: bytes, text: bool) -> bytes:
        d = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            op = rng.randint(0, 7 if text else 5)
            n = len(d)
            if n == 0:
                d += b"\0"
                continue
            i = rng.randint(0, n)
            if op == 0:                                   # flip bits
                for _ in range(rng.randint(1, 8)):
                    j = rng.randint(0, n)
                    d[j] ^= 1 << rng.randint(0, 8)
            elif op == 1:                                 # truncate
                d = d[:i]
            elif op == 2:                                 # a hostile 32-bit value
                val = int(rng.choice([0, 0xFFFFFFFF, 0x7FFFFFFF, 0x80000000, 1 << 20]))
                d[i:i + 4] = val.to_bytes(4, "little")
            elif op == 3:                                 # duplicate a span
                j = rng.randint(i, min(n, i + 64) + 1)
                d[i:i] = d[i:j] * rng.randint(1, 50)
            elif op == 4:                                 # delete a span
                d[i:i + rng.randint(1, 64)] = b""
            else:                                         # a number becomes another
                nums = [m.span() for m in re.finditer(rb"-?\d+(\.\d+)?(e[-+]?\d+)?", bytes(d))]
                if nums:
                    a, b = nums[rng.randint(0, len(nums))]
                    d[a:b] = INTS[rng.randint(0, len(INTS))]
        return bytes(d)

    def mutate_gltf_json(data: bytes) -> bytes:
        doc = json.loads(data)
        paths = []
        def walk(o, p):
            if isinstance(o, dict):
                for k, v in o.items():
                    walk(v, p + [k])
            elif isinstance(o, list):
                for k, v in enumerate(o):
                    walk(v, p + [k])
            if p:
                paths.append(p)
        walk(doc, [])
        for _ in range(rng.randint(1, 3)):
            p = paths[rng.randint(0, len(paths))]
            parent = doc
            try:
                for k in p[:-1]:
                    parent = parent[k]
                choice = rng.randint(0, 6)
                if choice == 0 and isinstance(parent, dict):
                    del parent[p[-1]]
                else:
                    parent[p[-1]] = [-1, 10 ** 12, 2 ** 31, "x", None, [], {}, 1e308][
                        rng.randint(0, 8)]
            except (KeyError, IndexError, TypeError):
                pass
        return json.dumps(doc).encode()

    class Alarm(Exception):
        pass

    def on_alarm(signum, frame):
        raise Alarm()
    signal.signal(signal.SIGALRM, on_alarm)

    def run(args):
        # descriptors 1 and 2 to files: pxr and numpy write there from C as well
        out, err = tempfile.TemporaryFile(), tempfile.TemporaryFile()
        sys.stdout.flush(); sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(out.fileno(), 1); os.dup2(err.fileno(), 2)
        t = time.perf_counter()
        signal.alarm(bound)
        try:
            rc = main(args)
        except Alarm:
            rc = "timeout"
        except BaseException as exc:   # noqa: BLE001 - a leak out of main() is a failure
            rc = f"raised {type(exc).__name__}: {exc}"
        finally:
            signal.alarm(0)
            sys.stdout.flush(); sys.stderr.flush()
            os.dup2(saved[0], 1); os.dup2(saved[1], 2)
            os.close(saved[0]); os.close(saved[1])
        seconds = time.perf_counter() - t
        out.seek(0); err.seek(0)
        text = [fh.read().decode("utf-8", "replace") for fh in (out, err)]
        return rc, text[0], text[1], seconds

    results = []
    k = 0
    for suffix, data in sorted(seeds.items()):
        text = suffix in ("obj", "usda", "gltf")
        for c in range(n_cases):
            k += 1
            d = work / f"case{k:03d}"
            d.mkdir()
            if suffix == "gltf" and c % 2 == 0:
                mutant = mutate_gltf_json(data)
            elif suffix == "glb" and c % 2 == 0:           # the JSON chunk, lengths kept right
                n_json = int.from_bytes(data[12:16], "little")
                doc = mutate_gltf_json(data[20:20 + n_json])
                doc += b" " * (-len(doc) % 4)
                rest = data[20 + n_json:]
                body = len(doc).to_bytes(4, "little") + b"JSON" + doc + rest
                mutant = data[:8] + (12 + len(body)).to_bytes(4, "little") + body
            else:
                mutant = mutate(data, text)
            name = f"mutant.{suffix}"
            (d / name).write_bytes(mutant)
            (d / "good.glb").write_bytes(seeds["glb"])
            check = run(["check", str(d)])
            bake = run(["bake", str(d), "-o", str(work / f"out{k:03d}"), "-j", "1",
                        "--cache-dir", str(work / "cache")])
            results.append({"case": k, "format": suffix, "file": str(d / name),
                            "check": check, "bake": bake,
                            "good_baked": (work / f"out{k:03d}" / "good.outline.glb").is_file()})
    print(json.dumps(results))
""")

EXCEPTION_NAME = (
    "Traceback",
    "Error:",
    "Exception",
    "unexpected",
    "NoneType",
    "charset_normalizer",
    "Warning:",
    "RuntimeWarning",
)


def test_mutated_files_give_a_clean_result_and_the_good_file_is_still_baked(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            CHILD,
            str(ROOT),
            str(tmp_path),
            str(CASES),
            str(SEED),
            str(BOUND_S),
        ],
        capture_output=True,
        env=env,
        timeout=BOUND_S * 2 * 6 * CASES + 120,
    )
    assert proc.returncode == 0, proc.stderr.decode()[-3000:]
    results = json.loads(proc.stdout.decode().strip().splitlines()[-1])
    assert len(results) == 6 * CASES
    problems = []
    for r in results:
        for cmd in ("check", "bake"):
            rc, out, err, seconds = r[cmd]
            text = out + err
            where = f"case {r['case']} ({r['format']}) {cmd}: rc={rc} {seconds:.1f} s"
            if rc not in (0, 1, 2):
                problems.append(f"{where}: exit code")
            if seconds > BOUND_S:
                problems.append(f"{where}: too slow")
            bad = [w for w in EXCEPTION_NAME if w in text]
            if bad:
                problems.append(f"{where}: {bad}: {text[-400:]!r}")
            lines = text.splitlines()
            for i, line in enumerate(lines):
                # a message about the mutant is one line: the next line is not its continuation
                if (
                    "mutant." in line
                    and ("error" in line or "failed" in line)
                    and i + 1 < len(lines)
                    and lines[i + 1].startswith((" ", "\t"))
                    and not lines[i + 1].lstrip().startswith(("OB0", "error", "warning", "info"))
                ):
                    problems.append(f"{where}: message runs over one line: {lines[i : i + 2]}")
        check_out = r["check"][1]
        if "good.glb  ok" not in check_out:
            problems.append(f"case {r['case']} ({r['format']}): good.glb not checked ok")
        if not r["good_baked"]:
            problems.append(
                f"case {r['case']} ({r['format']}): good.glb not baked: {r['bake'][1][-300:]!r}"
            )
    assert not problems, "\n".join(problems[:20])
