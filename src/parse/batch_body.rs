//! A batch's body read as it arrives: the top-level object's members and the elements
//! of its `candidates` array found by their byte ranges, each element checked to be JSON
//! when it is complete. A 10,000-candidate body is about 12 MB; parsing it whole into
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
    in_string: bool,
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

impl BatchScanner {
    /// Scans the bytes of `body` not seen yet (`body` is the whole body so far).
    pub fn feed(&mut self, body: &[u8]) -> Scan {
        while self.state == Scan::Plain && self.position < body.len() {
            let byte = body[self.position];
            if !self.step(body, byte) {
                self.state = Scan::Unusual;
            }
            self.position += 1;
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

    /// One byte; `false` when it does not fit the plain shape.
    fn step(&mut self, body: &[u8], byte: u8) -> bool {
        if self.value.is_some() {
            return self.in_value(body, byte);
        }
        if self.expect == Expect::Key {
            return self.in_key(body, byte);
        }
        if byte.is_ascii_whitespace() {
            return true;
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
                    return false;
                }
                self.candidates_at = Some(self.members.len());
                self.expect = Expect::ElementOrEnd;
            }
            (Expect::Value, _) => {
                if self.key_is_candidates(body) {
                    // Not an array: the ordinary parse words the error.
                    return false;
                }
                self.value = Some((Inside::Member, self.position));
                return self.in_value(body, byte);
            }
            (Expect::ElementOrEnd, b']') | (Expect::ElementEnd, b']') => {
                self.expect = Expect::MemberEnd;
            }
            (Expect::ElementEnd, b',') => self.expect = Expect::Element,
            (Expect::ElementOrEnd | Expect::Element, _) => {
                self.value = Some((Inside::Element, self.position));
                return self.in_value(body, byte);
            }
            _ => return false,
        }
        true
    }

    fn start_key(&mut self) {
        self.expect = Expect::Key;
        self.key = self.position..self.position;
        self.in_string = true;
    }

    /// A key's string: from its opening quote to its closing one.
    fn in_key(&mut self, body: &[u8], byte: u8) -> bool {
        if self.key.start == usize::MAX {
            // After a comma: whitespace, then the key's quote.
            if byte.is_ascii_whitespace() {
                return true;
            }
            if byte != b'"' {
                return false;
            }
            self.start_key();
            return true;
        }
        if self.escaped {
            self.escaped = false;
        } else if byte == b'\\' {
            self.escaped = true;
        } else if byte == b'"' {
            self.in_string = false;
            self.key.end = self.position + 1;
            // The key must be a JSON string (control characters, bad escapes).
            if serde_json::from_slice::<String>(&body[self.key.clone()]).is_err() {
                return false;
            }
            self.expect = Expect::Colon;
        }
        true
    }

    fn key_is_candidates(&self, body: &[u8]) -> bool {
        serde_json::from_slice::<String>(&body[self.key.clone()])
            .is_ok_and(|key| key == "candidates")
    }

    /// A value in progress: strings, brackets, and where it ends at its own level.
    fn in_value(&mut self, body: &[u8], byte: u8) -> bool {
        if self.in_string {
            if self.escaped {
                self.escaped = false;
            } else if byte == b'\\' {
                self.escaped = true;
            } else if byte == b'"' {
                self.in_string = false;
            }
            return true;
        }
        match byte {
            b'"' => self.in_string = true,
            b'[' | b'{' => {
                if self.nesting.len() >= MAX_DEPTH {
                    return false;
                }
                self.nesting.push(byte);
            }
            b']' | b'}' if !self.nesting.is_empty() => {
                let open = self.nesting.pop();
                let matching = if byte == b']' { b'[' } else { b'{' };
                if open != Some(matching) {
                    return false;
                }
            }
            b',' | b']' | b'}' | b' ' | b'\t' | b'\n' | b'\r' if self.nesting.is_empty() => {
                // The value ended just before this byte, at its own level: this byte is
                // the container's, scanned again as such.
                return self.end_value(body) && self.step(body, byte);
            }
            _ => {}
        }
        true
    }

    fn end_value(&mut self, body: &[u8]) -> bool {
        let Some((inside, start)) = self.value.take() else {
            return false;
        };
        let range = start..self.position;
        // Each value must be JSON on its own (the element's parse later relies on it;
        // the envelope's values are parsed again whole).
        if serde_json::from_slice::<serde::de::IgnoredAny>(&body[range.clone()]).is_err() {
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
            r#"{"candidates": [{"a": }]}"#,
            r#"{"candidates": [{"a": 1]]}"#,
            r#"{"candidates": [tru]}"#,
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
