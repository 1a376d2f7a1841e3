//! Kubernetes: one Indexed Job (`batch/v1`, `completionMode: Indexed`) per job. Pod `i`
//! gets `JOB_COMPLETION_INDEX=i` and renders chunk `i`; a small `sh` prologue maps the
//! index to the chunk's frames, so the image needs nothing but kinetrace and a shell.
//!
//! Failures use the per-index retry of Kubernetes 1.33 (`backoffLimitPerIndex`): a pod that
//! exits 1 (worth retrying) is replaced by one with the same index, while exit code 2 (bad
//! input), and 3 (a check failed) under `--checks fail-task` only, fail their index at once
//! (`podFailurePolicy` `FailIndex`); pods evicted or preempted (`DisruptionTarget`) do not
//! count as failures. Under the other checks policies a render pod never exits 3.
//! The frames must reach the pods through shared storage: `--volume-claim` mounts a
//! PersistentVolumeClaim at `--mount`, and the job file and output folder are paths under it.
//! Kubernetes has no dependent step; run `kinetrace merge` once the Job has completed.

use serde::Serialize;

use jobs::JobError;

use super::{FarmJob, sh_join, sh_quote};

/// Settings only Kubernetes has.
#[derive(Debug, Clone, Default)]
pub struct K8sOptions {
    /// The container image that holds kinetrace.
    pub image: String,
    /// A PersistentVolumeClaim holding the job and its outputs.
    pub claim: Option<String>,
    /// Where the claim is mounted in the pods.
    pub mount: Option<String>,
    /// Pods at once (default: every chunk at once).
    pub parallelism: Option<usize>,
    /// Retries of one chunk after failures worth retrying.
    pub retries_per_chunk: u32,
}

/// Name of the render container in every pod of the exported Job.
pub const CONTAINER: &str = "render";

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Job {
    api_version: &'static str,
    kind: &'static str,
    metadata: Metadata,
    spec: JobSpec,
}

#[derive(Serialize)]
struct Metadata {
    #[serde(skip_serializing_if = "Option::is_none")]
    name: Option<String>,
    labels: std::collections::BTreeMap<&'static str, String>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct JobSpec {
    completion_mode: &'static str,
    completions: usize,
    parallelism: usize,
    backoff_limit_per_index: u32,
    pod_failure_policy: PodFailurePolicy,
    template: PodTemplate,
}

#[derive(Serialize)]
struct PodFailurePolicy {
    rules: Vec<PodFailurePolicyRule>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PodFailurePolicyRule {
    action: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    on_exit_codes: Option<OnExitCodes>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    on_pod_conditions: Vec<OnPodCondition>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct OnExitCodes {
    container_name: &'static str,
    operator: &'static str,
    values: Vec<i32>,
}

#[derive(Serialize)]
struct OnPodCondition {
    #[serde(rename = "type")]
    kind: &'static str,
    status: &'static str,
}

#[derive(Serialize)]
struct PodTemplate {
    metadata: Metadata,
    spec: PodSpec,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PodSpec {
    restart_policy: &'static str,
    containers: Vec<Container>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    volumes: Vec<Volume>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Container {
    name: &'static str,
    image: String,
    command: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    resources: Option<Resources>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    volume_mounts: Vec<VolumeMount>,
}

#[derive(Serialize)]
struct Resources {
    requests: std::collections::BTreeMap<&'static str, String>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct VolumeMount {
    name: &'static str,
    mount_path: String,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Volume {
    name: &'static str,
    persistent_volume_claim: ClaimSource,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct ClaimSource {
    claim_name: String,
}

/// The exit codes that fail a pod's index at once: bad input (2), and a failed check (3) when
/// checks fail their task; retrying either gives the same result.
fn fail_index_codes(checks: super::ChecksPolicy) -> Vec<i32> {
    match checks {
        super::ChecksPolicy::FailTask => vec![2, 3],
        _ => vec![2],
    }
}

/// A DNS-1123 label from the job name: `leg_walk` gives `kinetrace-leg-walk`.
pub fn job_object_name(name: &str) -> String {
    let mut s: String = format!("kinetrace-{name}")
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' })
        .collect();
    // A Job's name also labels its pods, and label values stop at 63 characters.
    s.truncate(63);
    s.trim_end_matches('-').to_string()
}

fn is_dns_label(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 63
        && s.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        && !s.starts_with('-')
        && !s.ends_with('-')
}

/// The pod's shell prologue: the completion index picks the chunk.
fn index_script(job: &FarmJob) -> Result<String, JobError> {
    let mut s = String::from("case \"$JOB_COMPLETION_INDEX\" in\n");
    for c in job.chunks() {
        s.push_str(&format!("  {}) FRAMES={} ;;\n", c.index, sh_quote(&c.spec)?));
    }
    s.push_str("  *) echo \"kinetrace: completion index '$JOB_COMPLETION_INDEX' has no chunk\" >&2; exit 2 ;;\nesac\n");
    let mut render = vec![job.kinetrace.clone()];
    render.extend(job.render_args("FRAMES_PLACEHOLDER"));
    let line = sh_join(&render)?.replace("FRAMES_PLACEHOLDER", "\"$FRAMES\"");
    s.push_str(&format!("exec {line}\n"));
    Ok(s)
}

/// The Job as YAML.
pub fn export(job: &FarmJob, opts: &K8sOptions) -> Result<String, JobError> {
    if opts.image.trim().is_empty() {
        return Err(JobError::field("image", "the k8s engine needs the container image that holds kinetrace"));
    }
    if opts.parallelism == Some(0) {
        return Err(JobError::field("parallelism", "must be at least 1"));
    }
    let (volumes, mounts) = match (&opts.claim, &opts.mount) {
        (Some(claim), Some(mount)) => {
            if !is_dns_label(claim) && !claim.split('.').all(is_dns_label) {
                return Err(JobError::field("volume_claim", format!("{claim:?} is not a Kubernetes object name")));
            }
            if !mount.starts_with('/') {
                return Err(JobError::field("mount", format!("must be an absolute path in the pod, got {mount}")));
            }
            for (what, p) in [("the job file", job.job_file_str()), ("the output folder", job.out_dir_str())] {
                if !std::path::Path::new(p).starts_with(mount) {
                    return Err(JobError::field(
                        "mount",
                        format!("{what} {p} is not under {mount}: the pods would not see it"),
                    ));
                }
            }
            (
                vec![Volume { name: "data", persistent_volume_claim: ClaimSource { claim_name: claim.clone() } }],
                vec![VolumeMount { name: "data", mount_path: mount.clone() }],
            )
        }
        (None, None) => (vec![], vec![]),
        (Some(_), None) => {
            return Err(JobError::field("volume_claim", "needs a mount too (where the pods see the volume)"));
        }
        (None, Some(_)) => return Err(JobError::field("mount", "needs a volume claim too (the volume to mount)")),
    };
    let chunks = job.chunks().len();
    let labels = || -> std::collections::BTreeMap<&'static str, String> {
        [("app.kubernetes.io/name", "kinetrace".to_string()), ("kinetrace/job", job.name.clone())].into_iter().collect()
    };
    let k8s_job = Job {
        api_version: "batch/v1",
        kind: "Job",
        metadata: Metadata { name: Some(job_object_name(&job.name)), labels: labels() },
        spec: JobSpec {
            completion_mode: "Indexed",
            completions: chunks,
            parallelism: opts.parallelism.unwrap_or(chunks).min(chunks),
            backoff_limit_per_index: opts.retries_per_chunk,
            pod_failure_policy: PodFailurePolicy {
                rules: vec![
                    PodFailurePolicyRule {
                        action: "FailIndex",
                        on_exit_codes: Some(OnExitCodes {
                            container_name: CONTAINER,
                            operator: "In",
                            values: fail_index_codes(job.checks),
                        }),
                        on_pod_conditions: vec![],
                    },
                    PodFailurePolicyRule {
                        action: "Ignore",
                        on_exit_codes: None,
                        on_pod_conditions: vec![OnPodCondition { kind: "DisruptionTarget", status: "True" }],
                    },
                ],
            },
            template: PodTemplate {
                metadata: Metadata { name: None, labels: labels() },
                spec: PodSpec {
                    restart_policy: "Never",
                    containers: vec![Container {
                        name: CONTAINER,
                        image: opts.image.clone(),
                        command: vec!["/bin/sh".into(), "-c".into(), index_script(job)?],
                        resources: job.threads.map(|t| Resources { requests: [("cpu", t.to_string())].into() }),
                        volume_mounts: mounts,
                    }],
                    volumes,
                },
            },
        },
    };
    let yaml = serde_yaml::to_string(&k8s_job)
        .map_err(|e| JobError::input(format!("cannot write the Kubernetes Job: {e}")))?;
    Ok(format!(
        "# kinetrace farm export for Kubernetes (kinetrace {})\n# {}.\n# Failed checks: {}.\n# kubectl apply -f FILE; once the Job has completed: {}\n{yaml}",
        env!("CARGO_PKG_VERSION"),
        job.summary_line(),
        job.checks.describe(),
        sh_join(&[vec![job.kinetrace.clone()], job.merge_args(&super::compact_spec(job.frames.frames()))].concat())?
    ))
}

#[cfg(test)]
mod tests {
    use super::super::test_job::job;
    use super::*;

    fn opts() -> K8sOptions {
        K8sOptions { image: "registry.example/kinetrace:0.1".into(), retries_per_chunk: 2, ..Default::default() }
    }

    #[test]
    fn indexed_job_maps_indices_to_chunks() {
        let y = export(&job("1-10", 4), &opts()).unwrap();
        let doc: serde_yaml::Value = serde_yaml::from_str(&y).unwrap();
        assert_eq!(doc["kind"], "Job");
        assert_eq!(doc["metadata"]["name"], "kinetrace-leg-walk");
        assert_eq!(doc["spec"]["completionMode"], "Indexed");
        assert_eq!(doc["spec"]["completions"], 3);
        assert_eq!(doc["spec"]["parallelism"], 3);
        assert_eq!(doc["spec"]["template"]["spec"]["restartPolicy"], "Never");
        let script = doc["spec"]["template"]["spec"]["containers"][0]["command"][2].as_str().unwrap();
        assert!(script.contains("  2) FRAMES=9-10 ;;\n"), "{script}");
        assert!(script.contains(
            "exec /opt/kinetrace/bin/kinetrace render '/farm/jobs/leg walk/leg_walk.job.json' --frames \"$FRAMES\""
        ));
    }

    #[test]
    fn volumes_must_hold_the_job() {
        let mut o = opts();
        o.claim = Some("render-data".into());
        o.mount = Some("/farm/out".into());
        let e = export(&job("1-4", 2), &o).unwrap_err().to_string();
        assert!(e.starts_with("mount: the job file ") && e.contains("is not under /farm/out"), "{e}");
        o.mount = Some("/farm".into());
        let y = export(&job("1-4", 2), &o).unwrap();
        assert!(y.contains("claimName: render-data"));
        o.image = String::new();
        assert_eq!(export(&job("1-4", 2), &o).unwrap_err().problems()[0].field.to_string(), "image");
    }

    #[test]
    fn object_names_are_dns_labels() {
        assert_eq!(job_object_name("Leg_Walk.v2"), "kinetrace-leg-walk-v2");
        assert!(is_dns_label(&job_object_name(&"x".repeat(100))));
    }
}
