//! The BVH tokenizer: one forward pass over the text, no backtracking, no recursion.
//!
//! Tokens are runs of non-whitespace; `{` and `}` are tokens of their own even when glued to
//! other text (`Hips{`). Whitespace is space, tab, CR, LF, vertical tab and form feed, so
//! CRLF files and tab-separated files need nothing special. Every token carries its 1-based
//! line number. The MOTION data is read line by line instead (see [`Lexer::rest`]), because
//! there a line *is* a frame.

/// One token and the line it starts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Token<'a> {
    pub text: &'a str,
    pub line: usize,
}

impl Token<'_> {
    /// Case-insensitive comparison with a keyword.
    pub(super) fn is(&self, keyword: &str) -> bool {
        self.text.eq_ignore_ascii_case(keyword)
    }
}

pub(super) struct Lexer<'a> {
    text: &'a str,
    pos: usize,
    line: usize,
    /// Line of the last token scanned.
    last_line: usize,
    peeked: Option<Option<Token<'a>>>,
}

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b'\n' | 0x0b | 0x0c)
}

impl<'a> Lexer<'a> {
    pub(super) fn new(text: &'a str) -> Self {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        Lexer { text, pos: 0, line: 1, last_line: 1, peeked: None }
    }

    /// The line of the last token scanned (1 before any): where to report an unexpected end
    /// of file, rather than on the trailing blank lines.
    pub(super) fn last_line(&self) -> usize {
        self.last_line
    }

    pub(super) fn peek(&mut self) -> Option<Token<'a>> {
        if self.peeked.is_none() {
            self.peeked = Some(self.scan());
        }
        self.peeked.unwrap()
    }

    pub(super) fn next_token(&mut self) -> Option<Token<'a>> {
        match self.peeked.take() {
            Some(t) => t,
            None => self.scan(),
        }
    }

    fn scan(&mut self) -> Option<Token<'a>> {
        let bytes = self.text.as_bytes();
        while self.pos < bytes.len() && is_space(bytes[self.pos]) {
            if bytes[self.pos] == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
        if self.pos >= bytes.len() {
            return None;
        }
        let start = self.pos;
        if matches!(bytes[start], b'{' | b'}') {
            self.pos += 1;
        } else {
            while self.pos < bytes.len() && !is_space(bytes[self.pos]) && !matches!(bytes[self.pos], b'{' | b'}') {
                self.pos += 1;
            }
        }
        // Token boundaries are ASCII bytes, so the slice is on char boundaries.
        self.last_line = self.line;
        Some(Token { text: &self.text[start..self.pos], line: self.line })
    }

    /// The text after the last token returned (no token may be peeked), and the line that
    /// text starts on. Its first line is the remainder of the last token's line.
    pub(super) fn rest(&self) -> (&'a str, usize) {
        debug_assert!(self.peeked.is_none(), "rest() after peek()");
        (&self.text[self.pos..], self.line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_braces_and_counts_lines() {
        let mut lx = Lexer::new("\u{feff}ROOT Hips{\r\n\tOFFSET 1 2 3}\n\n}");
        let mut got = Vec::new();
        while let Some(t) = lx.next_token() {
            got.push((t.text, t.line));
        }
        assert_eq!(
            got,
            vec![("ROOT", 1), ("Hips", 1), ("{", 1), ("OFFSET", 2), ("1", 2), ("2", 2), ("3", 2), ("}", 2), ("}", 4)]
        );
    }

    #[test]
    fn rest_starts_after_the_last_token() {
        let mut lx = Lexer::new("Frame Time: 0.5  \n1 2\n");
        for _ in 0..3 {
            lx.next_token();
        }
        assert_eq!(lx.rest(), ("  \n1 2\n", 1));
    }
}
