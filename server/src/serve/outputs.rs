//! What a finished frame gives out: its files (`GET /v1/jobs/{id}/frames/{n}?format=`) and the
//! validation masks inside its EXR. The files are the CLI's, byte for byte: the EXR, the
//! clean preview `<stem>.png` and the check overlay `<stem>.checks.png`. The masks are EXR
//! channels the pipeline writes when the checks that fill them are on (`check.intersection`:
//! 1 on faces an intersection flagged; `check.volume`: the signed local volume change of the
//! face's region), so a frame's masks follow from which checks it reports. Each mask is also
//! served as a matte (`?format=check.intersection`, `?format=check.volume`): an 8-bit grey
//! PNG, 255 where the mask marks the pixel's face as beyond the check's limit, 0 elsewhere,
//! made from the EXR's channel ([`mask_matte`]).

use jobs::CheckName;
use jobs::layout::FrameFiles;

use super::store::FrameRow;

/// The EXR channel of the intersection mask.
pub(crate) const INTERSECTION_MASK: &str = "check.intersection";
/// The EXR channel of the local volume mask.
pub(crate) const VOLUME_MASK: &str = "check.volume";

/// One downloadable file of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FrameFormat {
    /// The EXR with every AOV and mask.
    Exr,
    /// The clean beauty preview.
    Png,
    /// The preview with the failed checks painted over it.
    Checks,
    /// A mask channel of the EXR as a matte ([`mask_matte`]).
    Mask(&'static str),
}

impl FrameFormat {
    /// The format `?format=` names (`None`: not a format).
    pub(crate) fn parse(s: &str) -> Option<FrameFormat> {
        match s {
            "exr" => Some(FrameFormat::Exr),
            "png" => Some(FrameFormat::Png),
            "checks" => Some(FrameFormat::Checks),
            INTERSECTION_MASK => Some(FrameFormat::Mask(INTERSECTION_MASK)),
            VOLUME_MASK => Some(FrameFormat::Mask(VOLUME_MASK)),
            _ => None,
        }
    }

    pub(crate) fn content_type(self) -> &'static str {
        match self {
            FrameFormat::Exr => "image/x-exr",
            FrameFormat::Png | FrameFormat::Checks | FrameFormat::Mask(_) => "image/png",
        }
    }

    /// The file's name as `kinetrace render` writes it.
    pub(crate) fn file_name(self, files: &FrameFiles) -> String {
        match self {
            FrameFormat::Exr => files.exr(),
            FrameFormat::Png => files.png(),
            FrameFormat::Checks => files.checks_png(),
            FrameFormat::Mask(channel) => files.channel_png(channel),
        }
    }

    /// The stored file's hash, if the frame has this file (a matte: the EXR it is made from).
    pub(crate) fn sha256(self, row: &FrameRow) -> Option<&str> {
        match self {
            FrameFormat::Exr | FrameFormat::Mask(_) => row.exr_sha256.as_deref(),
            FrameFormat::Png => row.png_sha256.as_deref(),
            FrameFormat::Checks => row.checks_png_sha256.as_deref(),
        }
    }
}

/// Why a done frame has no file of `format`, in the job's own terms (`spec` is the job
/// document as submitted; `output.png` and `output.check_overlay` decide what is written).
pub(crate) fn missing_reason(format: FrameFormat, row: &FrameRow, spec: &str) -> String {
    let doc: serde_json::Value = serde_json::from_str(spec).unwrap_or_default();
    let output = &doc["output"];
    let name = match format {
        FrameFormat::Exr | FrameFormat::Mask(_) => "EXR",
        FrameFormat::Png => "preview",
        FrameFormat::Checks => "check overlay",
    };
    let why = if matches!(format, FrameFormat::Png | FrameFormat::Checks)
        && output["png"] == serde_json::Value::Bool(false)
    {
        "the job has output.png off".to_string()
    } else if format == FrameFormat::Checks {
        match output["check_overlay"].as_str().unwrap_or("failed") {
            "never" => "the job has output.check_overlay 'never'".to_string(),
            "failed" if row.passed == Some(true) => {
                "every check passed, and output.check_overlay 'failed' draws only frames that failed".to_string()
            }
            _ => "it was not written (a frame rendered by an older version?)".to_string(),
        }
    } else {
        "it is not in the file store".to_string()
    };
    format!("frame {} has no {name}: {why}", row.frame)
}

/// The mask channels of a frame's EXR, from the checks it reported (the frame row's
/// `checks`): the intersection check fills `check.intersection`, the local volume and
/// cross-section checks fill `check.volume`.
pub(crate) fn mask_channels(checks: &serde_json::Value) -> Vec<&'static str> {
    let reported = |c: CheckName| {
        checks.as_array().is_some_and(|list| list.iter().any(|r| r["check"].as_str() == Some(c.as_str())))
    };
    let mut masks = Vec::new();
    if reported(CheckName::Intersection) {
        masks.push(INTERSECTION_MASK);
    }
    if reported(CheckName::LocalVolume) || reported(CheckName::CrossSection) {
        masks.push(VOLUME_MASK);
    }
    masks
}

/// Why a done frame has no mask `channel`: the check that fills it is off for this job.
pub(crate) fn missing_mask_reason(channel: &str, row: &FrameRow) -> String {
    let checks = if channel == INTERSECTION_MASK {
        "checks.intersections and checks.ground_height are"
    } else {
        "checks.max_local_volume_change and checks.min_cross_section_ratio are"
    };
    format!("frame {} has no {channel} mask: {checks} off for this job", row.frame)
}

/// The matte of mask `channel` of the EXR at `exr`: a grey PNG, 255 where the pixel's face is
/// marked beyond the check's limit (`check.intersection`: flagged; `check.volume`: a local
/// volume change beyond `volume_limit`, or a pinched cross-section, which the pipeline marks
/// as a full change), 0 elsewhere and where no face was hit. Errors are internal: the EXR is
/// the pipeline's own.
pub(crate) fn mask_matte(exr: &std::path::Path, channel: &str, volume_limit: f64) -> Result<Vec<u8>, String> {
    let image = golden::image::FrameImage::read(exr).map_err(|e| e.to_string())?;
    let values = image.channel(channel).ok_or_else(|| format!("the EXR has no channel {channel}"))?;
    let on = |v: f64| if channel == INTERSECTION_MASK { v > 0.5 } else { v.abs() > volume_limit };
    let pixels: Vec<u8> = values.iter().map(|&v| if on(v) { 255 } else { 0 }).collect();
    let (w, h) = (image.width as u32, image.height as u32);
    let matte = image::GrayImage::from_raw(w, h, pixels).ok_or("the channel does not fill the image")?;
    let mut png = std::io::Cursor::new(Vec::new());
    matte.write_to(&mut png, image::ImageFormat::Png).map_err(|e| e.to_string())?;
    Ok(png.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn row(passed: bool) -> FrameRow {
        FrameRow {
            frame: 7,
            state: "done".into(),
            passed: Some(passed),
            checks: serde_json::Value::Null,
            timings_ms: serde_json::Value::Null,
            skipped: false,
            exr_sha256: Some("e".into()),
            png_sha256: Some("p".into()),
            checks_png_sha256: None,
            masks: Vec::new(),
            error: None,
        }
    }

    #[test]
    fn formats_name_the_cli_s_files() {
        assert_eq!(FrameFormat::parse("checks").unwrap().file_name(&FrameFiles::new("fox", 21)), "fox.0021.checks.png");
        assert_eq!(FrameFormat::parse("exr").unwrap().content_type(), "image/x-exr");
        assert_eq!(FrameFormat::parse("CHECKS"), None);
        assert_eq!(FrameFormat::Checks.sha256(&row(true)), None);
        assert_eq!(FrameFormat::Png.sha256(&row(true)), Some("p"));
        let mask = FrameFormat::parse("check.volume").unwrap();
        assert_eq!(
            (mask.file_name(&FrameFiles::new("fox", 21)), mask.content_type()),
            ("fox.0021.check.volume.png".into(), "image/png")
        );
        assert_eq!(mask.sha256(&row(true)), Some("e"), "a matte is made from the EXR");
        assert!(missing_mask_reason(INTERSECTION_MASK, &row(true)).contains("checks.intersections"));
    }

    #[test]
    fn a_missing_overlay_says_why_in_the_job_s_terms() {
        let passed = missing_reason(FrameFormat::Checks, &row(true), r#"{"output": {}}"#);
        assert!(
            passed.contains("every check passed") && passed.starts_with("frame 7 has no check overlay"),
            "{passed}"
        );
        let never = missing_reason(FrameFormat::Checks, &row(false), r#"{"output": {"check_overlay": "never"}}"#);
        assert!(never.contains("'never'"), "{never}");
        let off = missing_reason(FrameFormat::Png, &row(false), r#"{"output": {"png": false}}"#);
        assert!(off.contains("output.png off"), "{off}");
    }

    #[test]
    fn masks_follow_the_checks_that_fill_them() {
        let checks = json!([{"check": "joint_limits"}, {"check": "cross_section"}, {"check": "intersection"}]);
        assert_eq!(mask_channels(&checks), vec![INTERSECTION_MASK, VOLUME_MASK]);
        assert!(mask_channels(&json!([{"check": "volume"}])).is_empty());
        assert!(mask_channels(&serde_json::Value::Null).is_empty());
    }
}
