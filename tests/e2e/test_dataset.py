"""The data-set benchmark (benchmarks/dataset.py): a tiny end-to-end run
through cageloop batch gives rows with every metric, measured in the plan's
world frame."""

import json
from pathlib import Path

import numpy as np
import pytest






def test_a_tiny_run_plans_through_batch_and_gives_rows_with_every_metric(dataset_bench, tmp_path):
    rows_file = tmp_path / "rows.jsonl"
    markdown = tmp_path / "dataset.md"
    out = tmp_path / "dataset"
    args = ["--families", "torus", "blob", "--sizes", "0.15", "--resolution", "24", "--jobs", "1",
            "--backend", "process", "--out", str(out),
            "--rows", str(rows_file), "--markdown", str(markdown), "--only", "torus-04-a0.34", "blob-00-noisy"]
    assert dataset_bench.main(args) == 0
    # the batch's files: one turned mesh per object, one plan per object and size, its summary
    meshes = sorted(p.name for p in (out / "meshes").glob("*.obj"))
    assert meshes == ["blob-00-noisy.obj", "torus-04-a0.34.obj"]
    plans = out / "plans-0.15"
    assert len(list(plans.glob("*.json"))) == 2 and (plans / "summary.csv").is_file()
    rows = [json.loads(line) for line in rows_file.read_text().splitlines()]
    assert [r["object"] for r in rows] == ["torus-04-a0.34", "blob-00-noisy"]
    for row in rows:
        for name in ("failure", "n_loops", "fp_all", "fp_feasible", "worst_margin_mm", "linked_any",
                     "linked_admitting", "linked_admitting_good", "seconds", "rope_spurious", "admitting",
                     "repaired", "unverified", "slid_off", "pose", "transform", "plan_file"):
            assert name in row, name
        assert not row["failure"], row["error"]
        doc = json.loads(Path(row["plan_file"]).read_text())
        assert doc["input"]["source"] == str((out / "meshes" / f"{row['object']}.obj").resolve())
        # the exact mesh in the plan's world frame stands on the plan's table
        truth, _ = dataset_bench.world_truth(Path(doc["input"]["source"]), doc)
        normal, offset = np.asarray(row["support"][:3]), row["support"][3]
        assert (truth.vertices @ normal - offset).min() == pytest.approx(0.0, abs=1e-6)  # n·x = d
        for loop, planned in zip(row["loops"], doc["loops"]):
            assert {"clearance", "fp", "links", "rope", "stable", "feasible", "repaired"} <= set(loop)
            assert loop["fp"] == (loop["clearance"] < row["r"] - row["tol"])
            # measured in the same frame as the planner's own check: they agree
            assert loop["clearance"] == pytest.approx(planned["clearance"], abs=row["tol"])
    torus_row, blob_row = rows
    assert torus_row["genus"] == 1 and torus_row["admitting"]
    assert all(loop["links"] is None for loop in blob_row["loops"]) and not blob_row["admitting"]
    text = markdown.read_text()
    assert "| **total** |" in text and "Command:" in text and "commit" in text
    # --resume keeps the rows and measures nothing new; the batch plans nothing new
    before = {p.name: p.stat().st_mtime_ns for p in plans.glob("*.json")}
    assert dataset_bench.main(args + ["--resume"]) == 0
    assert len(rows_file.read_text().splitlines()) == 2
    assert {p.name: p.stat().st_mtime_ns for p in plans.glob("*.json")} == before
