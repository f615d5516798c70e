//! A batch's body read as it arrives: the top-level object's members and the elements
//! of its `candidates` array found by their byte ranges, following only strings and
//! brackets (a candidate's own syntax is checked when its worker parses it: a candidate
//! that is not JSON fails alone, as any bad candidate does). A 10,000-candidate body is about 12 MB; parsing it whole into
//! values after its last byte took longer than the first candidate's solve by two
//! orders of magnitude. Scanned while it arrives, the body is ready a few microseconds
//! after its last byte, and each candidate is parsed by the worker that solves it.
//!
//! Inside a candidate's brackets the body is taken 64 bytes at a time: its quotes,
//! backslashes and brackets found as bit masks by vector compares, strings masked out by
//! a prefix XOR of the quotes, and only the brackets outside strings followed one by one
//! (a block with a backslash goes byte by byte). That reads 2.4 GB/s where the byte loop
//! read 0.66 (BENCHMARKS.md): the body waiting in the socket when a client's last write
//! returns is taken a few milliseconds later.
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
    nesting: Nesting,
    /// Inside a string of the value in progress.
    in_string: bool,
    /// Just after a backslash in a string (of a key or a value).
    escaped: bool,
    /// Where the 64-byte blocks may take over again from the byte loop, after a block
    /// with a backslash.
    bytewise_until: usize,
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
            nesting: Nesting::default(),
            in_string: false,
            escaped: false,
            bytewise_until: 0,
            value: None,
            key: 0..0,
            members: Vec::new(),
            candidates_at: None,
            candidates: Vec::new(),
        }
    }
}

/// The bytes [`BatchScanner::skip_block`] takes at once.
const BLOCK: usize = 64;

/// What a block did.
enum Block {
    /// The value goes on past it.
    Inside,
    /// The value's outermost bracket closed this many bytes into the block.
    Closed(usize),
    /// It holds a backslash: the byte loop takes it.
    Escapes,
    /// A bracket closed another kind, or the nesting went past [`MAX_DEPTH`].
    Mismatched,
}

/// A block's bytes of interest, bit i for byte i.
#[derive(Default)]
struct Masks {
    quote: u64,
    backslash: u64,
    open: u64,
    close: u64,
    /// `{` and `}` (the others of `open` and `close` are `[` and `]`).
    curly: u64,
}

impl Masks {
    /// SSE2, which every x86_64 has: 16 bytes compared at once, their results moved
    /// into a mask.
    #[cfg(target_arch = "x86_64")]
    fn of(block: &[u8; BLOCK]) -> Masks {
        use std::arch::x86_64::{
            __m128i, _mm_cmpeq_epi8, _mm_loadu_si128, _mm_movemask_epi8, _mm_or_si128,
            _mm_set1_epi8,
        };
        let mut masks = Masks::default();
        for (lane, bytes) in block.chunks_exact(16).enumerate() {
            let shift = 16 * lane;
            // SAFETY: SSE2 is part of every x86_64 target; the unaligned load reads the
            // 16 bytes of `bytes`.
            unsafe {
                let v = _mm_loadu_si128(bytes.as_ptr().cast::<__m128i>());
                let equal = |byte: u8| _mm_cmpeq_epi8(v, _mm_set1_epi8(byte as i8));
                let bits =
                    |compared: __m128i| u64::from(_mm_movemask_epi8(compared) as u16) << shift;
                let curly_open = equal(b'{');
                let curly_close = equal(b'}');
                masks.quote |= bits(equal(b'"'));
                masks.backslash |= bits(equal(b'\\'));
                masks.open |= bits(_mm_or_si128(equal(b'['), curly_open));
                masks.close |= bits(_mm_or_si128(equal(b']'), curly_close));
                masks.curly |= bits(_mm_or_si128(curly_open, curly_close));
            }
        }
        masks
    }

    /// Elsewhere, byte by byte.
    #[cfg(not(target_arch = "x86_64"))]
    fn of(block: &[u8; BLOCK]) -> Masks {
        let mut masks = Masks::default();
        for (at, &byte) in block.iter().enumerate() {
            let bit = 1u64 << at;
            let set = |mask: &mut u64, is: bool| *mask |= if is { bit } else { 0 };
            set(&mut masks.quote, byte == b'"');
            set(&mut masks.backslash, byte == b'\\');
            set(&mut masks.open, byte == b'[' || byte == b'{');
            set(&mut masks.close, byte == b']' || byte == b'}');
            set(&mut masks.curly, byte == b'{' || byte == b'}');
        }
        masks
    }
}

/// Bit i of the result: the XOR of bits 0..=i of `bits` (inside a string after an odd
/// number of quotes).
fn prefix_xor(mut bits: u64) -> u64 {
    bits ^= bits << 1;
    bits ^= bits << 2;
    bits ^= bits << 4;
    bits ^= bits << 8;
    bits ^= bits << 16;
    bits ^= bits << 32;
    bits
}

/// The open brackets of a value, innermost last: one bit each (set for `{`), at most
/// [`MAX_DEPTH`].
#[derive(Debug, Default, Clone, Copy)]
struct Nesting {
    kinds: u128,
    depth: usize,
}

impl Nesting {
    fn is_empty(&self) -> bool {
        self.depth == 0
    }

    /// False past [`MAX_DEPTH`].
    fn push(&mut self, curly: bool) -> bool {
        if self.depth >= MAX_DEPTH {
            return false;
        }
        self.kinds = self.kinds << 1 | u128::from(curly);
        self.depth += 1;
        true
    }

    /// False when nothing is open or the innermost bracket is of the other kind.
    fn pop(&mut self, curly: bool) -> bool {
        if self.depth == 0 || (self.kinds & 1 == 1) != curly {
            return false;
        }
        self.kinds >>= 1;
        self.depth -= 1;
        true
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
const STRUCTURAL: [bool; 256] = byte_table(b"\"[]{}, \t\n\r");

/// Inside brackets only quotes and brackets matter.
const NESTED_STRUCTURAL: [bool; 256] = byte_table(b"\"[]{}");

/// A lookup table, true at `bytes`.
const fn byte_table(bytes: &[u8]) -> [bool; 256] {
    let mut table = [false; 256];
    let mut index = 0;
    while index < bytes.len() {
        table[bytes[index] as usize] = true;
        index += 1;
    }
    table
}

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
            // Inside brackets, 64 bytes at a time while they hold no backslash.
            if !self.nesting.is_empty()
                && at >= self.bytewise_until
                && let Some(block) = body
                    .get(at..at + BLOCK)
                    .and_then(|block| block.try_into().ok())
            {
                match self.skip_block(block) {
                    Block::Inside => {
                        at += BLOCK;
                        continue;
                    }
                    Block::Closed(offset) => {
                        at += offset;
                        continue;
                    }
                    // The byte loop takes this block, without trying it again at
                    // each byte.
                    Block::Escapes => self.bytewise_until = at + BLOCK,
                    Block::Mismatched => return false,
                }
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
            let taken = match byte {
                b'"' => {
                    self.in_string = true;
                    true
                }
                b'[' | b'{' => self.nesting.push(byte == b'{'),
                b']' | b'}' if !self.nesting.is_empty() => self.nesting.pop(byte == b'}'),
                // A separator (or its container's bracket) at the value's own level.
                _ if self.nesting.is_empty() => {
                    self.position = at;
                    return self.end_value();
                }
                _ => true,
            };
            // Past the deepest nesting allowed, or closing another kind of bracket.
            if !taken {
                return false;
            }
            at += 1;
        }
        self.position = at;
        true
    }

    /// 64 bytes of a value inside its brackets, outside a string or inside one (not
    /// just after a backslash): its quotes and brackets found as bit masks, strings
    /// masked out by a prefix XOR of the quotes, only the brackets outside strings
    /// followed one by one. A block with a backslash is left to the byte loop.
    fn skip_block(&mut self, block: &[u8; BLOCK]) -> Block {
        let masks = Masks::of(block);
        if masks.backslash != 0 {
            return Block::Escapes;
        }
        // Bit i set: byte i is inside a string (its opening quote included).
        let carry = if self.in_string { u64::MAX } else { 0 };
        let in_string = prefix_xor(masks.quote) ^ carry;
        let mut brackets = (masks.open | masks.close) & !in_string;
        while brackets != 0 {
            let at = brackets.trailing_zeros();
            brackets &= brackets - 1;
            let curly = masks.curly >> at & 1 == 1;
            if masks.open >> at & 1 == 1 {
                if !self.nesting.push(curly) {
                    return Block::Mismatched;
                }
            } else {
                if !self.nesting.pop(curly) {
                    return Block::Mismatched;
                }
                if self.nesting.is_empty() {
                    // Its last bracket: what follows is the byte loop's (a separator
                    // ends the value there).
                    self.in_string = false;
                    return Block::Closed(at as usize + 1);
                }
            }
        }
        self.in_string = in_string >> 63 == 1;
        Block::Inside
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

    /// Long elements (past the 64-byte blocks), with brackets and escapes in their
    /// strings and nesting across block edges, are found as serde finds them, fed whole
    /// or in pieces of any size.
    #[test]
    fn long_elements_are_found_across_blocks() {
        use proptest::prelude::*;
        use proptest::test_runner::{Config, TestRunner};
        let leaf = prop_oneof![
            // Eighths: exact in binary, so they read back as written.
            (-8000i64..8000).prop_map(|x| serde_json::json!(x as f64 / 8.0)),
            "[\\[\\]{}\"\\\\a-z ]{0,40}".prop_map(serde_json::Value::String),
            Just(serde_json::Value::Null),
        ];
        let value = leaf.prop_recursive(6, 96, 8, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 0..8).prop_map(serde_json::Value::Array),
                prop::collection::btree_map("[a-z\\]\\[\"]{1,12}", inner, 0..6)
                    .prop_map(|map| serde_json::Value::Object(map.into_iter().collect())),
            ]
        });
        let body = (
            prop::collection::vec(value, 0..12),
            any::<bool>(),
            1usize..200,
        );
        let mut runner = TestRunner::new(Config::with_cases(256));
        runner
            .run(&body, |(elements, pretty, piece)| {
                let whole = serde_json::json!({"rank_by": "norm", "candidates": elements});
                let text = if pretty {
                    serde_json::to_vec_pretty(&whole)
                } else {
                    serde_json::to_vec(&whole)
                }
                .expect("JSON");
                let scanned = scan_in_pieces(&text, text.len()).expect("plain");
                prop_assert_eq!(&scan_in_pieces(&text, piece), &Some(scanned.clone()));
                let found: Vec<serde_json::Value> = scanned
                    .candidates
                    .iter()
                    .map(|range| serde_json::from_slice(&text[range.clone()]).expect("element"))
                    .collect();
                prop_assert_eq!(&found, &elements);
                Ok(())
            })
            .expect("every body scans as serde parses it");
    }

    /// A mismatched or too deep bracket inside a long element is refused in the blocks
    /// as in the byte loop.
    #[test]
    fn mismatches_in_long_elements_are_refused() {
        let padding = format!("[{}]", vec!["1.0"; 40].join(","));
        for element in [
            format!("{{\"a\": [{padding}}}]}}"),
            format!("[{padding}, {{\"b\": {padding}]]"),
            format!("{}{padding}{}", "[".repeat(130), "]".repeat(130)),
        ] {
            let body = format!("{{\"candidates\": [{element}]}}");
            assert_eq!(scan(&body), None, "{body}");
        }
    }
}
