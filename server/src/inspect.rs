//! `kinetrace inspect FILE [--json]`: what a rig or clip file holds (the inspection itself is
//! `jobs::inspect`; this prints it as text, or as its stable JSON form).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use jobs::{Inspection, inspect};

/// Prints the inspection of `file`.
pub(crate) fn run(file: &Path, json: bool) -> Result<ExitCode> {
    let i = inspect(file)?;
    let text = if json { serde_json::to_string_pretty(&i)? + "\n" } else { as_text(&i) };
    // A reader that stops early (`kinetrace inspect FILE | head`) is not an error.
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
        r => r.map(|_| ExitCode::SUCCESS).map_err(Into::into),
    }
}

/// The inspection for people: one section per part, the joint tree indented.
fn as_text(i: &Inspection) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}: {}", i.file, i.kind.replace('_', " "));
    if let Some(rig) = &i.rig {
        let _ = writeln!(s, "rig '{}': {} joint(s)", rig.name, rig.joints.len());
        for j in &rig.joints {
            let limits = j.limits.as_ref().map_or(String::new(), |l| {
                // Lower bounds before upper ones (the JSON map is sorted by name).
                const ORDER: [&str; 7] =
                    ["min_deg", "max_deg", "swing_deg", "twist_min_deg", "twist_max_deg", "min", "max"];
                let mut limits: Vec<_> = l.iter().collect();
                limits.sort_by_key(|(k, _)| ORDER.iter().position(|o| o == k).unwrap_or(ORDER.len()));
                let parts: Vec<String> = limits
                    .into_iter()
                    .map(|(k, v)| format!("{k} {}", v.as_f64().map_or(v.to_string(), |v| format!("{v:.2}"))))
                    .collect();
                format!(", limits {}", parts.join(", "))
            });
            let _ = writeln!(s, "  {}{} ({}{limits})", "  ".repeat(j.depth), j.name, j.kind);
        }
        if rig.skins.is_empty() {
            let _ = writeln!(s, "skins: none (the deformation checks have nothing to judge)");
        }
        for k in &rig.skins {
            let _ = writeln!(
                s,
                "skin {}[{}]: {} joint(s), {} vertices, at most {} influence(s) per vertex",
                k.mesh, k.primitive, k.joints, k.vertices, k.max_influences
            );
        }
        for m in &rig.meshes {
            let morph =
                if m.morph_targets > 0 { format!(", {} morph target(s)", m.morph_targets) } else { String::new() };
            let material = m.material.map_or(String::new(), |x| format!(", material {x}"));
            let _ = writeln!(
                s,
                "mesh {}[{}]: {} vertices, {} triangles{morph}{material}",
                m.name, m.primitive, m.vertices, m.triangles
            );
        }
        for (n, m) in rig.materials.iter().enumerate() {
            let textures =
                if m.textures.is_empty() { String::new() } else { format!(", textures {}", m.textures.join(", ")) };
            let _ = writeln!(
                s,
                "material {n} {}: base colour {:?}, metallic {}, roughness {}{textures}",
                m.name.as_deref().unwrap_or("(unnamed)"),
                m.base_color_factor,
                m.metallic,
                m.roughness
            );
        }
        for c in &rig.cameras {
            let fov = c.yfov_deg.map_or(String::new(), |f| format!(", vertical fov {f:.1} deg"));
            let _ = writeln!(
                s,
                "camera {} on node {}: {}{fov}",
                c.name.as_deref().unwrap_or("(unnamed)"),
                c.node,
                c.projection
            );
        }
    }
    if i.animations.is_empty() {
        let _ = writeln!(s, "animations: none");
    }
    for a in &i.animations {
        let _ = writeln!(
            s,
            "animation '{}': {:.3} s ({:.3} to {:.3}), {} channel(s), {} key(s), {}",
            a.name,
            a.duration_s,
            a.start_s,
            a.end_s,
            a.channels.len(),
            a.keys,
            a.interpolations.join(", ")
        );
    }
    if let Some(b) = &i.bvh {
        let _ = writeln!(s, "bvh: {} frame(s), frame time {} s ({:.3} fps)", b.frames, b.frame_time_s, b.fps);
        for j in b.channels.iter().filter(|j| !j.channels.is_empty()) {
            let _ = writeln!(s, "  {}: {}", j.joint, j.channels.join(" "));
        }
    }
    if let Some(u) = &i.usd {
        let _ = writeln!(
            s,
            "usd: {}, upAxis {}, metersPerUnit {}, {} time codes per second, start time code {}",
            u.encoding, u.up_axis, u.meters_per_unit, u.time_codes_per_second, u.start_time_code
        );
        let _ = writeln!(s, "  converted to Y up, metres: {}", u.conversion);
    }
    for w in &i.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
}
