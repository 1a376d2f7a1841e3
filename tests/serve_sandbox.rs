//! End to end: a job reads only its own folder (and the server's asset roots), whatever its
//! files are called, and a job whose memory estimate is over the limit is refused before any
//! work, by the service (422) and by `kinetrace render` / `validate` (exit 2).

use crate::common;
use crate::server_harness;

use std::path::Path;
use std::time::Duration;

use common::*;
use server_harness::*;

/// Every URI that must never be followed, as a buffer's `uri`.
const HOSTILE: [&str; 4] = ["/etc/passwd", "/proc/self/environ", "../../x", "file:///etc/passwd"];

/// A glTF document with one buffer (`byteLength` 1: the size the audit used to get a job
/// accepted) and one image, as JSON.
fn gltf_json(buffer_uri: &str, image_uri: Option<&str>) -> Vec<u8> {
    let mut doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": buffer_uri, "byteLength": 1}],
        "nodes": [{"name": "root"}], "scenes": [{"nodes": [0]}], "scene": 0
    });
    if let Some(i) = image_uri {
        doc["images"] = serde_json::json!([{ "uri": i }]);
    }
    doc.to_string().into_bytes()
}

/// The same document as a binary glTF: the 12-byte header and one JSON chunk.
fn glb(json: &[u8]) -> Vec<u8> {
    let mut chunk = json.to_vec();
    while !chunk.len().is_multiple_of(4) {
        chunk.push(b' ');
    }
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend((12 + 8 + chunk.len() as u32).to_le_bytes());
    out.extend((chunk.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&chunk);
    out
}

/// The tiny job with `edit` applied, as JSON bytes.
fn job_doc(job: &Path, edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(job).unwrap()).unwrap();
    edit(&mut v);
    serde_json::to_vec_pretty(&v).unwrap()
}

fn errors(v: &serde_json::Value) -> Vec<String> {
    v["errors"].as_array().unwrap().iter().map(|e| e.as_str().unwrap().to_string()).collect()
}

#[test]
fn glb_and_disguised_gltf_uris_leaving_the_upload_are_refused_at_submission() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1", 16, 12, 1);
    let server = Server::start(&tmp.path().join("data"), &[], None);
    let glb_job = job_doc(&job, |j| {
        j["rig"]["path"] = "x.glb".into();
        j["clip"] = serde_json::json!({ "kind": "rest" });
    });
    for uri in HOSTILE {
        // A real GLB, and glTF text under the name x.glb: judged by content, not by name.
        for (what, bytes) in [("GLB", glb(&gltf_json(uri, None))), ("glTF text", gltf_json(uri, None))] {
            let (s, v) = server.submit(&[("job", glb_job.clone()), ("x.glb", bytes)], &[]);
            assert_eq!(s, 422, "{what} with buffer uri {uri}: {v}");
            let e = errors(&v);
            assert!(
                e.iter().any(|m| m.starts_with(&format!("x.glb: buffers[0].uri: '{uri}' "))),
                "{what} {uri}: {e:?}"
            );
            assert_eq!(v["problems"][0]["field"], "buffers[0].uri", "{v}");
            // Nothing about the target leaks: no size, no existence.
            assert!(!v.to_string().contains("bytes but"), "{v}");
        }
    }
    // A glTF part under a neutral name, named by the job as its rig: scanned too.
    let bin_job = job_doc(&job, |j| {
        j["rig"]["path"] = "model.bin".into();
        j["clip"] = serde_json::json!({ "kind": "rest" });
    });
    let (s, v) = server.submit(&[("job", bin_job), ("model.bin", gltf_json("/etc/passwd", None))], &[]);
    assert_eq!(s, 422, "{v}");
    // An image pointing at a PNG outside the upload.
    let png = tmp.path().join("outside.png");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\n").unwrap();
    let image = png.display().to_string();
    let bytes = glb(&gltf_json("data:application/octet-stream;base64,AAAA", Some(&image)));
    let (s, v) = server.submit(&[("job", glb_job.clone()), ("x.glb", bytes)], &[]);
    assert_eq!(s, 422, "{v}");
    assert!(
        errors(&v).iter().any(|m| m.starts_with(&format!("x.glb: images[0].uri: '{image}' is an absolute path"))),
        "{v}"
    );
}

#[test]
fn render_and_validate_of_a_job_reading_outside_its_folder_exit_2_naming_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("job");
    let job = tiny_job(&dir, "1", 16, 12, 1);
    let outside = tmp.path().join("outside");
    std::fs::create_dir_all(&outside).unwrap();
    std::fs::write(outside.join("secret.png"), b"\x89PNG\r\n\x1a\nsecret").unwrap();
    std::fs::write(
        &job,
        job_doc(&job, |j| {
            j["rig"]["path"] = "x.glb".into();
            j["clip"] = serde_json::json!({ "kind": "rest" });
        }),
    )
    .unwrap();
    let run_both = |what: &str, want: &str, field: &str| {
        for cmd in ["render", "validate"] {
            let o = run(&[cmd, job.to_str().unwrap()]);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{cmd} {what}: {err}");
            assert!(err.contains(&format!("x.glb: {field}: ")) && err.contains(want), "{cmd} {what}: {err}");
            assert!(!err.contains("bytes but"), "{err}");
        }
    };
    for uri in HOSTILE {
        std::fs::write(dir.join("x.glb"), glb(&gltf_json(uri, None))).unwrap();
        run_both(uri, &format!("'{uri}'"), "buffers[0].uri");
        // glTF text under the .glb name: the same.
        std::fs::write(dir.join("x.glb"), gltf_json(uri, None)).unwrap();
        run_both(uri, &format!("'{uri}'"), "buffers[0].uri");
    }
    // A symlink in the job folder that leads outside: refused as an image and as a buffer.
    std::os::unix::fs::symlink(outside.join("secret.png"), dir.join("skin.png")).unwrap();
    std::fs::write(dir.join("x.glb"), glb(&gltf_json("data:application/octet-stream;base64,AAAA", Some("skin.png"))))
        .unwrap();
    run_both("an image symlink", "outside the job's folder", "images[0].uri");
    std::fs::write(dir.join("x.glb"), glb(&gltf_json("skin.png", None))).unwrap();
    run_both("a buffer symlink", "outside the job's folder", "buffers[0].uri");
}

#[test]
fn a_symlinked_rig_leading_outside_the_job_folder_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("job");
    let job = tiny_job(&dir, "1", 16, 12, 1);
    let outside = tmp.path().join("outside");
    std::fs::create_dir_all(&outside).unwrap();
    std::fs::rename(dir.join("leg.rig.json"), outside.join("leg.rig.json")).unwrap();
    std::os::unix::fs::symlink(outside.join("leg.rig.json"), dir.join("leg.rig.json")).unwrap();
    let o = run(&["render", job.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("rig.path: 'leg.rig.json' leads outside the job's folder"), "{err}");
}

#[test]
fn a_job_over_the_memory_limit_is_refused_at_submission_and_by_render() {
    let tmp = tempfile::tempdir().unwrap();
    // The leg-walk job at 16384x16384, one sample, one frame: far under `--max-job-samples`,
    // and about 32 GB of film and buffers.
    let job = tiny_job(&tmp.path().join("job"), "1", 16384, 16384, 1);
    let server = Server::start(&tmp.path().join("data"), &["--max-job-memory", "6G"], None);
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 422, "{v}");
    let e = errors(&v).join("\n");
    assert!(e.contains("max_job_memory: the job needs an estimated 3"), "{e}");
    assert!(e.contains("GiB") && e.contains("over the limit of 6.0 GiB") && e.contains("16384x16384"), "{e}");
    let config = server.get_json("/v1/config");
    assert_eq!(config["max_job_memory"], 6u64 << 30, "{config}");
    // The same job small enough is accepted by the same server.
    let small = tiny_job(&tmp.path().join("small"), "1", 16, 12, 1);
    let (s, v) = server.submit(&tiny_parts(&small), &[]);
    assert_eq!(s, 201, "{v}");

    for cmd in ["render", "validate"] {
        let o = run(&[cmd, job.to_str().unwrap(), "--max-job-memory", "6G"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("--max-job-memory: the job needs an estimated 3") && err.contains("6.0 GiB"), "{err}");
    }
    let o = run(&["render", job.to_str().unwrap(), "--max-job-memory", "lots"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn files_under_an_asset_root_are_read_in_place_and_not_uploaded() {
    let tmp = tempfile::tempdir().unwrap();
    let library = tmp.path().join("library");
    let job = tiny_job(&library, "1-2", 16, 12, 1);
    std::fs::remove_file(&job).unwrap();
    let elsewhere = tmp.path().join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::copy(library.join("leg.rig.json"), elsewhere.join("leg.rig.json")).unwrap();
    std::os::unix::fs::symlink(elsewhere.join("leg.rig.json"), library.join("escape.rig.json")).unwrap();
    let root = library.canonicalize().unwrap();
    let server = Server::start(&tmp.path().join("data"), &["--asset-root", root.to_str().unwrap()], None);
    let config = server.get_json("/v1/config");
    assert_eq!(config["asset_roots"], serde_json::json!([root.display().to_string()]), "{config}");

    // A job folder of its own that names the library's rig and clip by absolute path.
    let user = tmp.path().join("user");
    let base = tiny_job(&user, "1-2", 16, 12, 1);
    std::fs::remove_file(user.join("leg.rig.json")).unwrap();
    std::fs::remove_file(user.join("walk.clip.json")).unwrap();
    let named = |rig: &Path| {
        job_doc(&base, |j| {
            j["rig"]["path"] = rig.display().to_string().into();
            j["clip"]["path"] = root.join("walk.clip.json").display().to_string().into();
        })
    };
    let job = user.join("library.job.json");
    std::fs::write(&job, named(&root.join("leg.rig.json"))).unwrap();
    let (s, v) = server.submit(&[("job", std::fs::read(&job).unwrap())], &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    let done = server.wait_state(&id, "completed", Duration::from_secs(120));
    assert_eq!(done["exit_code"], 0, "{done}");
    let (s, exr) = server.get(&format!("/v1/jobs/{id}/frames/2"));
    assert_eq!(s, 200);
    assert!(exr.starts_with(&[0x76, 0x2f, 0x31, 0x01]), "an EXR");

    // `kinetrace submit` sends only the job: a part named by an absolute path would be refused.
    let o = kinetrace().args(["submit", job.to_str().unwrap(), "--server", &server.url, "--wait"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));

    // Outside every root: refused as before, through `..` and through a symlink too.
    for rig in [elsewhere.join("leg.rig.json"), root.join("../elsewhere/leg.rig.json"), root.join("escape.rig.json")] {
        let (s, v) = server.submit(&[("job", named(&rig))], &[]);
        assert_eq!(s, 422, "{}: {v}", rig.display());
        let e = errors(&v).join("\n");
        assert!(e.contains("job: rig.path: '") && e.contains("asset root"), "{}: {e}", rig.display());
    }
}

#[test]
fn the_memory_limit_is_checked_again_before_a_job_renders() {
    // Accepted under a generous limit, then the server restarts with a smaller one before the
    // job has finished: the worker refuses it with the same words instead of rendering it.
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let job = tiny_job(&tmp.path().join("job"), "1-40", 1024, 1024, 1);
    let mut server = Server::start(&data, &["--max-job-memory", "4G"], None);
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    server.kill9();
    let server = Server::start(&data, &["--max-job-memory", "64M"], None);
    let j = server.wait_state(&id, "failed", Duration::from_secs(60));
    assert_eq!(j["exit_code"], 2, "{j}");
    let error = j["error"].as_str().unwrap();
    assert!(error.contains("max_job_memory: the job needs an estimated") && error.contains("64.0 MiB"), "{error}");
}
