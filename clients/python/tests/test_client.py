"""The client against the real server on loopback: submit, follow, list, frames, download
(byte for byte what ``kinetrace render`` writes), cancel, retry, and errors."""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

import pytest

from kinetrace_client import ApiError, Client, Event, Frame, Job, JobFileError, collect_files
from kinetrace_client.files import escape_reason, gltf_references

from conftest import kinetrace_bin, make_job


@pytest.fixture()
def client(server):
    with Client(server.url, token=server.token) as c:
        yield c


def sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_a_job_is_submitted_followed_and_downloaded_byte_for_byte_as_the_cli_renders_it(client, tmp_path):
    # max_volume_change 0 fails every frame, so every frame has a check overlay to download.
    job_path = make_job(tmp_path / "job", frames="1-3", max_volume_change=0.0)
    job = client.submit(job_path, priority=70)
    assert isinstance(job, Job) and job.state in ("queued", "running") and job.priority == 70

    events = list(client.events(job.id))
    assert all(isinstance(e, Event) for e in events)
    kinds = [e.kind for e in events]
    assert kinds.count("frame_done") == 3, kinds
    assert events[-1].kind == "state" and events[-1].data["state"] == "completed", events[-1]
    assert [e.id for e in events] == sorted(e.id for e in events)

    job = client.job(job.id)
    assert job.finished and job.state == "completed" and job.exit_code == 3, job
    assert job.frames.done == 3 and job.frames.checks_failed == 3
    assert job.id in [j.id for j in client.jobs()]
    assert job.id in [j.id for j in client.jobs(state="completed")]

    frames = client.frames(job.id)
    assert [f.frame for f in frames] == [1, 2, 3] and all(isinstance(f, Frame) for f in frames)
    volume = [c for c in frames[0].checks if c.check == "volume"][0]
    assert not volume.passed and volume.values, volume
    assert all(f.checks_png_sha256 for f in frames)
    assert [f.frame for f in client.frames(job.id, passed=False)] == [1, 2, 3]
    assert client.frames(job.id, passed=True) == []

    got = client.download(job.id, tmp_path / "dl")
    names = sorted(p.name for p in got)
    assert "tiny.0001.checks.png" in names and "tiny.0003.exr" in names and "tiny.report.json" in names, names

    cli_out = tmp_path / "cli"
    subprocess.run([str(kinetrace_bin()), "render", str(job_path), "--out", str(cli_out), "--threads", "2"],
                   check=False, capture_output=True)
    for p in got:
        if p.suffix in (".exr", ".png"):
            assert sha256(p) == sha256(cli_out / p.name), f"{p.name} differs from the CLI's"
    assert not list((tmp_path / "dl").glob("*.part"))
    assert client.spec(job.id)["checks"]["max_volume_change"] == 0.0
    assert client.report(job.id)["job"] == "tiny"


def test_wait_returns_the_finished_job(client, tmp_path):
    job = client.submit(make_job(tmp_path / "job", frames="1-2"), wait=True)
    assert job.state == "completed" and job.exit_code == 0 and job.frames.done == 2, job
    assert client.frames(job.id)[0].checks_png_sha256 is None  # every check passed: no overlay


def test_cancel_then_retry_renders_the_rest(client, tmp_path):
    job = client.submit(make_job(tmp_path / "job", frames="1-40", spp=16), priority=0)
    canceled = client.cancel(job.id)
    assert canceled.id == job.id
    job = client.wait(job.id, timeout=120)
    assert job.state == "canceled", job
    with pytest.raises(ApiError) as e:
        client.cancel(job.id)
    assert e.value.status == 409 and "canceled" in e.value.error
    assert client.retry(job.id).state in ("queued", "running")
    assert client.cancel(job.id).id == job.id
    assert client.wait(job.id, timeout=120).state == "canceled"
    assert client.set_priority(job.id, 90).priority == 90


def test_errors_carry_the_server_s_problems(client, server, tmp_path):
    bad = make_job(tmp_path / "bad")
    doc = json.loads(bad.read_text())
    doc["render"]["spp"] = 0
    doc["render"]["width"] = 0
    bad.write_text(json.dumps(doc))
    with pytest.raises(ApiError) as e:
        client.submit(bad)
    assert e.value.status == 422 and len(e.value.errors) >= 2, e.value
    assert any(p["field"] == "render.spp" for p in e.value.problems), e.value.problems
    with pytest.raises(ApiError) as e:
        client.job("no-such-job")
    assert e.value.status == 404 and "no-such-job" in e.value.error
    with Client(server.url) as anonymous, pytest.raises(ApiError) as e:
        anonymous.jobs()
    assert e.value.status == 401
    with Client(server.url, token="wrong-token-0123456789") as wrong, pytest.raises(ApiError) as e:
        wrong.jobs()
    assert e.value.status == 401 and "wrong" in e.value.error


def test_the_file_list_follows_the_cli_s_rules(tmp_path):
    job = make_job(tmp_path / "job")
    text, files = collect_files(job)
    assert json.loads(text)["name"] == "tiny"
    assert [n for n, _ in files] == ["leg.rig.json", "walk.clip.json"]

    # A .gltf rig brings its buffers and images, resolved against its folder; data: URIs stay inline.
    (tmp_path / "g" / "rigs" / "tex").mkdir(parents=True)
    gltf = {"buffers": [{"uri": "mesh%20a.bin"}, {"uri": "data:application/octet-stream;base64,AAAA"}],
            "images": [{"uri": "tex/skin.png"}]}
    (tmp_path / "g" / "rigs" / "hero.gltf").write_text(json.dumps(gltf))
    (tmp_path / "g" / "rigs" / "mesh a.bin").write_bytes(b"\0" * 4)
    (tmp_path / "g" / "rigs" / "tex" / "skin.png").write_bytes(b"png")
    doc = {"version": 1, "name": "g", "rig": {"path": "./rigs//hero.gltf"}, "frames": "1",
           "clip": {"kind": "ik", "base": {"kind": "bvh", "path": "walk.bvh"}, "goals": []},
           "render": {"environment": {"type": "map", "path": "sky.exr"}}}
    (tmp_path / "g" / "walk.bvh").write_text("HIERARCHY")
    (tmp_path / "g" / "sky.exr").write_bytes(b"exr")
    (tmp_path / "g" / "g.job.json").write_text(json.dumps(doc))
    _, files = collect_files(tmp_path / "g" / "g.job.json")
    assert sorted(n for n, _ in files) == ["rigs/hero.gltf", "rigs/mesh a.bin", "rigs/tex/skin.png", "sky.exr", "walk.bvh"]

    for path, why in [("../x", "leaves its folder"), ("/etc/passwd", "absolute"), ("C:/x", "drive letter"),
                      ("a\\b", "backslash"), ("", "empty")]:
        assert why in escape_reason(path), path
    assert escape_reason("./a//b.bin") is None
    with pytest.raises(JobFileError) as e:
        gltf_references("rigs/hero.gltf", json.dumps({"buffers": [{"uri": "../../etc/passwd"}],
                                                      "images": [{"uri": "https://x/y.png"}]}).encode())
    assert "buffers[0].uri: '../../etc/passwd' leaves its folder" in str(e.value)
    assert "images[0].uri" in str(e.value) and "is a URL" in str(e.value)
    doc["rig"]["path"] = "/studio/fox.glb"
    (tmp_path / "g" / "g.job.json").write_text(json.dumps(doc))
    with pytest.raises(JobFileError) as e:
        collect_files(tmp_path / "g" / "g.job.json")
    assert "rig.path: '/studio/fox.glb' is an absolute path" in str(e.value)
