//! Loading a job: read and validate the spec, resolve its paths, load the rig and bind the
//! clip. Everything that can be wrong with the input is found here, before any frame runs.

use std::path::{Path, PathBuf};

use anim::clip::keyframes::{KeyframeClip, KeyframeClipDesc};
use anim::{Clip, Rig};

use crate::error::{ErrorKind, FieldPath, JobError, Problem};
use crate::frames::FrameSet;
use crate::inputs::{Sandbox, resolve};
use crate::spec::{BvhClipSpec, ClipSpec, JobSpec, KeyframesClipSpec, SceneClipSpec, parse_spec};

/// A job ready to run: its spec, the rig, the bound clip, and where things are. Made only by
/// [`load_job`] and [`load_spec`], which validate it; read-only afterwards (the accessors
/// below), so what runs is what was validated.
#[derive(Debug, Clone)]
pub struct LoadedJob {
    /// The parsed and validated spec.
    pub(crate) spec: JobSpec,
    /// The job file, when it came from one.
    pub(crate) spec_path: Option<PathBuf>,
    /// Folder that relative paths resolve against.
    pub(crate) base_dir: PathBuf,
    /// The rig file, resolved against `base_dir`.
    pub(crate) rig_path: PathBuf,
    /// The loaded rig.
    pub(crate) rig: Rig,
    /// The job's clip, bound to the rig's skeleton.
    pub(crate) clip: Clip,
    /// The frames the spec names (the framing of the camera uses these, whatever subset runs).
    pub(crate) frames: FrameSet,
    /// `render.environment`, an environment map already read from its file (once per job;
    /// cloning it for a frame's scene shares the texels).
    pub(crate) environment: raytracer::Environment,
    /// Textures, materials and vertex joint ids of the rig's meshes, made once per job.
    pub(crate) assets: crate::scene::SceneAssets,
    /// sha256 of the spec and every file it reads (see [`crate::inputs::content_hash`]).
    pub(crate) content_hash: String,
}

impl LoadedJob {
    /// The parsed and validated spec.
    pub fn spec(&self) -> &JobSpec {
        &self.spec
    }
    /// The job's name (`spec().name`), which names its output files (see [`crate::layout`]).
    pub fn name(&self) -> &str {
        &self.spec.name
    }
    /// The job file, when it came from one.
    pub fn spec_path(&self) -> Option<&Path> {
        self.spec_path.as_deref()
    }
    /// The folder that relative paths resolve against.
    pub fn base_dir(&self) -> &Path {
        &self.base_dir
    }
    /// The rig file, resolved against [`LoadedJob::base_dir`].
    pub fn rig_path(&self) -> &Path {
        &self.rig_path
    }
    /// The loaded rig.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }
    /// The job's clip, bound to the rig's skeleton.
    pub fn clip(&self) -> &Clip {
        &self.clip
    }
    /// The frames the spec names.
    pub fn frames(&self) -> &FrameSet {
        &self.frames
    }
    /// `asked` when every one of its frames is among the job's (an error naming the field
    /// `frames` and the first frames outside otherwise), or the job's frames when `None`: the
    /// one check of a frame subset, for `render --frames`, `validate --frames`, farm chunks and
    /// golden cases.
    pub fn frames_among(&self, asked: Option<&FrameSet>) -> Result<FrameSet, JobError> {
        let Some(frames) = asked else { return Ok(self.frames.clone()) };
        let outside: Vec<i64> = frames.frames().iter().copied().filter(|f| !self.frames.frames().contains(f)).collect();
        if outside.is_empty() {
            return Ok(frames.clone());
        }
        let shown: Vec<String> = outside.iter().take(8).map(i64::to_string).collect();
        let message = format!(
            "{}: {} not in the job's frame range {} ({}{})",
            frames.spec(),
            if outside.len() == 1 { "frame is" } else { "frames are" },
            self.frames.spec(),
            shown.join(", "),
            if outside.len() > 8 { ", ..." } else { "" }
        );
        Err(Problem::field("frames", message).kind(crate::error::ErrorKind::Mismatch).into())
    }

    /// sha256 of the spec and every file it reads (see [`crate::content_hash`]).
    pub fn content_hash(&self) -> &str {
        &self.content_hash
    }
}

/// How problems name a job document that has no file (an inline job, a spec given in memory).
pub const UNNAMED_JOB: &str = "job";

/// Where a job may read its files (see [`Sandbox`]): its own folder, the asset roots, and
/// whether its document may name other files by absolute path.
#[derive(Debug, Clone, Default)]
pub struct InputPolicy {
    /// Read-only folders a job may name files in by absolute path (`serve --asset-root`).
    pub asset_roots: Vec<PathBuf>,
    /// `true` (the service): nothing outside the job's folder and the roots is read.
    /// `false` (the CLI, the default): the job document may also name files elsewhere by
    /// absolute path, as its author's explicit choice; relative paths, symlinks and every
    /// glTF URI stay confined either way.
    pub confined: bool,
}

impl InputPolicy {
    /// The sandbox of a job in `folder`.
    pub fn sandbox(&self, folder: &Path) -> Result<Sandbox, Problem> {
        let sandbox = Sandbox::new(folder, &self.asset_roots)?;
        Ok(if self.confined { sandbox } else { sandbox.allowing_absolute_paths() })
    }
}

/// Reads, validates and loads a job file (as the CLI does: [`InputPolicy::default`]).
pub fn load_job(path: &Path) -> Result<LoadedJob, JobError> {
    load_job_with(path, &InputPolicy::default())
}

/// Reads, validates and loads a job file, reading only what `policy` allows.
pub fn load_job_with(path: &Path, policy: &InputPolicy) -> Result<LoadedJob, JobError> {
    let text = std::fs::read_to_string(path).map_err(|e| JobError::unreadable(path, "the job file", e))?;
    let base = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let base = if base.as_os_str().is_empty() { PathBuf::from(".") } else { base };
    let (spec, _) = parse_spec(&text, &path.display().to_string())?;
    load_spec_with(spec, Some(path.to_path_buf()), base, policy)
}

/// Validates a spec (one made in memory, or parsed by [`parse_spec`]) and loads its rig and
/// clip ([`InputPolicy::default`]).
pub fn load_spec(spec: JobSpec, spec_path: Option<PathBuf>, base_dir: PathBuf) -> Result<LoadedJob, JobError> {
    load_spec_with(spec, spec_path, base_dir, &InputPolicy::default())
}

/// Validates a spec and loads its rig and clip, reading only what `policy` allows. The spec
/// is validated here whoever made it (its frames among them), so no caller can hand the
/// pipeline a spec that `parse_spec` would refuse. Every file the job reads is resolved and checked first
/// ([`crate::inputs::referenced_files`]), so a file outside the sandbox is refused before
/// any of it is read; the rig's buffers and images are then read through the sandbox.
pub(crate) fn load_spec_with(
    spec: JobSpec,
    spec_path: Option<PathBuf>,
    base_dir: PathBuf,
    policy: &InputPolicy,
) -> Result<LoadedJob, JobError> {
    // Problems in the job document name it (or `job` for a spec without a file); problems
    // inside a file it names (the rig, a clip file) keep that file.
    let origin = spec_path.clone().unwrap_or_else(|| PathBuf::from(UNNAMED_JOB));
    let frames = spec.validate().map_err(|e| e.map(|p| p.in_file(&origin)))?;
    let sandbox = policy.sandbox(&base_dir).map_err(|e| e.in_file(&origin))?;
    crate::inputs::referenced_files(&spec, &sandbox).map_err(|e| e.map_problems(|p| p.in_file(&origin)))?;
    let rig_path = resolve(&base_dir, &spec.rig.path);
    if !rig_path.is_file() {
        let message = format!("no such file: {}", rig_path.display());
        return Err(Problem::not_found("rig.path", message).in_file(&origin).into());
    }
    let scope = sandbox.scope_for(&rig_path).map_err(|e| e.in_file(&rig_path))?;
    let mut rig = anim::load_rig_in(&rig_path, &scope)?;
    let clip = bind_job_clip(&spec.clip, &mut rig, &base_dir, spec.fps).map_err(|e| e.in_file(&origin))?;
    let environment =
        crate::scene::load_environment(&spec.render.environment, &base_dir).map_err(|e| e.in_file(&origin))?;
    let assets = crate::scene::SceneAssets::new(&rig, &spec.render);
    let content_hash =
        crate::inputs::content_hash(&spec, &sandbox).map_err(|e| e.map_problems(|p| p.in_file(&origin)))?;
    Ok(LoadedJob { spec, spec_path, base_dir, rig_path, rig, clip, frames, environment, assets, content_hash })
}

/// The one clip-binding path of `render`, `validate` and `pose`: binds the spec's clip to the
/// rig, adds what retargeting reports (undriven joints, implausible proportions) to the rig's
/// warnings, and puts an IK clip's warm starts on the grid of `fps` (the job's rate). Errors
/// name the clip's field (`clip.channels[0].joint`) or the clip file.
pub(crate) fn bind_job_clip(spec: &ClipSpec, rig: &mut Rig, base: &Path, fps: f64) -> Result<Clip, Problem> {
    let mut clip = bind_clip(spec, rig, base)?;
    let retargeted = match &clip {
        Clip::Retargeted(r) => Some(r.report()),
        Clip::Ik(ik) => match ik.base() {
            Clip::Retargeted(r) => Some(r.report()),
            _ => None,
        },
        _ => None,
    };
    if let Some(report) = retargeted {
        rig.warnings.extend(report.warnings());
    }
    if let Clip::Ik(ik) = &mut clip {
        ik.set_rate(fps);
    }
    Ok(clip)
}

/// The clip spec of a clip file, by its extension: a JSON keyframe clip (`.json`) or BVH
/// motion (`.bvh`, retargeted with joints matched by structure and name), the clip `kinetrace
/// pose --clip` binds. The error is about the field `clip`.
pub(crate) fn clip_file_spec(path: &Path) -> Result<ClipSpec, Problem> {
    if !path.is_file() {
        return Err(Problem::not_found("clip", format!("no such file: {}", path.display())));
    }
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let path_text = path.to_string_lossy().into_owned();
    match ext.as_deref() {
        Some("json") => Ok(ClipSpec::Keyframes(KeyframesClipSpec { path: Some(path_text), ..Default::default() })),
        Some("bvh") => Ok(ClipSpec::Bvh(BvhClipSpec { path: path_text, ..Default::default() })),
        Some("fbx") => Ok(ClipSpec::Fbx(SceneClipSpec { path: path_text, ..Default::default() })),
        Some("usd" | "usda" | "usdc" | "usdz") => {
            Ok(ClipSpec::Usd(SceneClipSpec { path: path_text, ..Default::default() }))
        }
        _ => Err(Problem::field(
            "clip",
            format!(
                "{}: clip files are JSON keyframe clips (.json), BVH motion (.bvh), FBX animation (.fbx) or USD animations (.usd, .usda, .usdc, .usdz)",
                path.display()
            ),
        )
        .kind(ErrorKind::Unsupported)),
    }
}

/// The clip spec of the rig's own motion: its first embedded animation, or the rest pose
/// when it has none (what `kinetrace pose --rig` shows without a clip).
pub(crate) fn own_clip_spec(rig: &Rig) -> ClipSpec {
    if rig.animations.is_empty() { ClipSpec::Rest(Default::default()) } else { ClipSpec::Embedded(Default::default()) }
}

/// Motion on `source` (BVH, FBX or USD) retargeted onto the rig, the one path of every mocap
/// clip kind: joints mapped by `joint_map` or by structure, the rig's skin joints preferred.
fn retargeted(
    rig: &Rig,
    source: &anim::Skeleton,
    motion: &anim::mocap::MocapClip,
    joint_map: &Option<std::collections::BTreeMap<String, String>>,
) -> Result<Clip, Problem> {
    let options = anim::retarget::RetargetOptions { joint_map: joint_map.clone(), rig_joints: skin_joints(rig) };
    anim::retarget::RetargetedClip::new(source, motion, &rig.skeleton, &options)
        .map(|(c, _)| Clip::Retargeted(Box::new(c)))
        .map_err(|e| e.under("clip"))
}

/// The rig nodes that are joints of a skin (glTF and FBX rigs; `None` for the others, whose every
/// node is a joint), for retargeting.
pub(crate) fn skin_joints(rig: &Rig) -> Option<Vec<bool>> {
    if !matches!(rig.source, anim::RigSource::Gltf | anim::RigSource::Fbx | anim::RigSource::Usd)
        || rig.meshes.is_empty()
    {
        return None;
    }
    let mut mask = vec![false; rig.skeleton.len()];
    for m in &rig.meshes {
        for &j in &m.joints {
            mask[j] = true;
        }
    }
    mask.iter().any(|&b| b).then_some(mask)
}

/// Turns the spec's clip into a clip bound to the rig (see [`bind_job_clip`]).
pub(crate) fn bind_clip(spec: &ClipSpec, rig: &Rig, base: &Path) -> Result<Clip, Problem> {
    match spec {
        ClipSpec::Rest(_) => Ok(Clip::Rest),
        ClipSpec::Embedded(e) => match &e.animation {
            Some(a) => rig.animation(&a.selector()).map(|c| c.clip.clone()).map_err(|e| e.under("clip.animation")),
            None if rig.animations.is_empty() => Err(Problem::not_found(
                "clip",
                format!(
                    "rig '{}' has no animation of its own; name a clip (kind \"keyframes\") or use kind \"rest\"",
                    rig.name
                ),
            )),
            None => Ok(rig.default_clip()),
        },
        ClipSpec::Keyframes(KeyframesClipSpec { path: Some(p), looped, .. }) => {
            let file = resolve(base, p);
            let mut desc = read_keyframe_file(&file)?;
            if let Some(l) = looped {
                desc.looped = *l;
            }
            KeyframeClip::bind(&desc, &rig.skeleton).map(Clip::Keyframes).map_err(|e| e.in_file(&file))
        }
        ClipSpec::Keyframes(KeyframesClipSpec { channels: Some(channels), looped, .. }) => {
            let desc = KeyframeClipDesc { looped: looped.unwrap_or(false), channels: channels.clone() };
            KeyframeClip::bind(&desc, &rig.skeleton).map(Clip::Keyframes).map_err(|e| e.under("clip"))
        }
        ClipSpec::Keyframes(_) => {
            Err(Problem::field("clip", "a keyframes clip needs a `path` or inline `channels`").kind(ErrorKind::Shape))
        }
        ClipSpec::Bvh(b) => {
            let file = resolve(base, &b.path);
            let bvh = anim::mocap::load_bvh(&file, &b.options())?;
            retargeted(rig, &bvh.skeleton, &bvh.clip, &b.joint_map)
        }
        ClipSpec::Fbx(f) => {
            let file = resolve(base, &f.path);
            let sandbox = anim::import::Sandbox::of_file(&file).map_err(|e| e.in_file(&file))?;
            let selector = f.animation.as_ref().map(|a| a.selector());
            let motion = anim::import::fbx::load_fbx_motion(&file, &sandbox, selector.as_deref())
                .map_err(|e| e.under("clip.animation"))?;
            retargeted(rig, &motion.skeleton, &motion.clip, &f.joint_map)
        }
        ClipSpec::Usd(u) => {
            let file = resolve(base, &u.path);
            let sandbox = anim::import::Sandbox::of_file(&file).map_err(|e| e.in_file(&file))?;
            let selector = u.animation.as_ref().map(|a| a.selector());
            let motion = anim::import::usd::motion::load_usd_motion(&file, &sandbox, selector.as_deref())
                .map_err(|e| e.under("clip"))?;
            retargeted(rig, &motion.skeleton, &motion.clip, &u.joint_map)
        }
        ClipSpec::Ik(ik) => {
            let base_clip = match ik.base.as_deref() {
                None => Clip::Rest,
                Some(ClipSpec::Ik(_)) => {
                    return Err(Problem::field("clip.base", "an ik clip cannot be the base of another ik clip"));
                }
                // The base's errors name `clip.base...` rather than `clip...` (errors inside
                // a clip file name that file and their own path, and stay as they are).
                Some(b) => bind_clip(b, rig, base).map_err(|mut e| {
                    let clip = FieldPath::root().key("clip");
                    if e.field.starts_with(&clip) {
                        e.field = e.field.replace_prefix(1, &clip.key("base"));
                    }
                    e
                })?,
            };
            anim::clip::IkClip::bind(&ik.layer, base_clip, &rig.skeleton)
                .map(|c| Clip::Ik(Box::new(c)))
                .map_err(|e| e.under("clip"))
        }
    }
}

/// Reads a keyframe clip file (`*.clip.json`).
pub(crate) fn read_keyframe_file(file: &Path) -> Result<KeyframeClipDesc, anim::Error> {
    let text = std::fs::read_to_string(file).map_err(|e| anim::Error::io(file, e))?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    serde_path_to_error::deserialize(de).map_err(|e| anim::Error::json(Some(file), e))
}
