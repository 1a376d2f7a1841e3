//! End to end: a served frame's outputs are the CLI's. The check overlay
//! (`?format=checks`) is the CLI's `<stem>.checks.png` byte for byte, a frame without one
//! answers 404 with the reason, the frames page lists the overlay and the validation masks
//! the EXR carries, each mask is served as a matte made from its channel, and `kinetrace
//! submit --download` brings the overlays with the rest.

use crate::common::{read_exr, run, stderr};
use crate::server_harness::*;

use std::time::Duration;

/// The tiny job with volume limits of 0: the leg's volume moves on every walking frame, so
/// frames fail and get an overlay, painted where the local volume moved (a frame that kept
/// its volume exactly would pass and have none; the test takes either, as long as some frame
/// failed).
fn failing_job(dir: &std::path::Path) -> std::path::PathBuf {
    let job = tiny_job(dir, "1-3", 40, 30, 2);
    let mut doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&job).unwrap()).unwrap();
    doc["checks"]["max_volume_change"] = 0.0.into();
    doc["checks"]["max_local_volume_change"] = 0.0.into();
    std::fs::write(&job, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    job
}

#[test]
fn the_check_overlay_is_served_byte_for_byte_listed_with_the_masks_and_downloaded_by_submit() {
    let tmp = tempfile::tempdir().unwrap();
    let job = failing_job(&tmp.path().join("job"));
    let reference = tmp.path().join("cli");
    let o = run(&["render", job.to_str().unwrap(), "--out", reference.to_str().unwrap(), "--threads", "2"]);
    assert_eq!(o.status.code(), Some(3), "the CLI fails the volume check: {}", stderr(&o));
    let server = Server::start(&tmp.path().join("data"), &[], Some(TOKEN));
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    server.wait_state(&id, "completed", Duration::from_secs(180));

    let mut failed = 0;
    for f in server.frame_list(&id) {
        let n = f["frame"].as_i64().unwrap();
        // The EXR has the masks the row lists (the leg-walk job has intersections and the
        // local checks on: both).
        let masks: Vec<&str> = f["masks"].as_array().unwrap().iter().map(|m| m.as_str().unwrap()).collect();
        assert_eq!(masks, ["check.intersection", "check.volume"], "frame {n}: {f}");
        let (w, h, channels) = read_exr(&reference.join(format!("tiny.{n:04}.exr")));
        for m in &masks {
            // Each mask is also a matte: 255 exactly where the channel is beyond the check's
            // limit (flagged; a local volume change over the job's limit of 0).
            let values = channels.get(*m).unwrap_or_else(|| panic!("frame {n}: the EXR has no {m}"));
            let (status, body) = server.get(&format!("/v1/jobs/{id}/frames/{n}?format={m}"));
            assert_eq!(status, 200, "frame {n} {m}: {}", String::from_utf8_lossy(&body));
            let matte = image::load_from_memory(&body).unwrap().to_luma8();
            assert_eq!((matte.width() as usize, matte.height() as usize), (w, h));
            let beyond = |v: f32| if *m == "check.intersection" { v > 0.5 } else { v.abs() > 0.0 };
            for (i, (p, v)) in matte.pixels().zip(values).enumerate() {
                assert_eq!(p.0[0], if beyond(*v) { 255 } else { 0 }, "frame {n} {m} pixel {i}: channel {v}");
            }
            if *m == "check.volume" {
                assert!(matte.pixels().any(|p| p.0[0] == 255), "frame {n}: no face beyond a limit of 0");
            }
        }
        let cli_overlay = reference.join(format!("tiny.{n:04}.checks.png"));
        let (status, body) = server.get(&format!("/v1/jobs/{id}/frames/{n}?format=checks"));
        if f["passed"] == false {
            failed += 1;
            assert_eq!(status, 200, "frame {n}: {}", String::from_utf8_lossy(&body));
            assert!(f["checks_png_sha256"].is_string(), "{f}");
            assert!(body == std::fs::read(&cli_overlay).unwrap(), "frame {n}: the overlay differs from the CLI's");
            let (_, clean) = server.get(&format!("/v1/jobs/{id}/frames/{n}?format=png"));
            assert!(clean != body, "frame {n}: the overlay is the clean preview");
        } else {
            assert!(!cli_overlay.exists(), "the CLI drew an overlay on a passing frame {n}");
            assert_eq!(status, 404, "frame {n}");
            let e: serde_json::Value = serde_json::from_slice(&body).unwrap();
            let why = e["error"].as_str().unwrap();
            assert!(
                why.contains(&format!("frame {n} has no check overlay")) && why.contains("every check passed"),
                "{why}"
            );
        }
    }
    assert!(failed > 0, "no frame failed its volume check of 0: the test needs one that does");
    // The job's settings as the pipeline read them, defaults filled in.
    let spec = server.get_json(&format!("/v1/jobs/{id}/spec"));
    assert_eq!(spec["checks"]["max_volume_change"], 0.0);
    assert_eq!(spec["checks"]["min_cross_section_ratio"], 0.5, "a default: {spec}");
    assert_eq!((spec["render"]["width"].as_u64(), spec["fps"].as_f64()), (Some(40), Some(24.0)));
    assert_eq!(server.get("/v1/jobs/no-such-job/spec").0, 404);
    let (s, body) = server.get(&format!("/v1/jobs/{id}/frames/1?format=tiff"));
    assert_eq!(s, 400);
    let e: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(e["error"], "format: must be exr, png, checks, check.intersection or check.volume, got 'tiff'");

    // `submit --download` brings the overlays with the frames.
    let token_file = tmp.path().join("token");
    std::fs::write(&token_file, format!("{TOKEN}\n")).unwrap();
    let download = tmp.path().join("download");
    let o = run(&[
        "submit",
        job.to_str().unwrap(),
        "--server",
        &server.url,
        "--token-file",
        token_file.to_str().unwrap(),
        "--download",
        download.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(3), "the job's checks fail: {}", stderr(&o));
    let mut overlays = 0;
    for entry in std::fs::read_dir(&reference).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".checks.png") {
            overlays += 1;
            let got = std::fs::read(download.join(&name)).unwrap_or_else(|e| panic!("{name} not downloaded: {e}"));
            assert!(got == std::fs::read(reference.join(&name)).unwrap(), "{name} differs");
        }
    }
    assert_eq!(overlays, failed);
}

#[test]
fn a_mask_the_job_does_not_fill_is_404_naming_the_check_that_is_off() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1", 24, 18, 1);
    let mut doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&job).unwrap()).unwrap();
    doc["checks"]["intersections"] = false.into();
    std::fs::write(&job, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    let server = Server::start(&tmp.path().join("data"), &[], Some(TOKEN));
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    server.wait_state(&id, "completed", Duration::from_secs(120));
    assert_eq!(server.frame_list(&id)[0]["masks"], serde_json::json!(["check.volume"]));
    let (s, body) = server.get(&format!("/v1/jobs/{id}/frames/1?format=check.intersection"));
    assert_eq!(s, 404);
    let e: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(
        e["error"],
        "frame 1 has no check.intersection mask: checks.intersections and checks.ground_height are off for this job"
    );
    assert_eq!(server.get(&format!("/v1/jobs/{id}/frames/1?format=check.volume")).0, 200);
}
