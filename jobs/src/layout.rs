//! The output folder's layout: the name of every file a job writes, in one place.
//!
//! A job named `walk` rendering frame 7 writes, into its output folder:
//!
//! | file | what |
//! |---|---|
//! | `walk.0007.exr` | the frame: beauty and AOVs |
//! | `walk.0007.png` | its sRGB preview |
//! | `walk.0007.checks.png` | the preview with the failing checks drawn over it |
//! | `walk.0007.masks.png` | `validate`'s check masks, without a render |
//! | `walk.0007.frame.json` | the frame's record (digests, checks), written last |
//! | `walk.report.json` | the run's report (`walk.report.4-11.json` for a chunk) |
//! | `walk.validate.json` | `validate`'s report |
//! | `walk.motion.json`, `walk.motion.html` | the motion checks' curves and their page |
//! | `walk.plan.json` | the cached camera and bounds plan |
//!
//! The CLI, the service, the farm merge, `submit` and the golden cases all name files through
//! these functions, so a file one channel writes is the file another looks for.

/// The files of one frame: `<job>.<frame:04>.<kind>`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameFiles {
    stem: String,
}

impl FrameFiles {
    /// The files of frame `frame` of job `job_name`.
    pub fn new(job_name: &str, frame: i64) -> FrameFiles {
        FrameFiles { stem: format!("{job_name}.{frame:04}") }
    }

    /// `<job>.<frame:04>`, the part every file of the frame shares.
    pub fn stem(&self) -> &str {
        &self.stem
    }

    /// The frame's OpenEXR file (beauty and AOVs).
    pub fn exr(&self) -> String {
        format!("{}.exr", self.stem)
    }

    /// The frame's sRGB preview.
    pub fn png(&self) -> String {
        format!("{}.png", self.stem)
    }

    /// The preview with the failing checks drawn over it.
    pub fn checks_png(&self) -> String {
        format!("{}.checks.png", self.stem)
    }

    /// `validate`'s mask image of the frame.
    pub fn masks_png(&self) -> String {
        format!("{}.masks.png", self.stem)
    }

    /// One EXR channel (a check mask such as `check.volume`) as a PNG.
    pub fn channel_png(&self, channel: &str) -> String {
        format!("{}.{channel}.png", self.stem)
    }

    /// The frame's record, written after its images (see `frame_record`).
    pub fn record(&self) -> String {
        format!("{}.frame.json", self.stem)
    }
}

/// The frame whose record `file` is, when it is one of job `job_name`'s records.
pub fn record_frame(job_name: &str, file: &str) -> Option<i64> {
    let middle = file.strip_prefix(job_name)?.strip_prefix('.')?.strip_suffix(".frame.json")?;
    middle.parse().ok()
}

/// The run's report: `<job>.report.json` for a run over the job's whole frame range (and a
/// merged report), `<job>.report.<first>-<last>.json` for a run over part of it, so chunks
/// and jobs sharing an output folder never overwrite each other's reports.
pub fn report(job_name: &str, chunk: Option<(i64, i64)>) -> String {
    match chunk {
        None => format!("{job_name}.report.json"),
        Some((first, last)) => format!("{job_name}.report.{first}-{last}.json"),
    }
}

/// Whether `file` is a run report (whole or chunk) that `merge` joins.
pub fn is_report(file: &str) -> bool {
    file.ends_with(".json") && file.contains(".report.") && !file.starts_with('.')
}

/// `validate`'s report.
pub fn validate_report(job_name: &str) -> String {
    format!("{job_name}.validate.json")
}

/// The motion checks' curves.
pub fn motion_json(job_name: &str) -> String {
    format!("{job_name}.motion.json")
}

/// The page that plots the motion checks' curves.
pub fn motion_html(job_name: &str) -> String {
    format!("{job_name}.motion.html")
}

/// The cached plan (camera framing and clip bounds over the job's frames).
pub fn plan(job_name: &str) -> String {
    format!("{job_name}.plan.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_documented_layout() {
        let f = FrameFiles::new("walk", 7);
        assert_eq!(
            [f.stem().to_string(), f.exr(), f.png(), f.checks_png(), f.masks_png(), f.record()],
            [
                "walk.0007",
                "walk.0007.exr",
                "walk.0007.png",
                "walk.0007.checks.png",
                "walk.0007.masks.png",
                "walk.0007.frame.json"
            ]
        );
        assert_eq!(f.channel_png("check.volume"), "walk.0007.check.volume.png");
        assert_eq!(FrameFiles::new("walk", -3).stem(), "walk.-003");
        assert_eq!(FrameFiles::new("walk", 12345).stem(), "walk.12345");
        assert_eq!(report("walk", None), "walk.report.json");
        assert_eq!(report("walk", Some((1, 10))), "walk.report.1-10.json");
        assert_eq!(report("walk", Some((-5, -1))), "walk.report.-5--1.json");
        assert_eq!(
            [validate_report("w"), motion_json("w"), motion_html("w"), plan("w")],
            ["w.validate.json", "w.motion.json", "w.motion.html", "w.plan.json"]
        );
    }

    #[test]
    fn records_and_reports_are_recognised_by_name() {
        for frame in [-3, 0, 7, 12345] {
            assert_eq!(record_frame("walk", &FrameFiles::new("walk", frame).record()), Some(frame));
        }
        assert_eq!(record_frame("walk", "walk.0007.exr"), None);
        assert_eq!(record_frame("walk", "walker.0007.frame.json"), None);
        assert_eq!(record_frame("walk", "walk.x.frame.json"), None);
        assert!(is_report(&report("walk", Some((1, 2)))) && is_report(&report("walk", None)));
        assert!(!is_report("walk.0001.frame.json") && !is_report(".walk.report.json.tmp"));
    }
}
