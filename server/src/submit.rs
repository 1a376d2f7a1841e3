//! `kinetrace submit JOB.json --server URL [--wait] [--download DIR]`: the service's client.
//! It reads the job, finds every file the job uses (rig, clip, environment map, and the
//! buffers and images a glTF names; files under the server's asset roots stay where they
//! are, the server reads them in place), uploads them with the job as one multipart form, and
//! prints the job id. `--wait` follows the job's events, showing progress as `render` does,
//! and exits with the job's exit code; `--download` fetches the frames (EXR, preview, check
//! overlay) and the report.

use std::io::{BufRead, BufReader, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use jobs::ErrorKind;
use jobs::{InputError, JobError};

use crate::serve::references::{Reference, escape_reason, gltf_references, job_references, normalize};

pub(crate) struct SubmitArgs {
    pub(crate) job: PathBuf,
    pub(crate) server: String,
    pub(crate) wait: bool,
    pub(crate) download: Option<PathBuf>,
    pub(crate) priority: Option<u8>,
    pub(crate) idempotency_key: Option<String>,
    pub(crate) token: Option<String>,
    /// Once the job has finished (and was downloaded), delete it from the server.
    pub(crate) delete: bool,
}

struct Client {
    agent: ureq::Agent,
    base: String,
    token: Option<String>,
}

/// The server's `{"error", "errors"}` answer as one message (every problem on its own line).
fn error_text(status: u16, body: &str) -> String {
    match serde_json::from_str::<serde_json::Value>(body) {
        Ok(v) => {
            let errors: Vec<&str> =
                v["errors"].as_array().map(|a| a.iter().filter_map(|e| e.as_str()).collect()).unwrap_or_default();
            if errors.len() > 1 {
                format!("{}:\n  {}", v["error"].as_str().unwrap_or("refused"), errors.join("\n  "))
            } else {
                v["error"].as_str().map_or_else(|| format!("HTTP {status}: {body}"), String::from)
            }
        }
        Err(_) => format!("HTTP {status}: {}", body.trim()),
    }
}

impl Client {
    fn new(server: &str, token: Option<String>) -> Result<Client> {
        let base = server.trim_end_matches('/').to_string();
        if !base.starts_with("http://") {
            return Err(jobs::JobError::field(
                "server",
                format!("give an http:// URL (e.g. http://127.0.0.1:8080), got '{server}'"),
            )
            .into());
        }
        let agent = ureq::AgentBuilder::new().timeout_connect(Duration::from_secs(10)).build();
        Ok(Client { agent, base, token })
    }

    fn request(&self, method: &str, path: &str) -> ureq::Request {
        let r = self.agent.request(method, &format!("{}{path}", self.base));
        match &self.token {
            Some(t) => r.set("Authorization", &format!("Bearer {t}")),
            None => r,
        }
    }

    /// Sends a request; a 4xx/5xx answer becomes an error with the server's message and a
    /// 4xx is the user's input (exit code 2).
    fn call(&self, r: ureq::Request, body: Option<(&str, &[u8])>) -> Result<ureq::Response> {
        let result = match body {
            Some((ct, bytes)) => r.set("Content-Type", ct).send_bytes(bytes),
            None => r.call(),
        };
        match result {
            Ok(resp) => Ok(resp),
            Err(ureq::Error::Status(code, resp)) => {
                let text = error_text(code, &resp.into_string().unwrap_or_default());
                if (400..500).contains(&code) && code != 429 {
                    Err(JobError::input(text).into())
                } else {
                    Err(anyhow!(text))
                }
            }
            Err(ureq::Error::Transport(t)) => Err(anyhow!("cannot reach {}: {t}", self.base)),
        }
    }

    /// The server's asset roots (`GET /v1/config`); none from a server without that route.
    fn asset_roots(&self) -> Result<Vec<PathBuf>> {
        match self.request("GET", "/v1/config").call() {
            Ok(resp) => {
                let v: serde_json::Value = serde_json::from_reader(resp.into_reader())?;
                let roots = v["asset_roots"].as_array().map(Vec::as_slice).unwrap_or_default();
                Ok(roots.iter().filter_map(|r| r.as_str()).map(PathBuf::from).collect())
            }
            Err(ureq::Error::Status(404, _)) => Ok(Vec::new()),
            Err(ureq::Error::Status(code, resp)) => {
                let text = error_text(code, &resp.into_string().unwrap_or_default());
                if (400..500).contains(&code) { Err(JobError::input(text).into()) } else { Err(anyhow!(text)) }
            }
            Err(ureq::Error::Transport(t)) => Err(anyhow!("cannot reach {}: {t}", self.base)),
        }
    }

    fn json(&self, method: &str, path: &str) -> Result<serde_json::Value> {
        let resp = self.call(self.request(method, path), None)?;
        Ok(serde_json::from_reader(resp.into_reader())?)
    }

    fn download(&self, path: &str, dest: &Path) -> Result<()> {
        let resp = self.call(self.request("GET", path), None)?;
        jobs::copy_atomic(dest, &mut resp.into_reader())?;
        Ok(())
    }
}

/// The files to upload: (name the job uses, file on disk). Files the job document names by
/// absolute path under one of the server's asset roots (`roots`, as the server reported
/// them: storage it shares with its users) are read by the server in place and not sent.
/// Errors name the field.
fn collect_files(job: &Path, spec: &jobs::JobSpec, roots: &[PathBuf]) -> Result<Vec<(String, PathBuf)>> {
    let base = job.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let under_root = |p: &str| {
        Path::new(p).is_absolute() && std::fs::canonicalize(p).is_ok_and(|c| roots.iter().any(|r| c.starts_with(r)))
    };
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    let mut queue = job_references(spec);
    while let Some(reference) = queue.pop() {
        let path = &reference.path;
        if reference.file.is_none() && under_root(path) {
            continue;
        }
        if let Some(why) = escape_reason(path) {
            let roots = if roots.is_empty() {
                String::new()
            } else {
                let list: Vec<String> = roots.iter().map(|r| r.display().to_string()).collect();
                format!(" or under its asset roots ({})", list.join(", "))
            };
            let message =
                format!("'{path}' {why}; the service takes only files in the job's folder or below it{roots}");
            return Err(JobError::from(reference.problem(job, ErrorKind::InvalidValue, message)).into());
        }
        let name = normalize(path);
        if files.iter().any(|(n, _)| *n == name) {
            continue;
        }
        let file = base.join(&name);
        if !file.is_file() {
            let message = format!("no such file: {}", file.display());
            return Err(JobError::from(reference.problem(job, ErrorKind::NotFound, message)).into());
        }
        // A glTF by content (a GLB, glTF text under any name) brings the files it names; so
        // does a USD layer or an FBX. Other files (a glTF's buffers and images, textures) are
        // sent as they are, not read here.
        let gltf_candidate = reference.file.is_none() || name.to_ascii_lowercase().ends_with(".gltf");
        if gltf_candidate || is_scene_file(&file)? {
            let bytes = std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
            if gltf_candidate {
                let refs = gltf_references(&name, &bytes)
                    .map_err(|problems| JobError::from(InputError::new(problems).expect("an Err lists a problem")))?;
                queue.extend(refs.unwrap_or_default());
            }
            queue.extend(scene_file_references(&name, &bytes, base)?);
        }
        files.push((name, file));
    }
    files.reverse();
    Ok(files)
}

/// Whether the file starts like a USD layer or an FBX (what [`scene_file_references`] reads).
fn is_scene_file(file: &Path) -> Result<bool> {
    use std::io::Read;
    let mut head = Vec::with_capacity(256);
    std::fs::File::open(file)
        .and_then(|f| f.take(256).read_to_end(&mut head))
        .with_context(|| format!("cannot read {}", file.display()))?;
    Ok(head.starts_with(b"#usda") || head.starts_with(b"PXR-USDC") || jobs::is_fbx(&head))
}

/// What an FBX or USD file (by content) brings: a USD layer's layers (sublayers, references,
/// payloads; required, as the service requires them) and the textures either names that
/// exist beside it in the job's folder (optional to the loader, so a missing one is left for
/// its warning). Paths are relative to the naming file's folder.
fn scene_file_references(name: &str, bytes: &[u8], base: &Path) -> Result<Vec<Reference>> {
    let folder = name.rfind('/').map_or("", |i| &name[..=i]);
    let (names, layers_required) = if bytes.starts_with(b"#usda") || bytes.starts_with(b"PXR-USDC") {
        (jobs::usd_layer_files(bytes).map_err(|e| JobError::input(format!("{name}: {}", e.message)))?, true)
    } else if jobs::is_fbx(bytes) {
        (jobs::fbx_texture_files(bytes).map_err(|e| JobError::input(format!("{name}: {}", e.message)))?, false)
    } else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for n in names {
        let is_layer = n
            .rsplit_once('.')
            .is_some_and(|(_, e)| matches!(e.to_ascii_lowercase().as_str(), "usd" | "usda" | "usdc" | "usdz"));
        let path = if escape_reason(&n).is_none() { normalize(&format!("{folder}{n}")) } else { n };
        let reference = Reference { file: Some(name.to_string()), field: "asset path".into(), path };
        let present = escape_reason(&reference.path).is_none() && base.join(&reference.path).is_file();
        if (layers_required && is_layer) || present {
            out.push(reference);
        }
    }
    Ok(out)
}

/// One multipart/form-data body (RFC 7578). Hand-written: ureq has no multipart support and
/// the format is a few lines; names are quoted with `"` escaped as `%22` (as browsers do).
fn multipart(parts: &[(String, String, Vec<u8>)]) -> (String, Vec<u8>) {
    let boundary = format!("kinetrace-{}", uuid::Uuid::new_v4().simple());
    let mut body = Vec::new();
    for (name, filename, bytes) in parts {
        let q = |s: &str| s.replace('"', "%22").replace(['\r', '\n'], " ");
        write!(
            body,
            "--{boundary}\r\nContent-Disposition: form-data; name=\"{}\"; filename=\"{}\"\r\nContent-Type: application/octet-stream\r\n\r\n",
            q(name),
            q(filename)
        )
        .expect("writing to a Vec cannot fail");
        body.extend_from_slice(bytes);
        body.extend_from_slice(b"\r\n");
    }
    write!(body, "--{boundary}--\r\n").expect("writing to a Vec cannot fail");
    (format!("multipart/form-data; boundary={boundary}"), body)
}

pub(crate) fn submit(args: SubmitArgs) -> Result<ExitCode> {
    let text = std::fs::read_to_string(&args.job).map_err(|e| JobError::unreadable(&args.job, "the job file", e))?;
    let (spec, _) = jobs::spec::parse_spec(&text, &args.job.display().to_string()).map_err(JobError::from)?;
    let client = Client::new(&args.server, args.token.clone())?;
    let roots = client.asset_roots()?;
    let files = collect_files(&args.job, &spec, &roots)?;
    let mut parts = vec![(
        "job".to_string(),
        args.job.file_name().map_or("job.json".into(), |n| n.to_string_lossy().into_owned()),
        text.into_bytes(),
    )];
    for (name, path) in &files {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        parts.push((name.clone(), name.clone(), bytes));
    }
    let (content_type, body) = multipart(&parts);
    let mut path = "/v1/jobs".to_string();
    if let Some(p) = args.priority {
        path.push_str(&format!("?priority={p}"));
    }
    let mut req = client.request("POST", &path);
    if let Some(k) = &args.idempotency_key {
        req = req.set("Idempotency-Key", k);
    }
    let resp = client.call(req, Some((&content_type, &body)))?;
    let job: serde_json::Value = serde_json::from_reader(resp.into_reader())?;
    let id = job["id"].as_str().ok_or_else(|| anyhow!("the server answered without a job id: {job}"))?.to_string();
    println!("{id}");
    std::io::stdout().flush()?;
    tracing::info!("submitted {} ({} file(s)) as job {id}", spec.name, files.len());
    if !args.wait && args.download.is_none() && !args.delete {
        return Ok(ExitCode::SUCCESS);
    }
    let job = follow(&client, &id)?;
    if let Some(dir) = &args.download {
        download_all(&client, &job, dir)?;
    }
    if args.delete {
        // The server keeps nothing of the job: its frames, report and files go.
        let deleted = client.json("DELETE", &format!("/v1/jobs/{id}"))?;
        tracing::info!("deleted job {id} from the server ({} bytes freed)", deleted["bytes_freed"]);
    }
    let state = job["state"].as_str().unwrap_or("");
    if let Some(e) = job["error"].as_str() {
        eprintln!("job {id} {state}: {e}");
    }
    let code = job["exit_code"].as_i64().unwrap_or(1);
    Ok(ExitCode::from(u8::try_from(code).unwrap_or(1)))
}

/// Follows the job's events until it has finished, reconnecting (with `Last-Event-ID`) when
/// the connection drops, e.g. while the server restarts. Returns the finished job.
fn follow(client: &Client, id: &str) -> Result<serde_json::Value> {
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {elapsed} (eta {eta}) {msg}")
                .expect("valid template"),
        );
        b
    });
    let mut last_id: Option<String> = None;
    let mut down_since: Option<Instant> = None;
    loop {
        let mut req = client.request("GET", &format!("/v1/jobs/{id}/events"));
        if let Some(l) = &last_id {
            req = req.set("Last-Event-ID", l);
        }
        match client.call(req, None) {
            Ok(resp) => {
                down_since = None;
                let ended = read_events(resp, &mut last_id, bar.as_ref())?;
                if ended {
                    break;
                }
            }
            Err(e) if e.downcast_ref::<JobError>().is_some() => return Err(e),
            Err(e) => {
                let since = *down_since.get_or_insert_with(Instant::now);
                if since.elapsed() > Duration::from_secs(120) {
                    return Err(e.context("the server has been unreachable for 2 minutes"));
                }
            }
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    client.json("GET", &format!("/v1/jobs/{id}"))
}

/// Reads one SSE connection. Returns true when the stream ended because the job finished
/// (the server closes it then), false when the connection broke.
fn read_events(
    resp: ureq::Response,
    last_id: &mut Option<String>,
    bar: Option<&indicatif::ProgressBar>,
) -> Result<bool> {
    let reader = BufReader::new(resp.into_reader());
    let (mut kind, mut data) = (String::new(), String::new());
    let mut finished = false;
    for line in reader.lines() {
        let Ok(line) = line else { return Ok(false) };
        if line.is_empty() {
            if !data.is_empty() {
                let v: serde_json::Value = serde_json::from_str(&data).unwrap_or_default();
                if kind == "state" && matches!(v["state"].as_str(), Some("completed" | "failed" | "canceled")) {
                    finished = true;
                } else if kind == "state" {
                    finished = false;
                }
                show(&kind, &v, bar);
            }
            kind.clear();
            data.clear();
        } else if let Some(v) = line.strip_prefix("event:") {
            kind = v.trim().to_string();
        } else if let Some(v) = line.strip_prefix("data:") {
            data.push_str(v.trim_start());
        } else if let Some(v) = line.strip_prefix("id:") {
            *last_id = Some(v.trim().to_string());
        }
    }
    Ok(finished)
}

fn show(kind: &str, v: &serde_json::Value, bar: Option<&indicatif::ProgressBar>) {
    match kind {
        "frame_done" | "frame_skipped" => {
            let (frame, done, total) =
                (v["frame"].as_i64().unwrap_or(0), v["done"].as_i64().unwrap_or(0), v["total"].as_i64().unwrap_or(0));
            let what = if kind == "frame_skipped" { "already done" } else { "done" };
            match bar {
                Some(b) => {
                    b.set_length(total as u64);
                    b.set_position(done as u64);
                    b.set_message(format!("frame {frame} {what}"));
                }
                None => {
                    eprintln!("kinetrace: frame {frame} {what} ({done}/{total})");
                    if total > 0 {
                        eprintln!("openjd_progress: {}", done * 100 / total);
                    }
                }
            }
        }
        "check_failed" => {
            let msg = format!(
                "frame {}: check {} failed: {}",
                v["frame"],
                v["check"].as_str().unwrap_or("?"),
                v["message"].as_str().unwrap_or("")
            );
            match bar {
                Some(b) => b.println(msg),
                None => eprintln!("{msg}"),
            }
        }
        "state" => {
            let s = v["state"].as_str().unwrap_or("?");
            if bar.is_none() {
                eprintln!("kinetrace: job {s}");
            }
        }
        _ => {}
    }
}

/// The job's done frames, read page by page from `/v1/jobs/{id}/frames?state=done`.
fn done_frames(client: &Client, id: &str) -> Result<Vec<serde_json::Value>> {
    const PAGE: usize = 500;
    let mut frames = Vec::new();
    loop {
        let page =
            client.json("GET", &format!("/v1/jobs/{id}/frames?state=done&limit={PAGE}&offset={}", frames.len()))?;
        let got = page["frames"].as_array().cloned().unwrap_or_default();
        let total = page["total"].as_u64().unwrap_or(0) as usize;
        let n = got.len();
        frames.extend(got);
        if n == 0 || frames.len() >= total {
            return Ok(frames);
        }
    }
}

fn download_all(client: &Client, job: &serde_json::Value, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let id = job["id"].as_str().unwrap_or_default();
    let name = job["name"].as_str().unwrap_or("job");
    let mut n = 0;
    for f in done_frames(client, id)? {
        let frame = f["frame"].as_i64().unwrap_or(0);
        let files = jobs::layout::FrameFiles::new(name, frame);
        client.download(&format!("/v1/jobs/{id}/frames/{frame}"), &dir.join(files.exr()))?;
        if f["png_sha256"].is_string() {
            client.download(&format!("/v1/jobs/{id}/frames/{frame}?format=png"), &dir.join(files.png()))?;
        }
        if f["checks_png_sha256"].is_string() {
            let dest = dir.join(files.checks_png());
            client.download(&format!("/v1/jobs/{id}/frames/{frame}?format=checks"), &dest)?;
        }
        n += 1;
    }
    let report = jobs::layout::report(name, None);
    if n > 0 {
        client.download(&format!("/v1/jobs/{id}/report"), &dir.join(&report))?;
    }
    tracing::info!("downloaded {n} frame(s) and {report} to {}", dir.display());
    Ok(())
}
