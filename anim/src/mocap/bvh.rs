//! Biovision BVH motion capture: a skeleton (HIERARCHY) plus one line of channel values per
//! frame (MOTION).
//!
//! # Conventions
//! * **Rotation channels** compose in the listed order, intrinsically, column vectors:
//!   `CHANNELS 3 Zrotation Xrotation Yrotation` gives `R = Rz(z) * Rx(x) * Ry(y)`. Degrees.
//!   This is what pybvh, bvhio and three.js do.
//! * A joint's local transform is `T * R` with `T` its OFFSET, except where it has
//!   **position channels**: by default ([`RootPosition::Replace`], as pybvh and bvhio do) each
//!   channel *replaces* that component of the OFFSET (`Xposition` sets x; components without a
//!   channel keep the OFFSET's value); [`RootPosition::AddToOffset`] adds the channel values to
//!   the OFFSET instead (three.js, the cs.wisc.edu notes). The option applies to every joint
//!   with position channels: usually only roots have them; pybvh rejects them elsewhere and
//!   bvhio replaces there too. The listed order of position and rotation channels does not
//!   matter for the translation: it is applied before the rotation.
//! * **End Sites** become leaf joints named `<parent>_End` ([`JointKind::Fixed`], rest
//!   translation = the End Site OFFSET); if that name is taken, `<parent>_End.1`, `.2`, ...
//! * Joints are in file order (depth-first, parents first). **Several ROOTs** are accepted
//!   (the cs.wisc.edu notes allow them): each starts a tree with no parent, in the same skeleton.
//! * Rest transform of every joint: the (scaled) OFFSET, identity rotation.
//! * [`JointKind`] from the channels: one rotation channel → pin about that axis; two or three
//!   rotation channels → ball (twist axis: the direction of the first child's OFFSET, or +Y);
//!   one position channel only → prismatic along it; other position channels → free; none →
//!   fixed.
//! * [`UpAxis::Z`] converts a Z-up file to Y-up by a -90° rotation about X, applied to every
//!   offset, position value and rotation axis (`(x, y, z) → (x, z, -y)`), so joint frames stay
//!   aligned with the parent's and rest rotations stay identity.
//!
//! # Accepted syntax and decisions
//! Keywords and channel names in any letter case; tokens separated by any mix of spaces, tabs,
//! CR and LF (CRLF files); braces may share a line with other tokens (`ROOT Hips {`);
//! numbers as Rust's `f64` parser takes them (`1e-3`, `+2`, `.0083333`) but NaN and infinities
//! are refused; joint names may contain spaces (all tokens on the keyword's line before `{`).
//! CHANNELS may list any subset of the six channels in any order (0 to 6, no repeats).
//! The MOTION section is read line by line: each non-blank line is one frame and must hold
//! exactly as many values as the hierarchy declares channels. Blank lines (trailing or in
//! between) are skipped. The number of frame lines must equal `Frames:`.
//! * `Frames: 0` (or negative) is an **error**: a [`MocapClip`] needs at least one frame and a
//!   motion file without motion is most likely a broken export.
//! * A hierarchy with no channels at all is an error (nothing to animate).
//! * Duplicate joint names are an error naming both lines.
//!
//! Every error is an [`Error`] with the line number; [`load_bvh`] adds the file. Parsing is
//! linear in the file size, uses no recursion, and never panics on any input.

mod lexer;
mod parser;
#[cfg(test)]
mod tests;

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use glam::{DQuat, DVec3};

use super::MocapClip;
use crate::error::Error;
use crate::joint::JointKind;
use crate::skeleton::{Joint, Skeleton};
use crate::transform::Transform;

/// How position channels combine with the joint's OFFSET.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RootPosition {
    /// A position channel replaces that OFFSET component (pybvh, bvhio).
    #[default]
    Replace,
    /// Position channel values are added to the OFFSET (three.js BVHLoader).
    AddToOffset,
}

/// The file's up axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpAxis {
    /// Y-up (the usual BVH convention): no change.
    #[default]
    Y,
    /// Z-up: rotated -90° about X into Y-up.
    Z,
}

/// How to read a BVH file.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhOptions {
    /// How position channels combine with a joint's OFFSET (default: they replace it).
    pub root_position: RootPosition,
    /// Multiplies every offset and position value (e.g. 0.0564440 turns CMU units into metres).
    /// Must be positive and finite.
    pub scale: f64,
    /// The file's up axis (default Y).
    pub up_axis: UpAxis,
}

impl Default for BvhOptions {
    fn default() -> Self {
        BvhOptions { root_position: RootPosition::Replace, scale: 1.0, up_axis: UpAxis::Y }
    }
}

/// One BVH channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Translation along X, in file units.
    Xposition,
    /// Translation along Y, in file units.
    Yposition,
    /// Translation along Z, in file units.
    Zposition,
    /// Rotation about X, in degrees.
    Xrotation,
    /// Rotation about Y, in degrees.
    Yrotation,
    /// Rotation about Z, in degrees.
    Zrotation,
}

impl Channel {
    /// Every channel, positions first, each in X, Y, Z order.
    pub const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// Parses a channel name, ignoring letter case (`Xposition`, `ZROTATION`).
    pub fn parse(name: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.name().eq_ignore_ascii_case(name))
    }

    /// The channel's name as BVH files write it (`Xposition`, ..., `Zrotation`).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// Whether it is a translation channel.
    pub fn is_position(self) -> bool {
        matches!(self, Channel::Xposition | Channel::Yposition | Channel::Zposition)
    }

    /// Whether it is a rotation channel.
    pub fn is_rotation(self) -> bool {
        !self.is_position()
    }

    /// 0, 1, 2 for X, Y, Z.
    pub fn axis_index(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }

    /// The unit axis, in file coordinates.
    pub fn axis(self) -> DVec3 {
        [DVec3::X, DVec3::Y, DVec3::Z][self.axis_index()]
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A parsed BVH file: its skeleton and its motion as local transforms.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhFile {
    /// The HIERARCHY as a skeleton: one joint per ROOT, JOINT and End Site, in file order.
    pub skeleton: Skeleton,
    /// The MOTION section: every frame's local transforms.
    pub clip: MocapClip,
    /// The channels of each skeleton joint as listed in the file (empty for End Sites).
    pub channels: Vec<Vec<Channel>>,
    /// Seconds per frame.
    pub frame_time: f64,
}

/// Parses BVH text. Errors carry the line number.
pub fn parse_bvh(text: &str, options: &BvhOptions) -> Result<BvhFile, Error> {
    if !(options.scale.is_finite() && options.scale > 0.0) {
        return Err(Error::field("scale", format!("must be a positive finite number, got {}", options.scale)));
    }
    let raw = parser::parse(text)?;
    build(raw, options)
}

/// Files larger than this are refused rather than read into memory.
const MAX_FILE_BYTES: u64 = 1 << 30;

/// Reads and parses a BVH file. Errors carry the file and line.
pub fn load_bvh(path: &Path, options: &BvhOptions) -> Result<BvhFile, Error> {
    // Only regular files: reading a FIFO or a device could block or never end.
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::new("not a regular file").in_file(path));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(
            Error::new(format!("file is {} bytes, more than the {MAX_FILE_BYTES} accepted", meta.len())).in_file(path)
        );
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    // Joint names in old files are sometimes Latin-1: keep going with replacement characters.
    let text = String::from_utf8_lossy(&bytes);
    parse_bvh(&text, options).map_err(|e| e.in_file(path))
}

/// File coordinates to output coordinates (the up-axis conversion; exact, a permutation).
fn convert(v: DVec3, up: UpAxis) -> DVec3 {
    match up {
        UpAxis::Y => v,
        // Rx(-90°): (x, y, z) -> (x, z, -y), so file +Z becomes +Y.
        UpAxis::Z => DVec3::new(v.x, v.z, -v.y),
    }
}

fn build(raw: parser::RawBvh<'_>, options: &BvhOptions) -> Result<BvhFile, Error> {
    let nodes = &raw.nodes;
    let up = options.up_axis;
    let scale = options.scale;

    // Names: joints must be unique; End Sites get `<parent>_End`, made unique.
    let mut taken: HashMap<String, usize> = HashMap::with_capacity(nodes.len());
    for node in nodes.iter().filter(|n| !n.end_site) {
        if let Some(first) = taken.insert(node.name.clone(), node.line) {
            return Err(Error::new(format!("joint name '{}' is used twice (first on line {first})", node.name))
                .at_line(node.line));
        }
    }
    let mut names: Vec<String> = Vec::with_capacity(nodes.len());
    for node in nodes {
        if !node.end_site {
            names.push(node.name.clone());
            continue;
        }
        // An End Site always has a parent (it is only accepted inside a block).
        let parent = node.parent.map_or("", |p| nodes[p].name.as_str());
        let base = format!("{parent}_End");
        let mut name = base.clone();
        let mut k = 1;
        while taken.contains_key(&name) {
            name = format!("{base}.{k}");
            k += 1;
        }
        taken.insert(name.clone(), node.line);
        names.push(name);
    }

    let mut first_child: Vec<Option<usize>> = vec![None; nodes.len()];
    for (i, node) in nodes.iter().enumerate() {
        if let Some(p) = node.parent {
            first_child[p].get_or_insert(i);
        }
    }

    let mut joints = Vec::with_capacity(nodes.len());
    for (i, node) in nodes.iter().enumerate() {
        let rotations = node.channels.iter().filter(|c| c.is_rotation()).count();
        let positions = node.channels.len() - rotations;
        let kind = match (positions, rotations) {
            (0, 0) => JointKind::Fixed,
            (0, 1) => JointKind::Pin { axis: convert(node.channels[0].axis(), up), limits: None },
            (0, _) => {
                let dir = first_child[i].map_or(DVec3::ZERO, |c| convert(nodes[c].offset, up));
                let twist_axis = if dir.length() > 1e-12 { dir.normalize() } else { DVec3::Y };
                JointKind::Ball { twist_axis, swing_limit: None, twist_limits: None }
            }
            (1, 0) => JointKind::Prismatic { axis: convert(node.channels[0].axis(), up), limits: None },
            _ => JointKind::Free,
        };
        joints.push(Joint {
            name: std::mem::take(&mut names[i]),
            parent: node.parent,
            rest: Transform::from_translation(convert(node.offset * scale, up)),
            kind,
        });
    }
    if let Some(node) = nodes.iter().find(|n| !(n.offset * scale).is_finite()) {
        return Err(Error::new(format!("the OFFSET overflows when scaled by {scale}")).at_line(node.line));
    }
    let skeleton = Skeleton::new(joints)?;

    // Each node's transform where no channel moves it; the nodes the frames rotate and move.
    let axes: Vec<DVec3> = Channel::ALL.iter().map(|c| convert(c.axis(), up)).collect();
    let still: Vec<Transform> =
        nodes.iter().map(|n| Transform::from_translation(convert(n.offset * scale, up))).collect();
    let rotated: Vec<usize> = (0..nodes.len()).filter(|&i| nodes[i].channels.iter().any(|c| c.is_rotation())).collect();
    let moved: Vec<usize> = (0..nodes.len()).filter(|&i| nodes[i].channels.iter().any(|c| c.is_position())).collect();
    let mut rotations = Vec::with_capacity(raw.frames_to_reserve() * rotated.len());
    let mut translations = Vec::with_capacity(raw.frames_to_reserve() * moved.len());
    raw.frames(|_, line, values| {
        let mut k = 0;
        for node in nodes {
            let mut t = node.offset;
            let mut q = DQuat::IDENTITY;
            let (mut rotates, mut moves) = (false, false);
            for &ch in &node.channels {
                let v = values[k];
                k += 1;
                if ch.is_position() {
                    moves = true;
                    let a = ch.axis_index();
                    match options.root_position {
                        RootPosition::Replace => t[a] = v,
                        RootPosition::AddToOffset => t[a] += v,
                    }
                } else {
                    rotates = true;
                    q *= DQuat::from_axis_angle(axes[3 + ch.axis_index()], v.to_radians());
                }
            }
            if moves {
                let translation = convert(t * scale, up);
                if !translation.is_finite() {
                    // Only a large `scale` can do this: every value read is finite.
                    return Err(Error::new(format!(
                        "the position of '{}' overflows when scaled by {scale}",
                        node.name
                    ))
                    .at_line(line));
                }
                translations.push(translation);
            }
            if rotates {
                rotations.push(q);
            }
        }
        Ok(())
    })?;
    let clip = MocapClip::from_channels(raw.frame_time, still, rotated, moved, rotations, translations)?;
    let channels = raw.nodes.into_iter().map(|n| n.channels).collect();
    Ok(BvhFile { skeleton, clip, channels, frame_time: raw.frame_time })
}
