"""``cageloop batch`` without planning: gathering its inputs, and a worker
recording an internal error with its type."""

import trimesh

from cageloop.cli.batch import gather, job_id, plan_one


def test_gather_reads_folders_globs_and_list_files(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for folder in (a, b, a / "deeper"):
        folder.mkdir()
        trimesh.creation.box((0.05, 0.05, 0.05)).export(folder / "mug.stl")
    (a / ".hidden.obj").write_text("")
    (tmp_path / "objects.lst").write_text("# relative to this file\na/mug.stl\nb\n  sphere  \n")
    jobs = gather([str(tmp_path / "objects.lst"), str(a), str(tmp_path / "*/mug.stl"), "torus", "sphere"])
    sources = [j.source for j in jobs]
    assert sources == sorted({str(a / "mug.stl"), str(b / "mug.stl"), "sphere", "torus"})
    ids = [j.id for j in jobs]
    assert len(set(ids)) == len(ids) and {"sphere", "torus"} <= set(ids)
    assert all(i.startswith("mug-") for i in ids if i not in ("sphere", "torus"))  # same stem, different hash
    assert gather([str(tmp_path / "**" / "*.stl")]) != gather([str(tmp_path / "*" / "*.stl")])  # ** recurses
    assert job_id(str(a / "mug.stl")) == job_id(str(a / "mug.stl"))


def test_a_worker_records_internal_errors_with_their_type():
    outcome = plan_one("torus", {"no_such_option": 1})
    assert outcome.text is None and outcome.error.startswith("internal error: TypeError: ")
