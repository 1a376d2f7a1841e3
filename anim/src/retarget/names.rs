//! What joint names say: a body part and a side, through a table of common aliases. With
//! the structural labelling ([`super::body`]) names only decide left from right and break
//! ties; [`body_part`] alone matches joints of skeletons that have no humanoid structure.

/// Which side of the body a joint is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The character's left.
    Left,
    /// The character's right.
    Right,
    /// On the midline, or no side marker in the name.
    Centre,
}

/// Body parts and the names they go by once side markers, separators, letter case and common
/// rig prefixes are removed (BVH/CMU, Mixamo, Unreal, Blender Rigify/metarig, Unity humanoid).
const PARTS: &[(&str, &[&str])] = &[
    ("hips", &["hips", "hip", "pelvis", "root_hips"]),
    ("spine", &["spine", "lowerback", "spine0", "spine01", "abdomen", "torso"]),
    ("chest", &["spine1", "spine02", "chest", "spine001"]),
    ("upperchest", &["spine2", "spine03", "upperchest", "spine002"]),
    ("neck", &["neck", "neck01", "neck1"]),
    ("head", &["head"]),
    ("shoulder", &["shoulder", "collar", "clavicle", "clav"]),
    ("upperarm", &["arm", "uparm", "upperarm", "humerus", "shoulderjoint"]),
    ("forearm", &["forearm", "lowarm", "lowerarm", "elbow"]),
    ("hand", &["hand", "wrist"]),
    ("upperleg", &["upleg", "thigh", "upperleg", "femur"]),
    ("lowerleg", &["leg", "lowleg", "lowerleg", "shin", "calf", "knee", "tibia"]),
    ("foot", &["foot", "ankle"]),
    ("toe", &["toebase", "toe", "toes", "ball"]),
];

/// `(side, part)` for a joint name, e.g. `LeftUpLeg`, `thigh_l`, `upperleg.L`,
/// `mixamorig:LeftUpLeg` -> `(Left, "upperleg")`; `Hips`/`hip`/`pelvis` -> `(Centre, "hips")`.
pub fn body_part(name: &str) -> Option<(Side, &'static str)> {
    let mut words = words(name);
    // Rig prefixes that carry no meaning.
    while words.first().is_some_and(|w| {
        matches!(w.as_str(), "mixamorig" | "bip01" | "bip" | "def" | "b" | "j" | "jnt" | "bn" | "bone" | "org" | "c")
    }) {
        words.remove(0);
    }
    let mut side = Side::Centre;
    let mut rest = Vec::new();
    for (i, w) in words.iter().enumerate() {
        let first_or_last = i == 0 || i == words.len() - 1;
        match w.as_str() {
            "left" => side = Side::Left,
            "right" => side = Side::Right,
            "l" if first_or_last => side = Side::Left,
            "r" if first_or_last => side = Side::Right,
            _ => rest.push(w.as_str()),
        }
    }
    let joined: String = rest.concat();
    // Trailing numbering like Fox's `b_LeftLeg01_015` or `Spine_02` when not in the table.
    let candidates = [joined.clone(), joined.trim_end_matches(|c: char| c.is_ascii_digit()).to_string()];
    for cand in candidates.iter() {
        for (part, aliases) in PARTS {
            if aliases.contains(&cand.as_str()) {
                let centre = matches!(*part, "hips" | "spine" | "chest" | "upperchest" | "neck" | "head");
                if centre != (side == Side::Centre) {
                    return None;
                }
                return Some((side, part));
            }
        }
    }
    None
}

/// A name split into lower-case words at separators and camel-case boundaries, without a
/// namespace (`mixamorig:LeftUpLeg` -> `left`, `up`, `leg`).
fn words(name: &str) -> Vec<String> {
    let name = name.rsplit([':', '|']).next().unwrap_or(name);
    let mut words: Vec<String> = Vec::new();
    let mut cur = String::new();
    let chars: Vec<char> = name.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        let boundary = !c.is_alphanumeric()
            || (c.is_uppercase() && i > 0 && chars[i - 1].is_lowercase())
            || (c.is_uppercase()
                && i > 0
                && chars[i - 1].is_uppercase()
                && chars.get(i + 1).is_some_and(|n| n.is_lowercase()));
        if boundary && !cur.is_empty() {
            words.push(std::mem::take(&mut cur));
        }
        if c.is_alphanumeric() {
            cur.extend(c.to_lowercase());
        }
    }
    if !cur.is_empty() {
        words.push(cur);
    }
    words
}

/// The side a joint name states, if any: a word `left`/`right` (or starting so, as in
/// `leftcollar`), or a lone `l`/`r` word anywhere (`arm_joint_L_1`, `LHipJoint`, `thigh.R`),
/// or an `l`/`r` glued to a body word (`lhand`, `rshin`). [`Side::Centre`] when the name says
/// nothing about a side.
pub fn name_side(name: &str) -> Side {
    let words = words(name);
    for w in &words {
        match w.as_str() {
            "left" | "l" => return Side::Left,
            "right" | "r" => return Side::Right,
            _ => {}
        }
        if w.starts_with("left") {
            return Side::Left;
        }
        if w.starts_with("right") {
            return Side::Right;
        }
    }
    const BODY: &[&str] = &[
        "hand", "arm", "shoulder", "shldr", "collar", "clav", "fore", "elbow", "wrist", "finger", "thumb", "leg",
        "hip", "thigh", "knee", "shin", "ankle", "foot", "toe",
    ];
    for w in &words {
        for (prefix, side) in [('l', Side::Left), ('r', Side::Right)] {
            if let Some(rest) = w.strip_prefix(prefix)
                && BODY.iter().any(|b| rest.starts_with(b))
            {
                return side;
            }
        }
    }
    Side::Centre
}
