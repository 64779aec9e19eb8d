"""`bench`: sweeps, caching of bakes, the result files, the Pareto front."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from outlinebake.bench import BenchRun, best_settings, pareto_front, parse_sweep, plan_points
from outlinebake.cli import main
from outlinebake.errors import InputError


def test_sweeps_parse_and_plan():
    assert parse_sweep("offset=paper,miter") == ("offset", ["paper", "miter"])
    assert parse_sweep("samples=4,8") == ("samples", [4, 8])
    assert parse_sweep("extent=0.1,0.2") == ("extent", [0.1, 0.2])
    assert parse_sweep("crease_angle=20") == ("crease-angle", [20.0])
    for bad in ("nokey", "colour=red", "samples=four", "counting=zmid", "offset="):
        with pytest.raises(InputError):
            parse_sweep(bad)
    sweeps = [("offset", ["paper", "miter"]), ("samples", [4, 8])]
    assert plan_points(sweeps) == [
        {},
        {"offset": "paper"},
        {"offset": "miter"},
        {"samples": 4},
        {"samples": 8},
    ]
    assert len(plan_points(sweeps, grid=True)) == 4


def test_pareto_front():
    t = np.array([1.0, 2.0, 3.0, 1.5, 4.0])
    a = np.array([0.5, 0.9, 0.8, 0.4, 1.0])
    assert pareto_front(t, a).tolist() == [0, 1, 4]


def test_bench_writes_table_csv_json_and_plot(tmp_path, capsys):
    out = tmp_path / "bench"
    args = [
        "bench",
        "builtin:boxes_on_floor",
        "builtin:box_room",
        "--sweep",
        "concave=ignore,split",
        "--sweep",
        "counting=zpass",
        "--size",
        "160x112",
        "--repeat",
        "2",
        "--reference-samples",
        "8",
        "-o",
        str(out),
        "--no-config",
    ]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "| scene | point |" in printed and "least OdSSAO time" in printed
    assert "| OdSSAO + blur avg ms |" in printed and "frame/full with blur" in printed
    assert {p.name for p in out.iterdir()} >= {
        "results.csv",
        "results.json",
        "results.md",
        "pareto.png",
    }
    rows = list(csv.DictReader((out / "results.csv").open()))
    data = json.loads((out / "results.json").read_text())
    # concave=split is the default: measured once per scene, not twice
    assert len(rows) == len(data["rows"]) == 2 * 3
    by = {(r["scene"], r["point"]): r for r in data["rows"]}
    room_split, room_ignore = by[("box_room", "defaults")], by[("box_room", "concave=ignore")]
    assert room_split["recall"] > 0.95 > room_ignore["recall"]
    # the zpass point shares the default bake: its preprocessing came from the cache
    assert by[("box_room", "counting=zpass")]["preprocess_cached"] is True
    assert room_split["outline_triangles"] > room_ignore["outline_triangles"]
    for r in data["rows"]:
        assert r["full_avg_ms"] > 0 and r["odssao_worst_ms"] >= r["odssao_avg_ms"] > 0
        # the blur-included columns beside the paper's
        assert r["odssao_blurred_worst_ms"] >= r["odssao_blurred_avg_ms"] > r["odssao_avg_ms"]
        assert r["full_blurred_avg_ms"] > r["full_avg_ms"]
        assert r["odssao_blurred_over_full_blurred"] > 0
        assert 0 <= r["coverage_pixels"] <= 1
    if "recall_rt" in data["rows"][0]:
        assert room_split["recall_rt"] >= 0.95
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["bench", "builtin:nope", "-o", str(out)]) == 2
    assert main(["bench", "builtin:corridor", "--sweep", "bogus=1", "-o", str(out)]) == 2


def test_the_best_setting_is_ranked_by_a_ratio_of_the_same_frames():
    """A point measured while the machine was quiet has the least milliseconds, but
    the ratio to its own full AO is what the setting changes."""

    def row(point, odssao_ms, full_ms, blurred_ratio, recall=1.0):
        return {
            "scene": "s",
            "point": point,
            "recall": recall,
            "odssao_avg_ms": odssao_ms,
            "full_avg_ms": full_ms,
            "odssao_over_full": odssao_ms / full_ms,
            "odssao_blurred_over_full_blurred": blurred_ratio,
        }

    run = BenchRun(
        rows=[
            row("defaults", 40.0, 80.0, 0.45),  # a loaded moment: slow, but 0.5 of full AO
            row("quiet", 30.0, 40.0, float("nan")),  # quiet: fewer ms, 0.75 of full AO
            row("inaccurate", 10.0, 80.0, 0.1, recall=0.5),
        ]
    )
    assert best_settings(run)["s"]["point"] == "defaults"
    with_blur = best_settings(run, key="odssao_blurred_over_full_blurred")
    assert with_blur["s"]["point"] == "defaults"  # NaN ranks last, recall 0.5 not at all
    assert best_settings(run, min_recall=0.99)["s"]["point"] == "defaults"
    assert best_settings(BenchRun(rows=[row("x", 1.0, 2.0, 0.5, recall=0.1)]))["s"] is None
