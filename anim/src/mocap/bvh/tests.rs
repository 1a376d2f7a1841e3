//! Grammar and error cases on inline BVH text.

use glam::{DQuat, DVec3};

use super::*;

const TWO_JOINTS: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 0 0 0
4 5 6 10 20 30 40 50 60
";

fn parse(text: &str) -> BvhFile {
    match parse_bvh(text, &BvhOptions::default()) {
        Ok(f) => f,
        Err(e) => panic!("parse failed: {e}"),
    }
}

fn parse_err(text: &str) -> String {
    match parse_bvh(text, &BvhOptions::default()) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// Asserts that the error names `line` and contains every one of `words`.
#[track_caller]
fn assert_err(text: &str, line: usize, words: &[&str]) {
    let msg = parse_err(text);
    assert!(msg.starts_with(&format!("line {line}: ")), "expected line {line} in: {msg}");
    for w in words {
        assert!(msg.contains(w), "expected '{w}' in: {msg}");
    }
}

fn rot(axis: DVec3, deg: f64) -> DQuat {
    DQuat::from_axis_angle(axis, deg.to_radians())
}

fn close_q(a: DQuat, b: DQuat) -> bool {
    a.dot(b).abs() > 1.0 - 1e-14
}

#[test]
fn parses_skeleton_channels_and_frames() {
    let f = parse(TWO_JOINTS);
    let names: Vec<_> = f.skeleton.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["Hips", "Spine", "Spine_End"]);
    let parents: Vec<_> = f.skeleton.joints().iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(1)]);
    assert_eq!(f.skeleton.joint(0).kind, JointKind::Free);
    assert_eq!(
        f.skeleton.joint(1).kind,
        JointKind::Ball { twist_axis: DVec3::Y, swing_limit: None, twist_limits: None }
    );
    assert_eq!(f.skeleton.joint(2).kind, JointKind::Fixed);
    assert_eq!(f.skeleton.joint(2).rest.translation, DVec3::new(0.0, 5.0, 0.0));
    assert_eq!(f.channels[1], [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation]);
    assert!(f.channels[2].is_empty());
    assert_eq!(f.frame_time, 0.5);
    assert_eq!(f.clip.frame_count(), 2);
    assert_eq!(f.clip.joint_count(), 3);
    let fr = f.clip.frame(1);
    assert_eq!(fr[0].translation, DVec3::new(4.0, 5.0, 6.0));
    // Listed order, intrinsic: Rz * Rx * Ry.
    let expect = rot(DVec3::Z, 10.0) * rot(DVec3::X, 20.0) * rot(DVec3::Y, 30.0);
    assert!(close_q(fr[0].rotation, expect));
    let expect = rot(DVec3::Z, 40.0) * rot(DVec3::X, 50.0) * rot(DVec3::Y, 60.0);
    assert!(close_q(fr[1].rotation, expect));
    assert_eq!(fr[1].translation, DVec3::new(0.0, 10.0, 0.0));
    assert_eq!(fr[2], f.skeleton.joint(2).rest);
}

#[test]
fn channel_order_is_the_listed_order() {
    for order in ["Xrotation Yrotation Zrotation", "Yrotation Zrotation Xrotation", "zrotation yrotation XROTATION"] {
        let text = format!(
            "HIERARCHY\nROOT A\n{{\nOFFSET 0 0 0\nCHANNELS 3 {order}\n}}\nMOTION\nFrames: 1\nFrame Time: 1\n10 20 30\n"
        );
        let f = parse(&text);
        let mut expect = DQuat::IDENTITY;
        for (name, deg) in order.split(' ').zip([10.0, 20.0, 30.0]) {
            expect *= rot(Channel::parse(name).unwrap().axis(), deg);
        }
        assert!(close_q(f.clip.frame(0)[0].rotation, expect), "order {order}");
    }
}

#[test]
fn position_channels_anywhere_in_the_list_and_subsets() {
    // Rotation first, then positions in a shuffled order; only two of three positions.
    let text = "HIERARCHY\nROOT A\n{\nOFFSET 1 2 3\nCHANNELS 3 Yrotation Zposition Xposition\n}\nMOTION\nFrames: 1\nFrame Time: 1\n90 30 10\n";
    let f = parse(text);
    let t = f.clip.frame(0)[0];
    assert_eq!(t.translation, DVec3::new(10.0, 2.0, 30.0));
    assert!(close_q(t.rotation, rot(DVec3::Y, 90.0)));
    assert_eq!(f.skeleton.joint(0).kind, JointKind::Free);
    let add = BvhOptions { root_position: RootPosition::AddToOffset, ..Default::default() };
    let f = parse_bvh(text, &add).unwrap();
    assert_eq!(f.clip.frame(0)[0].translation, DVec3::new(11.0, 2.0, 33.0));
}

#[test]
fn joint_kinds_from_channels() {
    let text = "HIERARCHY
ROOT R
{
  OFFSET 0 0 0
  CHANNELS 1 Yposition
  JOINT Elbow
  {
    OFFSET 0 1 0
    CHANNELS 1 Zrotation
    JOINT Wrist
    {
      OFFSET 0 1 0
      CHANNELS 2 Xrotation Yrotation
      End Site
      {
        OFFSET 3 0 4
      }
    }
  }
  JOINT Slider
  {
    OFFSET 1 0 0
    CHANNELS 2 Xposition Zposition
  }
  JOINT Stiff
  {
    OFFSET 1 0 0
    CHANNELS 0
  }
}
MOTION
Frames: 1
Frame Time: 0.1
5 90 1 2 7 8
";
    let f = parse(text);
    let kind = |name: &str| f.skeleton.joint(f.skeleton.find(name).unwrap()).kind;
    assert_eq!(kind("R"), JointKind::Prismatic { axis: DVec3::Y, limits: None });
    assert_eq!(kind("Elbow"), JointKind::Pin { axis: DVec3::Z, limits: None });
    let JointKind::Ball { twist_axis, swing_limit: None, twist_limits: None } = kind("Wrist") else {
        panic!("Wrist should be a ball joint: {:?}", kind("Wrist"));
    };
    assert!((twist_axis - DVec3::new(0.6, 0.0, 0.8)).length() < 1e-15);
    assert_eq!(kind("Slider"), JointKind::Free);
    assert_eq!(kind("Stiff"), JointKind::Fixed);
    assert_eq!(kind("Wrist_End"), JointKind::Fixed);
    let fr = f.clip.frame(0);
    assert_eq!(fr[0].translation, DVec3::new(0.0, 5.0, 0.0));
    assert!(close_q(fr[1].rotation, rot(DVec3::Z, 90.0)));
    assert_eq!(fr[4].translation, DVec3::new(7.0, 0.0, 8.0));
}

#[test]
fn crlf_tabs_braces_on_one_line_and_number_forms() {
    let text = "HIERARCHY\r\nROOT\tHips {\r\n\tOFFSET\t+1.5e0\t-2E-1 .25\r\n\tCHANNELS 3 Xposition Yposition Zposition\r\n\tEnd Site { OFFSET 1e-3 0 0 }\r\n}\r\nMOTION\r\nFrames:\t2\r\nFrame Time:\t.0083333\r\n1e2 +3 -4.5e-1\r\n\t0 0 0\t\r\n\r\n\r\n";
    let f = parse(text);
    assert_eq!(f.skeleton.len(), 2);
    assert_eq!(f.skeleton.joint(0).rest.translation, DVec3::new(1.5, -0.2, 0.25));
    assert_eq!(f.skeleton.joint(1).rest.translation, DVec3::new(1e-3, 0.0, 0.0));
    assert_eq!(f.frame_time, 0.0083333);
    assert_eq!(f.clip.frame(0)[0].translation, DVec3::new(100.0, 3.0, -0.45));
    assert_eq!(f.clip.frame_count(), 2);
}

#[test]
fn glued_labels_and_lowercase_keywords() {
    let text = "hierarchy\nroot A{offset 0 0 0 channels 1 xrotation}\nmotion\nframes:3\nframe time :0.25\n1\n\n2\n3\n";
    let f = parse(text);
    assert_eq!(f.clip.frame_count(), 3);
    assert_eq!(f.frame_time, 0.25);
    assert!(close_q(f.clip.frame(2)[0].rotation, rot(DVec3::X, 3.0)));
}

#[test]
fn names_with_spaces_and_end_site_name_collisions() {
    let text = "HIERARCHY
ROOT Left Arm
{
  OFFSET 0 0 0
  CHANNELS 1 Xrotation
  End Site
  {
    OFFSET 0 1 0
  }
  End Site
  {
    OFFSET 0 2 0
  }
  JOINT Left Arm_End
  {
    OFFSET 0 3 0
    CHANNELS 1 Xrotation
  }
}
MOTION
Frames: 1
Frame Time: 1
0 0
";
    let f = parse(text);
    let names: Vec<_> = f.skeleton.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["Left Arm", "Left Arm_End.1", "Left Arm_End.2", "Left Arm_End"]);
}

#[test]
fn two_roots_make_two_trees() {
    let text = "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nROOT B\n{\nOFFSET 1 0 0\nCHANNELS 1 Yposition\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 1\n0 7\n";
    let f = parse(text);
    let parents: Vec<_> = f.skeleton.joints().iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, None, Some(1)]);
    assert_eq!(f.clip.frame(0)[1].translation, DVec3::new(1.0, 7.0, 0.0));
}

#[test]
fn scale_and_z_up() {
    let text = "HIERARCHY\nROOT A\n{\nOFFSET 0 0 1\nCHANNELS 4 Xposition Yposition Zposition Zrotation\nJOINT B\n{\nOFFSET 0 0 2\nCHANNELS 1 Xrotation\n}\n}\nMOTION\nFrames: 1\nFrame Time: 1\n1 2 3 90 0\n";
    let opts = BvhOptions { scale: 2.0, up_axis: UpAxis::Z, ..Default::default() };
    let f = parse_bvh(text, &opts).unwrap();
    // File Z-up (x, y, z) -> Y-up (x, z, -y), then scaled.
    assert_eq!(f.skeleton.joint(0).rest.translation, DVec3::new(0.0, 2.0, 0.0));
    assert_eq!(f.skeleton.joint(1).rest.translation, DVec3::new(0.0, 4.0, 0.0));
    assert_eq!(f.skeleton.joint(1).kind, JointKind::Pin { axis: DVec3::X, limits: None });
    let fr = f.clip.frame(0);
    assert_eq!(fr[0].translation, DVec3::new(2.0, 6.0, -4.0));
    // A rotation about the file's Z (up) is a rotation about output Y.
    assert!(close_q(fr[0].rotation, rot(DVec3::Y, 90.0)));
    // World positions are the file's, converted: B at file (1,2,3) + Rz(90)*(0,0,2) = (1,2,5).
    let world = fr[0].to_affine() * fr[1].to_affine();
    assert!((world.translation - DVec3::new(2.0, 10.0, -4.0)).length() < 1e-12);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = parse_bvh(text, &BvhOptions { scale: bad, ..Default::default() }).unwrap_err();
        assert!(e.to_string().contains("scale"), "{e}");
    }
}

#[test]
fn deep_nesting_does_not_recurse() {
    let depth = 20_000;
    let mut text = String::from("HIERARCHY\n");
    for i in 0..depth {
        text.push_str(if i == 0 { "ROOT j0 {\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n" } else { "" });
        if i > 0 {
            text.push_str(&format!("JOINT j{i} {{ OFFSET 0 1 0 CHANNELS 1 Zrotation\n"));
        }
    }
    text.push_str(&"}".repeat(depth));
    text.push_str("\nMOTION\nFrames: 1\nFrame Time: 1\n");
    text.push_str(&"1 ".repeat(depth));
    text.push('\n');
    let f = parse(&text);
    assert_eq!(f.skeleton.len(), depth);
    // Unclosed deep nesting: an error, not a stack overflow.
    let cut = text.find("}").unwrap();
    let e = parse_err(&text[..cut]);
    assert!(e.contains("no closing '}'"), "{e}");
}

// ---- errors ----

#[test]
fn empty_file_and_missing_hierarchy() {
    assert_err("", 1, &["empty file", "HIERARCHY"]);
    assert_err("  \r\n\t\n", 1, &["empty file"]);
    assert_err("\nROOT A\n", 2, &["starts with HIERARCHY", "'ROOT'"]);
}

#[test]
fn frame_count_mismatch() {
    // Fewer lines than declared: names the Frames line.
    let fewer = TWO_JOINTS.replace("Frames: 2", "Frames: 3");
    assert_err(&fewer, 17, &["Frames: 3", "only 2 motion line"]);
    // More lines than declared: names the extra line.
    let more = TWO_JOINTS.replace("Frames: 2", "Frames: 1");
    assert_err(&more, 20, &["more motion lines", "1 frame", "line 17"]);
}

#[test]
fn truncated_and_overlong_motion_lines() {
    let short = TWO_JOINTS.replace("4 5 6 10 20 30 40 50 60", "4 5 6 10 20 30 40 50");
    assert_err(&short, 20, &["frame 2", "8 values", "9 channels", "truncated"]);
    let long = TWO_JOINTS.replace("1 2 3 0 0 0 0 0 0", "1 2 3 0 0 0 0 0 0 7");
    assert_err(&long, 19, &["frame 1", "10 values", "9 channels"]);
}

#[test]
fn bad_numbers() {
    for bad in ["nan", "NaN", "inf", "-infinity", "1e999", "abc", "1,5", "0x10"] {
        let text = TWO_JOINTS.replace("4 5 6 10", &format!("4 5 {bad} 10"));
        assert_err(&text, 20, &["frame 2, value 3", bad]);
        let text = TWO_JOINTS.replace("OFFSET 0 10 0", &format!("OFFSET 0 {bad} 0"));
        assert_err(&text, 8, &["OFFSET", bad]);
    }
}

#[test]
fn errors_say_their_kind() {
    let kind = |text: &str| parse_bvh(text, &BvhOptions::default()).unwrap_err().kind;
    assert_eq!(kind(""), crate::ErrorKind::Syntax);
    assert_eq!(kind(&TWO_JOINTS.replace("4 5 6 10", "4 5 abc 10")), crate::ErrorKind::Syntax);
    assert_eq!(kind(&TWO_JOINTS.replace("4 5 6 10", "4 5 nan 10")), crate::ErrorKind::InvalidValue);
}

#[test]
fn missing_braces() {
    // Missing '{' after a JOINT.
    let text = TWO_JOINTS.replacen("  {\n    OFFSET 0 10 0", "    OFFSET 0 10 0", 1);
    assert_err(&text, 7, &["expected '{'", "JOINT Spine", "'OFFSET'"]);
    // Missing '}' before MOTION.
    let text = TWO_JOINTS.replace("}\nMOTION", "MOTION");
    assert_err(&text, 15, &["MOTION inside the block of 'Hips'", "missing '}'"]);
    // Missing '}' at the end of the file.
    assert_err("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\n", 4, &["end of file", "'A'", "line 3", "no closing"]);
    // An extra '}'.
    let text = TWO_JOINTS.replace("}\nMOTION", "}\n}\nMOTION");
    assert_err(&text, 16, &["'}' without a matching '{'"]);
}

#[test]
fn channel_count_mismatch() {
    let fewer_names = TWO_JOINTS.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation");
    assert_err(&fewer_names, 10, &["CHANNELS 3 on line 9", "2 channel name", "'End'", "does not match"]);
    let more_names = TWO_JOINTS.replace("CHANNELS 3 Zrotation", "CHANNELS 2 Zrotation");
    assert_err(&more_names, 9, &["'Yrotation'", "CHANNELS on line 9", "does not match"]);
    let too_many = TWO_JOINTS.replace("CHANNELS 3 Zrotation", "CHANNELS 7 Zrotation");
    assert_err(&too_many, 9, &["at most 6"]);
    let not_a_count = TWO_JOINTS.replace("CHANNELS 3 Zrotation", "CHANNELS Zrotation");
    assert_err(&not_a_count, 9, &["channel count", "'Zrotation'"]);
    let repeated =
        TWO_JOINTS.replace("Zrotation Xrotation Yrotation\n    End", "Zrotation Xrotation Zrotation\n    End");
    assert_err(&repeated, 9, &["Zrotation is listed twice"]);
    let misspelt =
        TWO_JOINTS.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrot Yrotation");
    assert_err(&misspelt, 9, &["1 channel name", "'Xrot'"]);
}

#[test]
fn bad_frame_counts_and_times() {
    for (bad, why) in [("0", "at least 1"), ("-2", "at least 1"), ("2.5", "whole number"), ("x", "whole number")] {
        let text = TWO_JOINTS.replace("Frames: 2", &format!("Frames: {bad}"));
        assert_err(&text, 17, &["Frames", why]);
    }
    for (bad, why) in [
        ("0", "positive"),
        ("-0.1", "positive"),
        ("nan", "not a finite"),
        ("inf", "not a finite"),
        ("fast", "expected a number"),
    ] {
        let text = TWO_JOINTS.replace("Frame Time: 0.5", &format!("Frame Time: {bad}"));
        assert_err(&text, 18, &["Frame Time", why]);
    }
    let text = TWO_JOINTS.replace("Frame Time: 0.5", "Frame Time:");
    assert_err(&text, 18, &["no value"]);
    let text = TWO_JOINTS.replace("Frames: 2", "Framez: 2");
    assert_err(&text, 17, &["expected 'Frames:'", "'Framez:'"]);
    let text = TWO_JOINTS.replace("Frame Time: 0.5", "Frame Time: 0.5 1 2");
    assert_err(&text, 18, &["after the Frame Time value"]);
}

#[test]
fn unknown_keywords_and_misplaced_blocks() {
    let text = TWO_JOINTS.replace("JOINT Spine", "BONE Spine");
    assert_err(&text, 6, &["unknown keyword 'BONE'", "'Hips'"]);
    let text = TWO_JOINTS.replace("ROOT Hips", "JOINT Hips");
    assert_err(&text, 2, &["JOINT outside of a ROOT block"]);
    let text = TWO_JOINTS.replace("OFFSET 0 5 0", "OFFSET 0 5 0\n CHANNELS 1 Xrotation");
    assert_err(&text, 13, &["End Site cannot have CHANNELS"]);
    let text = TWO_JOINTS.replace("End Site", "End Sight");
    assert_err(&text, 10, &["expected 'Site'"]);
    let text = TWO_JOINTS.replace("    OFFSET 0 10 0\n", "");
    assert_err(&text, 13, &["'Spine' has no OFFSET"]);
    let text = TWO_JOINTS.replace("JOINT Spine", "JOINT Hips");
    assert_err(&text, 6, &["'Hips' is used twice", "line 2"]);
    assert_err("HIERARCHY\nMOTION\nFrames: 1\n", 2, &["MOTION before any ROOT"]);
    assert_err("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\n}\n", 5, &["expected ROOT or MOTION"]);
    assert_err("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 1\nFrame Time: 1\n\n", 6, &["no CHANNELS"]);
}

#[test]
fn truncated_files_never_panic() {
    // Every prefix of a valid file either parses or is an error with a line number.
    let text = TWO_JOINTS.replace('\n', "\r\n");
    for cut in 0..text.len() {
        if let Err(e) = parse_bvh(&text[..cut], &BvhOptions::default()) {
            assert!(e.line.is_some(), "no line for cut {cut}: {e}");
        }
    }
}

#[test]
fn scaling_into_overflow_is_an_error() {
    let text = TWO_JOINTS.replace("4 5 6", "4 5 1e308");
    let e = parse_bvh(&text, &BvhOptions { scale: 10.0, ..Default::default() }).unwrap_err();
    assert_eq!(e.line, Some(20), "{e}");
    assert!(e.to_string().contains("overflows"), "{e}");
    let text = TWO_JOINTS.replace("OFFSET 0 10 0", "OFFSET 0 1e308 0");
    let e = parse_bvh(&text, &BvhOptions { scale: 10.0, ..Default::default() }).unwrap_err();
    assert_eq!(e.line, Some(6), "{e}");
}

#[test]
fn mutated_files_never_panic() {
    // A small deterministic fuzz: random byte edits drawn from the BVH alphabet.
    const ALPHABET: &[u8] = b"{}\n\r\t :.-+e0123456789XYZrotationpsiJOINTROOTEnd SiteOFFSETCHANNELSMOTIONFrames";
    let base = TWO_JOINTS.as_bytes();
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut rand = move |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    for _ in 0..3000 {
        let mut bytes = base.to_vec();
        for _ in 0..1 + rand(4) {
            let at = rand(bytes.len());
            match rand(3) {
                0 => bytes[at] = ALPHABET[rand(ALPHABET.len())],
                1 => {
                    bytes.remove(at);
                }
                _ => bytes.insert(at, ALPHABET[rand(ALPHABET.len())]),
            }
        }
        let text = String::from_utf8(bytes).unwrap();
        if let Err(e) = parse_bvh(&text, &BvhOptions::default()) {
            assert!(e.line.is_some() && !e.message.is_empty(), "{e}");
        }
    }
}
