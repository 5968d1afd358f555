"""Batch rigging: the manifest's exact records, the same rigs as ``forcerig rig``, a bad file's
error, resuming (a second run skips everything and writes nothing), time limits that stop the
worker, exit statuses, and the same batch on a Dask cluster whose worker dies mid-batch."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import sys

import pytest
import trimesh

import forcerig
from forcerig import batch
from forcerig.cli import main
from forcerig.core.errors import InputError, MissingDependencyError, OptionError
from forcerig.export.gltf import glb_bytes
from forcerig.pipeline import make_options

RECORD_KEYS = ["input", "output", "input_sha256", "options_sha256", "status", "joints",
               "seconds", "error", "warnings"]


def make_tree(root, n_extra: int = 0):
    """in/capsule.ply, in/sub/bar.obj, in/bad.obj (not a mesh), and n_extra more capsules."""
    folder = root / "in"
    (folder / "sub").mkdir(parents=True)
    trimesh.creation.capsule(height=2.0, radius=0.4, count=[12, 12]).export(folder / "capsule.ply")
    trimesh.creation.box(extents=(3.0, 1.0, 1.0)).export(folder / "sub" / "bar.obj")
    (folder / "bad.obj").write_text("v 0 0 0\nthis is not a mesh\n")
    for k in range(n_extra):
        trimesh.creation.capsule(height=1.5 + 0.25 * k, radius=0.3,
                                 count=[10, 10]).export(folder / f"extra_{k}.ply")
    return folder


def snapshot(folder):
    return {os.path.relpath(os.path.join(d, f), folder): (os.stat(os.path.join(d, f)).st_mtime_ns,
                                                           open(os.path.join(d, f), "rb").read())
            for d, _, files in os.walk(folder) for f in files}


def manifest_records(out):
    with open(out / batch.MANIFEST_NAME, encoding="utf-8") as handle:
        return [json.loads(line) for line in handle]


def sha256(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def test_batch_manifest_records_outputs_and_a_bad_file(tmp_path):
    folder = make_tree(tmp_path)
    out = tmp_path / "out"
    paths = batch.find_meshes(folder)
    assert [os.path.relpath(p, folder) for p in paths] == ["bad.obj", "capsule.ply",
                                                           os.path.join("sub", "bar.obj")]
    run = forcerig.rig_many(paths, out, jobs=2)
    assert len(run) == 3 and run.n_skipped == 0
    results = {r.input: r for r in run}
    assert sorted(results) == sorted(paths)

    options_sha = batch.options_hash(make_options(), "glb")
    with pytest.raises(InputError) as bad:
        forcerig.load(str(folder / "bad.obj"))
    records = {r["input"]: r for r in manifest_records(out)}
    assert sorted(records) == ["bad.obj", "capsule.ply", "sub/bar.obj"]
    for name, record in records.items():
        assert list(record) == RECORD_KEYS
        source = folder / name
        assert record["input_sha256"] == sha256(source)
        assert record["options_sha256"] == options_sha
        assert isinstance(record["seconds"], float) and record["seconds"] > 0
        result = results[str(source)]
        assert (result.status, result.joints, result.error) == (
            record["status"], record["joints"], record["error"])
        if name == "bad.obj":
            assert record["status"] == "failed"
            assert record["error"] == str(bad.value)
            assert record["joints"] is None and record["output"] == "bad.glb"
            assert not (out / "bad.glb").exists()
            continue
        # The same rig, byte for byte, as rigging it here (and so as `forcerig rig`).
        expected = forcerig.rig(str(source))
        assert record["status"] == "ok" and record["error"] is None
        assert record["joints"] == expected.skeleton.n_joints
        assert record["output"] == os.path.splitext(name)[0] + ".glb"
        assert (out / record["output"]).read_bytes() == glb_bytes(expected)
    # Nothing else in the output folder: no temporary files.
    assert sorted(snapshot(out)) == ["capsule.glb", "manifest.jsonl", os.path.join("sub", "bar.glb")]


def test_second_run_skips_everything_and_writes_nothing_then_reruns_what_changed(tmp_path):
    folder = make_tree(tmp_path)
    (folder / "bad.obj").unlink()
    out = tmp_path / "out"
    paths = batch.find_meshes(folder)
    first = list(forcerig.rig_many(paths, out, jobs=1))
    assert [r.status for r in first] == ["ok", "ok"]
    before = snapshot(out)

    again = list(forcerig.rig_many(paths, out, jobs=1))
    assert [(r.status, r.joints, r.seconds) for r in again] == [
        ("skipped", r.joints, 0.0) for r in sorted(first, key=lambda r: paths.index(r.input))]
    assert snapshot(out) == before

    # A changed file is rigged again, and only it; so is every model under other options.
    trimesh.creation.capsule(height=3.0, radius=0.4, count=[12, 12]).export(folder / "capsule.ply")
    third = {r.input: r.status for r in forcerig.rig_many(paths, out, jobs=1)}
    assert third == {str(folder / "capsule.ply"): "ok", str(folder / "sub" / "bar.obj"): "skipped"}
    fourth = [r.status for r in forcerig.rig_many(paths, out, jobs=1, voxel_size=1 / 48)]
    assert fourth == ["ok", "ok"]
    records = manifest_records(out)
    assert len(records) == 2 + 1 + 2
    assert sorted(r["input"] for r in records[3:]) == ["capsule.ply", "sub/bar.obj"]
    assert records[2]["input"] == "capsule.ply" and records[2]["input_sha256"] == sha256(
        folder / "capsule.ply")
    assert {r["options_sha256"] for r in records[3:]} == {
        batch.options_hash(make_options(voxel_size=1 / 48), "glb")}
    # The last record of each input decides: a missing output is rigged again.
    (out / "sub" / "bar.glb").unlink()
    fifth = {r.input: r.status for r in forcerig.rig_many(paths, out, jobs=1, voxel_size=1 / 48)}
    assert fifth == {str(folder / "capsule.ply"): "skipped", str(folder / "sub" / "bar.obj"): "ok"}


def test_a_timeout_stops_the_model_and_the_batch_goes_on(tmp_path):
    folder = make_tree(tmp_path)
    (folder / "bad.obj").unlink()
    out = tmp_path / "out"
    paths = batch.find_meshes(folder)
    results = list(forcerig.rig_many(paths, out, jobs=1, timeout=0.001))
    assert sorted((r.status, r.error, r.joints) for r in results) == [
        ("timeout", "took over 0.001 s: stopped (see --timeout)", None)] * 2
    assert sorted(snapshot(out)) == ["manifest.jsonl"]
    assert [r["status"] for r in manifest_records(out)] == ["timeout", "timeout"]
    # Timed-out models are not done: the next run rigs them.
    assert sorted(r.status for r in forcerig.rig_many(paths, out, jobs=2)) == ["ok", "ok"]


def test_cli_batch_lines_and_exit_status(tmp_path, capsys):
    folder = make_tree(tmp_path)
    out = tmp_path / "out"
    status = main(["batch", str(folder), "-o", str(out), "--jobs", "2"])
    stdout, stderr = capsys.readouterr()
    assert status == 1, stderr
    lines = stdout.splitlines()
    records = {r["input"]: r for r in manifest_records(out)}
    assert sorted(lines[:3]) == sorted([
        f"failed   {records['bad.obj']['error']}",
        f"ok       {folder / 'capsule.ply'} -> {out / 'capsule.glb'}: "
        f"{records['capsule.ply']['joints']} joints, {records['capsule.ply']['seconds']:.2f} s",
        f"ok       {folder / 'sub' / 'bar.obj'} -> {out / 'sub' / 'bar.glb'}: "
        f"{records['sub/bar.obj']['joints']} joints, {records['sub/bar.obj']['seconds']:.2f} s",
    ])
    assert lines[3].startswith("batch:    2 rigged, 1 failed, 0 timed out, 0 skipped (done "
                               "before) in ")
    assert len(lines) == 4

    (folder / "bad.obj").unlink()
    status = main(["batch", str(folder), "-o", str(out), "-q"])
    stdout, stderr = capsys.readouterr()
    assert (status, stdout) == (0, "")
    status = main(["batch", str(folder), "-o", str(out), "--redo", "--format", "json", "-q"])
    assert status == 0
    records = manifest_records(out)
    assert [r["status"] for r in records[-2:]] == ["ok", "ok"]
    skeleton = json.loads((out / "capsule.json").read_text())
    assert len(skeleton["names"]) == records[-2 if records[-2]["input"] == "capsule.ply" else -1][
        "joints"]


def test_cli_batch_refuses_an_empty_or_missing_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["batch", str(tmp_path / "empty"), "-o", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"forcerig: error: {tmp_path / 'empty'}: holds no mesh "
                                       "file (OBJ, PLY, STL, OFF, GLB or glTF)\n")
    assert main(["batch", str(tmp_path / "nope"), "-o", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == f"forcerig: error: {tmp_path / 'nope'}: no such folder\n"
    folder = make_tree(tmp_path)
    assert main(["batch", str(folder), "-o", str(tmp_path / "out"), "--jobs", "0"]) == 2
    assert capsys.readouterr().err == ("forcerig: error: jobs must be a whole number of at least "
                                       "1, got 0\n")
    assert not (tmp_path / "out").exists()


def test_outputs_mirror_inputs_never_overwrite_one_and_skip_the_output_folder(tmp_path):
    folder = tmp_path / "in"
    (folder / ".hidden").mkdir(parents=True)
    mesh = trimesh.creation.capsule(height=2.0, radius=0.4, count=[12, 12])
    mesh.export(folder / "a.obj")
    mesh.export(folder / "a.ply")
    mesh.export(folder / "b.glb")
    mesh.export(folder / ".hidden" / "c.obj")
    (folder / "notes.txt").write_text("not a mesh")
    (folder / "out").mkdir()
    mesh.export(folder / "out" / "old.glb")
    paths = batch.find_meshes(folder, exclude=folder / "out")
    assert [os.path.basename(p) for p in paths] == ["a.obj", "a.ply", "b.glb"]
    run = forcerig.rig_many(paths, folder / "out")
    assert [os.path.relpath(p, folder / "out") for p in run.outputs] == [
        "a.obj.glb", "a.ply.glb", "b.glb"]

    # Rigging into the input folder itself: b.glb would be overwritten, so it is refused.
    original = (folder / "b.glb").read_bytes()
    results = {os.path.basename(r.input): r for r in forcerig.rig_many(paths, folder, jobs=2)}
    assert results["b.glb"].status == "failed"
    assert results["b.glb"].error == (f"{folder / 'b.glb'}: the output would overwrite an input; "
                                      "choose another output folder")
    assert (folder / "b.glb").read_bytes() == original
    assert results["a.obj"].status == results["a.ply"].status == "ok"


def test_bad_arguments(tmp_path, monkeypatch):
    folder = make_tree(tmp_path)
    paths = batch.find_meshes(folder)
    with pytest.raises(OptionError, match="jobs must be a whole number of at least 1, got 0"):
        forcerig.rig_many(paths, tmp_path / "o", jobs=0)
    with pytest.raises(OptionError, match="timeout must be a positive number of seconds, got -1"):
        forcerig.rig_many(paths, tmp_path / "o", timeout=-1)
    with pytest.raises(OptionError, match="is given twice"):
        forcerig.rig_many(paths + paths[:1], tmp_path / "o")
    with pytest.raises(OptionError, match="unknown option 'voxelsize'"):
        forcerig.rig_many(paths, tmp_path / "o", voxelsize=0.1)
    (tmp_path / "file").write_text("")
    with pytest.raises(OptionError, match="it is not a folder"):
        forcerig.rig_many(paths, tmp_path / "file")
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(MissingDependencyError, match=r"pip install 'forcerig\[dask\]'"):
        forcerig.rig_many(paths, tmp_path / "o", dask="local")


# ---------------------------------------------------------------------------------------------
# Dask


@pytest.fixture(scope="module")
def dask_cluster():
    distributed = pytest.importorskip("distributed")
    import dask

    # Workers that may start processes (for the time limit), also when the nanny restarts one.
    with dask.config.set({"distributed.worker.daemon": False}):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
        client = distributed.Client(cluster)
        yield client
        client.close()
        cluster.close()


def test_dask_batch_survives_a_worker_dying_mid_batch(dask_cluster, tmp_path):
    client = dask_cluster
    folder = make_tree(tmp_path, n_extra=6)
    (folder / "bad.obj").unlink()
    out = tmp_path / "out"
    paths = batch.find_meshes(folder)
    pids = client.run(os.getpid)
    killed = []
    results = []
    for result in forcerig.rig_many(paths, out, dask=client):
        results.append(result)
        if len(results) == 1:
            # A worker running a model dies at once, with no clean-up, as in a crash.
            busy = [address for address, keys in client.processing().items() if keys]
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(busy[0])
    assert len(killed) == 1
    assert pids[killed[0]] not in client.run(os.getpid).values()  # it died (and was replaced)
    assert sorted(r.input for r in results) == sorted(paths)
    assert {r.status for r in results} == {"ok"}
    records = manifest_records(out)
    assert sorted(r["input"] for r in records) == sorted(
        os.path.relpath(p, folder).replace(os.sep, "/") for p in paths)
    assert {r["status"] for r in records} == {"ok"}
    for record in records:
        expected = forcerig.rig(str(folder / record["input"]))
        assert (out / record["output"]).read_bytes() == glb_bytes(expected)
        assert record["joints"] == expected.skeleton.n_joints
    # Resumable on the cluster too: nothing left to do.
    assert {r.status for r in forcerig.rig_many(paths, out, dask=client)} == {"skipped"}


def test_dask_time_limit_and_bad_file(dask_cluster, tmp_path):
    folder = make_tree(tmp_path)
    out = tmp_path / "out"
    paths = batch.find_meshes(folder)
    results = {os.path.basename(r.input): r
               for r in forcerig.rig_many(paths, out, dask=dask_cluster, timeout=0.001)}
    assert results["capsule.ply"].status == results["bar.obj"].status == "timeout", [(r.status, r.error) for r in results.values()]
    assert not (out / "capsule.glb").exists() and not (out / "sub" / "bar.glb").exists()
    results = {os.path.basename(r.input): r
               for r in forcerig.rig_many(paths, out, dask=dask_cluster, timeout=120)}
    with pytest.raises(InputError) as bad:
        forcerig.load(str(folder / "bad.obj"))
    assert (results["bad.obj"].status, results["bad.obj"].error) == ("failed", str(bad.value))
    assert results["capsule.ply"].status == results["bar.obj"].status == "ok"


def test_a_models_warnings_go_to_the_manifest_and_the_report(tmp_path, capsys):
    folder = tmp_path / "in"
    folder.mkdir()
    body = trimesh.creation.capsule(height=2.0, radius=0.4, count=[12, 12])
    speck = trimesh.creation.icosphere(1, radius=0.004)
    speck.apply_translation([0.0, 0.0, 1.6])  # apart from the body
    trimesh.util.concatenate([body, speck]).export(folder / "speck.ply")
    source = str(folder / "speck.ply")
    with pytest.warns(Warning) as caught:
        forcerig.rig(source)
    expected = sorted({str(w.message) for w in caught})
    assert any("moves with the nearest joint" in text for text in expected)
    assert main(["batch", str(folder), "-o", str(tmp_path / "out"), "--jobs", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert manifest_records(tmp_path / "out")[0]["warnings"] == expected
    assert lines[1:1 + len(expected)] == [f"warning  {text}" for text in expected]


def test_cli_batch_on_a_local_dask_cluster(tmp_path, capsys):
    pytest.importorskip("distributed")
    folder = make_tree(tmp_path)
    out = tmp_path / "out"
    status = main(["batch", str(folder), "-o", str(out), "--dask", "local", "--jobs", "1",
                   "--timeout", "300"])
    stdout, stderr = capsys.readouterr()
    assert status == 1, stderr
    records = {r["input"]: r["status"] for r in manifest_records(out)}
    assert records == {"bad.obj": "failed", "capsule.ply": "ok", "sub/bar.obj": "ok"}
    assert stdout.splitlines()[-1].startswith("batch:    2 rigged, 1 failed, 0 timed out")


def test_an_unwritable_output_fails_that_model_only(tmp_path):
    folder = make_tree(tmp_path)
    (folder / "bad.obj").unlink()
    out = tmp_path / "out"
    out.mkdir()
    (out / "sub").write_text("a file where the folder sub/ should go")
    results = {os.path.basename(r.input): r for r in
               forcerig.rig_many(batch.find_meshes(folder), out, jobs=1)}
    assert results["capsule.ply"].status == "ok"
    assert (results["bar.obj"].status, results["bar.obj"].error) == (
        "failed", f"cannot write {out / 'sub'}: File exists")


def test_a_killed_workers_temporary_file_is_removed(tmp_path):
    (tmp_path / "sub").mkdir()
    left = [tmp_path / "sub" / ".a.glb.k2j4_x.tmp", tmp_path / "sub" / ".a.glb.99.tmp"]
    kept = [tmp_path / "sub" / "a.glb", tmp_path / "sub" / ".b.glb.k2j4_x.tmp",
            tmp_path / "sub" / ".a.glb.tmp"]
    for path in left + kept:
        path.write_bytes(b"x")
    batch._remove_partial(str(tmp_path / "sub" / "a.glb"))
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == sorted(p.name for p in kept)


def test_a_one_joint_model_fails_in_the_batch_unless_allowed(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    trimesh.creation.icosphere(2).export(folder / "ball.obj")
    out = tmp_path / "out"
    [refused] = list(forcerig.rig_many([folder / "ball.obj"], out, jobs=1))
    assert refused.status == "failed" and "not a usable rig" in refused.error
    assert not (out / "ball.glb").exists()
    [allowed] = list(forcerig.rig_many([folder / "ball.obj"], out, jobs=1,
                                       allow_single_joint=True))
    assert allowed.status == "ok" and allowed.joints == 1
    assert (out / "ball.glb").is_file()


def test_ray_threads_follow_the_environment(monkeypatch):
    from forcerig.core.defaults import THREADS_VARIABLE, ray_threads

    monkeypatch.delenv(THREADS_VARIABLE, raising=False)
    default = max(1, min(8, os.cpu_count() or 1))
    assert ray_threads() == default
    monkeypatch.setenv(THREADS_VARIABLE, "3")
    assert ray_threads() == 3
    for bad in ("0", "-2", "two", ""):
        monkeypatch.setenv(THREADS_VARIABLE, bad)
        assert ray_threads() == default


def test_each_batch_worker_casts_on_its_share_of_the_cores(monkeypatch):
    from forcerig.core.defaults import THREADS_VARIABLE

    monkeypatch.delenv(THREADS_VARIABLE, raising=False)
    pool = batch._process_pool(2)
    try:
        seen = pool.schedule(os.getenv, args=(THREADS_VARIABLE,)).result(timeout=120)
    finally:
        pool.stop()
        pool.join()
    assert seen == str(max(1, (os.cpu_count() or 1) // 2))
