//! `/metrics` in the Prometheus (OpenMetrics) text format: queue depth, jobs by state,
//! frames rendered and skipped, frame and stage time histograms, failed checks.

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

use jobs::FrameReport;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub(crate) struct StageLabel {
    pub(crate) stage: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub(crate) struct CheckLabel {
    pub(crate) check: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub(crate) struct StateLabel {
    pub(crate) state: String,
}

/// 1 ms to about 9 minutes, doubling.
fn seconds_histogram() -> Histogram {
    Histogram::new(exponential_buckets(0.001, 2.0, 20))
}

pub(crate) struct Metrics {
    registry: Registry,
    pub(crate) queue_depth: Gauge,
    pub(crate) jobs: Family<StateLabel, Gauge>,
    pub(crate) frames_rendered: Counter,
    pub(crate) frames_skipped: Counter,
    pub(crate) frame_seconds: Histogram,
    pub(crate) stage_seconds: Family<StageLabel, Histogram, fn() -> Histogram>,
    pub(crate) checks_failed: Family<CheckLabel, Counter>,
}

impl Metrics {
    pub(crate) fn new() -> Metrics {
        let mut registry = Registry::with_prefix("kinetrace");
        let queue_depth = Gauge::default();
        let jobs = Family::<StateLabel, Gauge>::default();
        let frames_rendered = Counter::default();
        let frames_skipped = Counter::default();
        let frame_seconds = seconds_histogram();
        let stage_seconds = Family::new_with_constructor(seconds_histogram as fn() -> Histogram);
        let checks_failed = Family::<CheckLabel, Counter>::default();
        registry.register("queue_depth", "Jobs waiting for a worker", queue_depth.clone());
        registry.register("jobs", "Jobs by state", jobs.clone());
        registry.register("frames_rendered", "Frames rendered", frames_rendered.clone());
        registry.register(
            "frames_skipped",
            "Frames found finished on disk and not rendered again",
            frames_skipped.clone(),
        );
        registry.register("frame_seconds", "Wall time of one frame, all stages", frame_seconds.clone());
        registry.register("stage_seconds", "Wall time of one stage of a frame", stage_seconds.clone());
        registry.register("checks_failed", "Checks that failed, by check", checks_failed.clone());
        Metrics {
            registry,
            queue_depth,
            jobs,
            frames_rendered,
            frames_skipped,
            frame_seconds,
            stage_seconds,
            checks_failed,
        }
    }

    pub(crate) fn frame_rendered(&self, f: &FrameReport) {
        self.frames_rendered.inc();
        let t = &f.timings_ms;
        self.frame_seconds.observe(t.total / 1000.0);
        for (stage, ms) in [
            ("sample", t.sample),
            ("fk", t.fk),
            ("skin", t.skin),
            ("bvh", t.bvh),
            ("render", t.render),
            ("checks", t.checks),
            ("write", t.write),
        ] {
            self.stage_seconds.get_or_create(&StageLabel { stage: stage.into() }).observe(ms / 1000.0);
        }
        for c in f.checks.iter().filter(|c| !c.passed) {
            self.checks_failed.get_or_create(&CheckLabel { check: c.check.to_string() }).inc();
        }
    }

    pub(crate) fn encode(&self) -> String {
        let mut out = String::new();
        prometheus_client::encoding::text::encode(&mut out, &self.registry).expect("writing to a String cannot fail");
        out
    }
}
