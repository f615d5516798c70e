//! A batch's body read as it arrives: the top-level object's members and the elements
//! of its `candidates` array found by their byte ranges, following only strings and
//! brackets (a candidate's own syntax is checked when its worker parses it: a candidate
//! that is not JSON fails alone, as any bad candidate does). A 10,000-candidate body is about 12 MB; parsing it whole into
//! values after its last byte took longer than the first candidate's solve by two
//! orders of magnitude. Scanned while it arrives, the body is ready a few microseconds
//! after its last byte, and each candidate is parsed by the worker that solves it.
//!
//! The scanner is an accelerator, not a second parser: it accepts only the plain shape
//! `{"key": value, ..., "candidates": [element, ...], ...}` and says [`Scan::Unusual`]
//! for anything else (a syntax error, a key it cannot read, nesting beyond serde's
//! limit), after which the caller parses the whole body the ordinary way, with its
//! error messages.

use std::ops::Range;

/// Deeper nesting than serde_json's recursion limit is left to it to refuse.
const MAX_DEPTH: usize = 128;

/// What the scanner concluded so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scan {
    /// Every byte so far fits the plain shape.
    Plain,
    /// Not the plain shape: parse the whole body instead.
    Unusual,
}

/// The scanned body: the envelope without the candidates' elements (a small JSON
/// object with `"candidates": []` where the array was), and each element's range in the
/// body, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct ScannedBatch {
    pub envelope: Vec<u8>,
    pub candidates: Vec<Range<usize>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Expect {
    /// Whitespace, then `{`.
    Object,
    /// A key (`"`) or, right after `{`, the end `}`.
    KeyOrEnd,
    Key,
    Colon,
    /// A member's value (the candidates' `[` or any other value).
    Value,
    /// `,` or `}` after a member's value.
    MemberEnd,
    /// Inside the candidates' array: an element or, right after `[`, the end `]`.
    ElementOrEnd,
    Element,
    /// `,` or `]` after an element.
    ElementEnd,
    /// Only whitespace after the object.
    Done,
}

/// Where a value in progress started, and whose it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Inside {
    Member,
    Element,
}

/// The incremental scanner: fed the body as it grows, it resumes where it stopped.
#[derive(Debug)]
pub struct BatchScanner {
    position: usize,
    expect: Expect,
    state: Scan,
    /// Open brackets of the value in progress (below the object or the array).
    nesting: Vec<u8>,
    /// Inside a string of the value in progress.
    in_string: bool,
    /// Just after a backslash in a string (of a key or a value).
    escaped: bool,
    /// The value in progress: whose, and where it started.
    value: Option<(Inside, usize)>,
    key: Range<usize>,
    /// The members other than `candidates`, as `"key": value` ranges.
    members: Vec<(Range<usize>, Range<usize>)>,
    /// Where `candidates` stood among the members (its placeholder goes there).
    candidates_at: Option<usize>,
    candidates: Vec<Range<usize>>,
}

impl Default for BatchScanner {
    fn default() -> Self {
        BatchScanner {
            position: 0,
            expect: Expect::Object,
            state: Scan::Plain,
            nesting: Vec::new(),
            in_string: false,
            escaped: false,
            value: None,
            key: 0..0,
            members: Vec::new(),
            candidates_at: None,
            candidates: Vec::new(),
        }
    }
}

/// What one byte outside a value did.
enum Step {
    /// It was taken.
    Taken,
    /// It starts a value: scanned again as the value's first byte.
    StartsValue,
    /// It does not fit the plain shape.
    Unusual,
}

/// The bytes that matter inside a value outside its strings: quotes, brackets, and the
/// separators that end a value at its own level.
const STRUCTURAL: [bool; 256] = {
    let mut table = [false; 256];
    let bytes = *b"\"[]{}, \t\n\r";
    let mut index = 0;
    while index < bytes.len() {
        table[bytes[index] as usize] = true;
        index += 1;
    }
    table
};

/// Inside brackets only quotes and brackets matter.
const NESTED_STRUCTURAL: [bool; 256] = {
    let mut table = [false; 256];
    let bytes = *b"\"[]{}";
    let mut index = 0;
    while index < bytes.len() {
        table[bytes[index] as usize] = true;
        index += 1;
    }
    table
};

impl BatchScanner {
    /// Scans the bytes of `body` not seen yet (`body` is the whole body so far).
    pub fn feed(&mut self, body: &[u8]) -> Scan {
        while self.state == Scan::Plain && self.position < body.len() {
            if self.value.is_some() {
                if !self.skip_value(body) {
                    self.state = Scan::Unusual;
                }
                continue;
            }
            match self.step(body, body[self.position]) {
                Step::Taken => self.position += 1,
                Step::StartsValue => {}
                Step::Unusual => self.state = Scan::Unusual,
            }
        }
        self.state
    }

    /// Candidates complete so far.
    pub fn candidates_found(&self) -> usize {
        self.candidates.len()
    }

    /// The scan of the whole `body`, or `None` when it is not the plain shape (or ends
    /// before its object does).
    pub fn finish(mut self, body: &[u8]) -> Option<ScannedBatch> {
        if self.feed(body) == Scan::Unusual || self.expect != Expect::Done {
            return None;
        }
        let mut envelope = Vec::with_capacity(256);
        envelope.push(b'{');
        let mut first = true;
        let mut separator = |envelope: &mut Vec<u8>| {
            if !std::mem::take(&mut first) {
                envelope.push(b',');
            }
        };
        for (index, (key, value)) in self.members.iter().enumerate() {
            if self.candidates_at == Some(index) {
                separator(&mut envelope);
                envelope.extend_from_slice(b"\"candidates\":[]");
            }
            separator(&mut envelope);
            envelope.extend_from_slice(&body[key.clone()]);
            envelope.push(b':');
            envelope.extend_from_slice(&body[value.clone()]);
        }
        if self.candidates_at == Some(self.members.len()) {
            separator(&mut envelope);
            envelope.extend_from_slice(b"\"candidates\":[]");
        }
        envelope.push(b'}');
        Some(ScannedBatch {
            envelope,
            candidates: self.candidates,
        })
    }

    /// One byte of the object's or the array's own structure.
    fn step(&mut self, body: &[u8], byte: u8) -> Step {
        if self.expect == Expect::Key {
            return self.in_key(body, byte);
        }
        if byte.is_ascii_whitespace() {
            return Step::Taken;
        }
        match (self.expect, byte) {
            (Expect::Object, b'{') => self.expect = Expect::KeyOrEnd,
            (Expect::KeyOrEnd, b'}') | (Expect::MemberEnd, b'}') => self.expect = Expect::Done,
            (Expect::KeyOrEnd, b'"') => self.start_key(),
            (Expect::MemberEnd, b',') => {
                // The next key must follow: `{"a": 1,}` is not JSON.
                self.expect = Expect::Key;
                self.key = usize::MAX..usize::MAX;
            }
            (Expect::Colon, b':') => self.expect = Expect::Value,
            (Expect::Value, b'[') if self.key_is_candidates(body) => {
                if self.candidates_at.is_some() {
                    // Given twice: serde says so.
                    return Step::Unusual;
                }
                self.candidates_at = Some(self.members.len());
                self.expect = Expect::ElementOrEnd;
            }
            (Expect::Value, _) => {
                if self.key_is_candidates(body) {
                    // Not an array: the ordinary parse words the error.
                    return Step::Unusual;
                }
                self.value = Some((Inside::Member, self.position));
                return Step::StartsValue;
            }
            (Expect::ElementOrEnd, b']') | (Expect::ElementEnd, b']') => {
                self.expect = Expect::MemberEnd;
            }
            (Expect::ElementEnd, b',') => self.expect = Expect::Element,
            (Expect::ElementOrEnd | Expect::Element, _) => {
                self.value = Some((Inside::Element, self.position));
                return Step::StartsValue;
            }
            _ => return Step::Unusual,
        }
        Step::Taken
    }

    fn start_key(&mut self) {
        self.expect = Expect::Key;
        self.key = self.position..self.position;
    }

    /// A key's string: from its opening quote to its closing one.
    fn in_key(&mut self, body: &[u8], byte: u8) -> Step {
        if self.key.start == usize::MAX {
            // After a comma: whitespace, then the key's quote.
            if byte.is_ascii_whitespace() {
                return Step::Taken;
            }
            if byte != b'"' {
                return Step::Unusual;
            }
            self.start_key();
            return Step::Taken;
        }
        if self.escaped {
            self.escaped = false;
        } else if byte == b'\\' {
            self.escaped = true;
        } else if byte == b'"' && self.position > self.key.start {
            self.key.end = self.position + 1;
            // The key must be a JSON string (control characters, bad escapes).
            if serde_json::from_slice::<String>(&body[self.key.clone()]).is_err() {
                return Step::Unusual;
            }
            self.expect = Expect::Colon;
        }
        Step::Taken
    }

    fn key_is_candidates(&self, body: &[u8]) -> bool {
        serde_json::from_slice::<String>(&body[self.key.clone()])
            .is_ok_and(|key| key == "candidates")
    }

    /// A value in progress, from `position` to where it ends at its own level (left at
    /// that byte, which is its container's) or to the end of what came so far. Only
    /// its strings and brackets are followed: its own syntax is checked by whoever
    /// parses it (a candidate's worker, the envelope's parse).
    fn skip_value(&mut self, body: &[u8]) -> bool {
        let mut at = self.position;
        while at < body.len() {
            if self.in_string {
                if self.escaped {
                    self.escaped = false;
                    at += 1;
                    continue;
                }
                match memchr::memchr2(b'"', b'\\', &body[at..]) {
                    None => at = body.len(),
                    Some(offset) => {
                        at += offset;
                        if body[at] == b'\\' {
                            self.escaped = true;
                        } else {
                            self.in_string = false;
                        }
                        at += 1;
                    }
                }
                continue;
            }
            // Most of a candidate is numbers and separators: skip to the next byte
            // that matters in one tight loop (inside brackets, separators do not).
            let table = if self.nesting.is_empty() {
                &STRUCTURAL
            } else {
                &NESTED_STRUCTURAL
            };
            match body[at..].iter().position(|&byte| table[usize::from(byte)]) {
                None => {
                    at = body.len();
                    continue;
                }
                Some(offset) => at += offset,
            }
            let byte = body[at];
            {
                match byte {
                    b'"' => self.in_string = true,
                    b'[' | b'{' => {
                        if self.nesting.len() >= MAX_DEPTH {
                            return false;
                        }
                        self.nesting.push(byte);
                    }
                    b']' | b'}' if !self.nesting.is_empty() => {
                        let matching = if byte == b']' { b'[' } else { b'{' };
                        if self.nesting.pop() != Some(matching) {
                            return false;
                        }
                    }
                    _ if self.nesting.is_empty() => {
                        self.position = at;
                        return self.end_value();
                    }
                    _ => {}
                }
            }
            at += 1;
        }
        self.position = at;
        true
    }

    /// The value in progress ended just before `position`.
    fn end_value(&mut self) -> bool {
        let Some((inside, start)) = self.value.take() else {
            return false;
        };
        let range = start..self.position;
        // `[1,]`: a separator where a value should be.
        if range.is_empty() {
            return false;
        }
        match inside {
            Inside::Member => {
                self.members.push((self.key.clone(), range));
                self.expect = Expect::MemberEnd;
            }
            Inside::Element => {
                self.candidates.push(range);
                self.expect = Expect::ElementEnd;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The body fed in pieces of every size gives the same scan as fed whole.
    fn scan_in_pieces(body: &[u8], piece: usize) -> Option<ScannedBatch> {
        let mut scanner = BatchScanner::default();
        let mut end = 0;
        while end < body.len() {
            end = (end + piece).min(body.len());
            scanner.feed(&body[..end]);
        }
        scanner.finish(body)
    }

    fn scan(body: &str) -> Option<ScannedBatch> {
        let whole = scan_in_pieces(body.as_bytes(), body.len().max(1));
        for piece in [1, 2, 3, 7] {
            assert_eq!(
                scan_in_pieces(body.as_bytes(), piece),
                whole,
                "{body} by {piece}"
            );
        }
        whole
    }

    fn texts<'a>(body: &'a str, scanned: &ScannedBatch) -> Vec<&'a str> {
        scanned
            .candidates
            .iter()
            .map(|range| &body[range.clone()])
            .collect()
    }

    #[test]
    fn elements_and_members_are_found_in_any_order() {
        let body = r#" { "solver" : {"method": "exact", "x": [1, {"]": "}"}]},
            "candidates": [ {"contacts": [1, 2]} ,"s\"]", 3.5e2,[[]], null ] ,
            "rank_by": "norm" } "#;
        let scanned = scan(body).expect("plain");
        assert_eq!(
            texts(body, &scanned),
            [
                r#"{"contacts": [1, 2]}"#,
                r#""s\"]""#,
                "3.5e2",
                "[[]]",
                "null"
            ]
        );
        let envelope: serde_json::Value =
            serde_json::from_slice(&scanned.envelope).expect("the envelope is JSON");
        let want: serde_json::Value = serde_json::json!({
            "solver": {"method": "exact", "x": [1, {"]": "}"}]},
            "candidates": [],
            "rank_by": "norm",
        });
        assert_eq!(envelope, want);
        // Its members keep their order (a duplicate key stays a duplicate for serde).
        let text = String::from_utf8(scanned.envelope).expect("UTF-8");
        assert!(text.find("solver") < text.find("candidates"));
        assert!(text.find("candidates") < text.find("rank_by"));
    }

    #[test]
    fn an_empty_array_a_missing_one_and_escaped_keys() {
        let scanned = scan(r#"{"candidates": []}"#).expect("plain");
        assert!(scanned.candidates.is_empty());
        assert_eq!(scanned.envelope, br#"{"candidates":[]}"#);
        let scanned = scan(r#"{"forces": true}"#).expect("plain");
        assert_eq!(scanned.envelope, br#"{"forces":true}"#);
        assert_eq!(scan("{}").expect("plain").envelope, b"{}");
        // An escaped key is read as serde reads it.
        let scanned = scan(r#"{"candid\u0061tes": [1]}"#).expect("plain");
        assert_eq!(scanned.candidates.len(), 1);
    }

    #[test]
    fn anything_but_the_plain_shape_is_left_to_the_ordinary_parse() {
        for body in [
            "",
            "[]",
            r#"{"candidates": [1,]}"#,
            r#"{"candidates": [1 2]}"#,
            r#"{"candidates": [1], }"#,
            r#"{"candidates": [{"a": 1]]}"#,
            r#"{"candidates": {"a": 1}}"#,
            r#"{"candidates": [1], "candidates": [2]}"#,
            r#"{"candidates": [1]} x"#,
            r#"{"candidates": [1]"#,
            r#"{"a" 1}"#,
            r#"{"a": 1 "b": 2}"#,
            r#"{"a": [1}"#,
            "{\"a\u{1}\": 1}",
            r#"{,}"#,
        ] {
            assert_eq!(scan(body), None, "{body}");
        }
        let deep = format!(
            r#"{{"candidates": [{}{}]}}"#,
            "[".repeat(200),
            "]".repeat(200)
        );
        assert_eq!(scan(&deep), None);
    }

    #[test]
    fn an_elements_own_syntax_is_left_to_its_parse() {
        let body = r#"{"candidates": [{"a": }, tru, {"b": [1,,2]}]}"#;
        let scanned = scan(body).expect("plain");
        assert_eq!(
            texts(body, &scanned),
            [r#"{"a": }"#, "tru", r#"{"b": [1,,2]}"#]
        );
    }

    #[test]
    fn what_it_accepts_serde_reads_the_same() {
        let body =
            r#"{"loads": [{"force": [0, 0, -1]}], "candidates": [{"a": [1, "b"]}, {"c": {}}]}"#;
        let scanned = scan(body).expect("plain");
        let whole: serde_json::Value = serde_json::from_str(body).expect("JSON");
        let elements: Vec<serde_json::Value> = texts(body, &scanned)
            .iter()
            .map(|text| serde_json::from_str(text).expect("an element"))
            .collect();
        assert_eq!(whole["candidates"].as_array().expect("an array"), &elements);
        let envelope: serde_json::Value = serde_json::from_slice(&scanned.envelope).expect("JSON");
        assert_eq!(envelope["loads"], whole["loads"]);
    }
}
