//! BVH syntax: the HIERARCHY (token by token, with an explicit stack of open blocks, so a
//! deeply nested file cannot overflow the call stack) and the MOTION data (line by line).
//! The output is the file's content, unconverted: offsets and values in file units.

use glam::DVec3;

use super::Channel;
use super::lexer::{Lexer, Token};
use crate::error::{Error, ErrorKind};

/// One `ROOT`, `JOINT` or `End Site` block, in file (depth-first) order.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RawNode {
    /// The joint's name; empty for an End Site (named later, after its parent).
    pub name: String,
    pub parent: Option<usize>,
    pub offset: DVec3,
    pub channels: Vec<Channel>,
    pub end_site: bool,
    /// Line of the `ROOT` / `JOINT` / `End` keyword.
    pub line: usize,
}

/// The file's hierarchy and MOTION header; the motion lines stay text until [`RawBvh::frames`]
/// reads them one by one, so a long clip is never held as a second, parsed copy of itself.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RawBvh<'a> {
    pub nodes: Vec<RawNode>,
    pub frame_count: usize,
    pub frame_time: f64,
    /// Sum of the nodes' channel counts: the number of values on each motion line.
    pub channels_per_frame: usize,
    /// The text after `Frame Time:`'s value, and its line number.
    motion: &'a str,
    motion_line: usize,
    /// The line of `Frames:`.
    frames_line: usize,
}

/// A problem with the file's text at `line`: a syntax error unless the caller says otherwise.
fn err(line: usize, message: impl Into<String>) -> Error {
    Error::new(message).kind(ErrorKind::Syntax).at_line(line)
}

/// A BVH number: anything Rust's `f64` parser takes (`1e-3`, `+2`, `.5`), but finite.
fn number(tok: &str, line: usize, what: impl FnOnce() -> String) -> Result<f64, Error> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(err(line, format!("{}: '{tok}' is not a finite number", what())).kind(ErrorKind::InvalidValue)),
        Err(_) => Err(err(line, format!("{}: expected a number, found '{tok}'", what()))),
    }
}

/// An open block on the stack.
struct Open {
    node: usize,
    /// Line of the block's `{`.
    brace_line: usize,
    has_offset: bool,
    /// Line and count of the block's `CHANNELS`, once read.
    channels: Option<(usize, usize)>,
}

pub(super) fn parse(text: &str) -> Result<RawBvh<'_>, Error> {
    let mut lx = Lexer::new(text);
    let first = lx.next_token().ok_or_else(|| err(1, "empty file: a BVH file starts with HIERARCHY"))?;
    if !first.is("HIERARCHY") {
        return Err(err(first.line, format!("a BVH file starts with HIERARCHY, found '{}'", first.text)));
    }
    let mut nodes: Vec<RawNode> = Vec::new();
    let mut stack: Vec<Open> = Vec::new();
    let motion_line = loop {
        let Some(tok) = lx.next_token() else {
            return Err(match stack.last() {
                Some(open) => err(
                    lx.last_line(),
                    format!(
                        "unexpected end of file: the block of {} opened on line {} has no closing '}}'",
                        describe(&nodes[open.node]),
                        open.brace_line
                    ),
                ),
                None if nodes.is_empty() => err(lx.last_line(), "unexpected end of file: expected ROOT"),
                None => err(lx.last_line(), "unexpected end of file: expected ROOT or MOTION"),
            });
        };
        let Some(open) = stack.last_mut() else {
            // Between root blocks.
            if tok.is("ROOT") {
                open_block(&mut lx, &mut nodes, &mut stack, tok, None)?;
            } else if tok.is("MOTION") {
                if nodes.is_empty() {
                    return Err(err(tok.line, "MOTION before any ROOT: the hierarchy is empty"));
                }
                break tok.line;
            } else if tok.text == "}" {
                return Err(err(tok.line, "'}' without a matching '{'"));
            } else if tok.is("JOINT") || tok.is("End") || tok.is("OFFSET") || tok.is("CHANNELS") {
                return Err(err(tok.line, format!("{} outside of a ROOT block", tok.text)));
            } else {
                return Err(err(tok.line, format!("unknown keyword '{}' (expected ROOT or MOTION)", tok.text)));
            }
            continue;
        };
        let node = &mut nodes[open.node];
        if tok.is("OFFSET") {
            if open.has_offset {
                return Err(err(tok.line, format!("second OFFSET in the block of {}", describe(node))));
            }
            let mut offset = [0.0; 3];
            for (i, slot) in offset.iter_mut().enumerate() {
                let what = || format!("OFFSET (line {}) component {}", tok.line, i + 1);
                let value = lx
                    .next_token()
                    .ok_or_else(|| err(lx.last_line(), format!("unexpected end of file in {}", what())))?;
                *slot = number(value.text, value.line, what)?;
            }
            node.offset = DVec3::from_array(offset);
            open.has_offset = true;
        } else if tok.is("CHANNELS") {
            if node.end_site {
                return Err(err(tok.line, "an End Site cannot have CHANNELS"));
            }
            if let Some((line, _)) = open.channels {
                return Err(err(
                    tok.line,
                    format!("second CHANNELS for {} (the first is on line {line})", describe(node)),
                ));
            }
            let count_tok =
                lx.next_token().ok_or_else(|| err(lx.last_line(), "unexpected end of file: CHANNELS needs a count"))?;
            let count: usize = count_tok.text.parse().map_err(|_| {
                err(count_tok.line, format!("CHANNELS needs a channel count (0 to 6), found '{}'", count_tok.text))
            })?;
            if count > 6 {
                return Err(err(count_tok.line, format!("CHANNELS {count}: a joint has at most 6 channels")));
            }
            let mut channels = Vec::with_capacity(count);
            while channels.len() < count {
                let found = lx.peek();
                let channel = found.and_then(|t| Channel::parse(t.text));
                let (Some(t), Some(channel)) = (found, channel) else {
                    let found = found.map_or("the end of the file".to_string(), |t| format!("'{}'", t.text));
                    return Err(err(
                        found_line(&mut lx),
                        format!(
                            "CHANNELS {count} on line {} lists {} channel name(s), then {found}: the count does not match the names",
                            tok.line,
                            channels.len()
                        ),
                    ));
                };
                lx.next_token();
                if channels.contains(&channel) {
                    return Err(err(t.line, format!("channel {channel} is listed twice")));
                }
                channels.push(channel);
            }
            node.channels = channels;
            open.channels = Some((tok.line, count));
        } else if tok.is("JOINT") || tok.is("End") {
            if node.end_site {
                return Err(err(tok.line, format!("an End Site cannot contain {}: missing '}}'?", tok.text)));
            }
            let parent = open.node;
            open_block(&mut lx, &mut nodes, &mut stack, tok, Some(parent))?;
        } else if tok.text == "}" {
            if !open.has_offset {
                return Err(err(tok.line, format!("{} has no OFFSET", describe(node))));
            }
            stack.pop();
        } else if tok.is("ROOT") || tok.is("MOTION") || tok.is("HIERARCHY") {
            return Err(err(
                tok.line,
                format!(
                    "{} inside the block of {} opened on line {}: missing '}}'",
                    tok.text,
                    describe(node),
                    open.brace_line
                ),
            ));
        } else if let (Some(_), Some((line, count))) = (Channel::parse(tok.text), open.channels) {
            return Err(err(
                tok.line,
                format!(
                    "channel name '{}' after the {count} channels declared by CHANNELS on line {line}: the count does not match the names",
                    tok.text
                ),
            ));
        } else {
            return Err(err(
                tok.line,
                format!(
                    "unknown keyword '{}' in the block of {} (expected OFFSET, CHANNELS, JOINT, End Site or '}}')",
                    tok.text,
                    describe(node)
                ),
            ));
        }
    };

    let channels_per_frame: usize = nodes.iter().map(|n| n.channels.len()).sum();
    if channels_per_frame == 0 {
        return Err(err(motion_line, "the hierarchy declares no CHANNELS: there is no motion to read"));
    }

    let (frames_tok, frames_line) = labelled_value(&mut lx, &["Frames"], "Frames:")?;
    let frame_count = match frames_tok.text.parse::<i64>() {
        Ok(n) if n >= 1 => n as usize,
        Ok(n) => {
            return Err(err(
                frames_tok.line,
                format!("Frames: {n}: the frame count must be at least 1 (a clip needs a frame)"),
            ));
        }
        Err(_) => {
            return Err(err(
                frames_tok.line,
                format!("Frames: expects a whole number of frames, found '{}'", frames_tok.text),
            ));
        }
    };
    let (time_tok, _) = labelled_value(&mut lx, &["Frame", "Time"], "Frame Time:")?;
    let frame_time = number(time_tok.text, time_tok.line, || "Frame Time".to_string())?;
    if frame_time <= 0.0 {
        return Err(err(
            time_tok.line,
            format!("Frame Time: {}: must be a positive number of seconds per frame", time_tok.text),
        ));
    }

    let (motion, motion_line) = lx.rest();
    Ok(RawBvh { nodes, frame_count, frame_time, channels_per_frame, motion, motion_line, frames_line })
}

impl RawBvh<'_> {
    /// The frames to reserve room for: `Frames:`, but never more than the text can hold (two
    /// bytes per value at least), so a lying header cannot make us allocate.
    pub(super) fn frames_to_reserve(&self) -> usize {
        self.frame_count.min(self.motion.len() / (2 * self.channels_per_frame).max(1) + 1)
    }

    /// Reads the motion lines in order: `on_frame(frame index, line, values)` for each, the
    /// values in one buffer reused from frame to frame. Blank lines are skipped; a line with
    /// the wrong number of values, a value that is no number, and more or fewer lines than
    /// `Frames:` declares are errors with their line.
    pub(super) fn frames(
        &self,
        mut on_frame: impl FnMut(usize, usize, &[f64]) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let (frame_count, channels_per_frame, frames_line) =
            (self.frame_count, self.channels_per_frame, self.frames_line);
        let mut values = Vec::with_capacity(channels_per_frame);
        let mut frames_read = 0usize;
        for (i, line_text) in self.motion.split('\n').enumerate() {
            let line = self.motion_line + i;
            let mut words = split_words(line_text);
            if i == 0 {
                // The rest of the Frame Time line.
                if let Some(w) = words.next() {
                    return Err(err(
                        line,
                        format!("unexpected '{w}' after the Frame Time value: motion data starts on the next line"),
                    ));
                }
                continue;
            }
            if words.next().is_none() {
                continue; // blank line
            }
            if frames_read == frame_count {
                return Err(err(
                    line,
                    format!(
                        "more motion lines than the {frame_count} frame(s) declared by 'Frames:' on line {frames_line} (this is motion line {})",
                        frame_count + 1
                    ),
                ));
            }
            let frame = frames_read + 1;
            let got = 1 + words.count();
            if got != channels_per_frame {
                let hint = if got < channels_per_frame { " (truncated line?)" } else { "" };
                return Err(err(
                    line,
                    format!(
                        "frame {frame} of {frame_count} has {got} values, but the hierarchy declares {channels_per_frame} channels{hint}"
                    ),
                ));
            }
            values.clear();
            for (k, w) in split_words(line_text).enumerate() {
                values.push(number(w, line, || format!("frame {frame}, value {}", k + 1))?);
            }
            on_frame(frames_read, line, &values)?;
            frames_read += 1;
        }
        if frames_read < frame_count {
            return Err(err(
                frames_line,
                format!(
                    "'Frames: {frame_count}' declares {frame_count} frame(s), but the file has only {frames_read} motion line(s)"
                ),
            ));
        }
        Ok(())
    }
}

fn split_words(line: &str) -> impl Iterator<Item = &str> {
    line.split([' ', '\t', '\r', '\n', '\x0b', '\x0c']).filter(|w| !w.is_empty())
}

fn found_line(lx: &mut Lexer<'_>) -> usize {
    lx.peek().map_or(lx.last_line(), |t| t.line)
}

fn describe(node: &RawNode) -> String {
    if node.end_site { format!("the End Site on line {}", node.line) } else { format!("'{}'", node.name) }
}

/// Reads `ROOT name {`, `JOINT name {` or `End Site {` (the keyword is `kw`) and pushes the block.
/// A name is every token on the keyword's line before the `{`, joined by single spaces.
fn open_block<'a>(
    lx: &mut Lexer<'a>,
    nodes: &mut Vec<RawNode>,
    stack: &mut Vec<Open>,
    kw: Token<'a>,
    parent: Option<usize>,
) -> Result<(), Error> {
    let end_site = kw.is("End");
    let mut name = String::new();
    let header = if end_site {
        match lx.next_token() {
            Some(t) if t.is("Site") => "End Site".to_string(),
            Some(t) => {
                return Err(err(t.line, format!("expected 'Site' after 'End', found '{}'", t.text)));
            }
            None => return Err(err(lx.last_line(), "unexpected end of file after 'End'")),
        }
    } else {
        while let Some(t) = lx.peek().filter(|t| t.line == kw.line && t.text != "{") {
            if !name.is_empty() {
                name.push(' ');
            }
            name.push_str(t.text);
            lx.next_token();
        }
        if name.is_empty() {
            return Err(err(kw.line, format!("{} needs a name", kw.text)));
        }
        format!("{} {name}", kw.text)
    };
    let brace = match lx.next_token() {
        Some(t) if t.text == "{" => t,
        Some(t) => {
            return Err(err(t.line, format!("expected '{{' after '{header}' (line {}), found '{}'", kw.line, t.text)));
        }
        None => {
            return Err(err(
                lx.last_line(),
                format!("unexpected end of file: expected '{{' after '{header}' (line {})", kw.line),
            ));
        }
    };
    nodes.push(RawNode { name, parent, offset: DVec3::ZERO, channels: Vec::new(), end_site, line: kw.line });
    stack.push(Open { node: nodes.len() - 1, brace_line: brace.line, has_offset: false, channels: None });
    Ok(())
}

/// Reads a `Frames:` / `Frame Time:` label (any letter case; the colon may be glued to the
/// word or stand alone, the value may be glued to the colon) and returns the value token and
/// the label's line. The value must be on the label's line.
fn labelled_value<'a>(lx: &mut Lexer<'a>, words: &[&str], shown: &str) -> Result<(Token<'a>, usize), Error> {
    let eof = |lx: &Lexer<'_>| err(lx.last_line(), format!("unexpected end of file: expected '{shown}'"));
    let mut label_line = 0;
    for (i, word) in words.iter().enumerate() {
        let tok = lx.next_token().ok_or_else(|| eof(lx))?;
        if i == 0 {
            label_line = tok.line;
        }
        let wrong = || err(tok.line, format!("expected '{shown}', found '{}'", tok.text));
        let head_ok = tok.text.get(..word.len()).is_some_and(|h| h.eq_ignore_ascii_case(word));
        if !head_ok || (i + 1 < words.len() && tok.text.len() != word.len()) {
            return Err(wrong());
        }
        if i + 1 < words.len() {
            continue;
        }
        let mut tail = &tok.text[word.len()..];
        let mut tail_line = tok.line;
        if tail.is_empty() {
            let colon = lx.next_token().ok_or_else(|| eof(lx))?;
            if !colon.text.starts_with(':') {
                return Err(err(colon.line, format!("expected '{shown}', found '{} {}'", tok.text, colon.text)));
            }
            tail = &colon.text[1..];
            tail_line = colon.line;
        } else if let Some(t) = tail.strip_prefix(':') {
            tail = t;
        } else {
            return Err(wrong());
        }
        if !tail.is_empty() {
            return Ok((Token { text: tail, line: tail_line }, label_line));
        }
        let value = lx.peek().filter(|v| v.line == tail_line);
        let Some(value) = value else {
            return Err(err(tail_line, format!("'{shown}' has no value on its line")));
        };
        lx.next_token();
        return Ok((value, label_line));
    }
    // Only reached with an empty `words`, which the callers never pass.
    Err(err(label_line.max(1), format!("expected '{shown}'")))
}
