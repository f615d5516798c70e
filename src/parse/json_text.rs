//! JSON's text as serde_json reads it into values, where its quick grammar check does
//! not: whitespace is space, tab, line feed and carriage return only (not form feed,
//! vertical tab or a byte-order mark), and a string's `\u` escapes of UTF-16
//! surrogates come in pairs, a high one (`\ud800`..`\udbff`) then a low one
//! (`\udc00`..`\udfff`). serde_json skips a string it ignores without pairing its
//! escapes (`IgnoredAny` takes `"\ud800"`), then refuses the same string when a field
//! reads it: a body with a lone surrogate would pass as JSON and fail as a field, at
//! a key it could not name.

/// JSON's whitespace (RFC 8259, section 2).
pub(crate) fn is_json_whitespace(byte: u8) -> bool {
    matches!(byte, b' ' | b'\t' | b'\n' | b'\r')
}

/// Where `text`, JSON by its grammar (every backslash inside a string, each escape
/// complete), has the first `\u` escape of a surrogate without its other half, as the
/// byte offset of its backslash; `None` when every surrogate escape is paired.
pub(crate) fn lone_surrogate(text: &[u8]) -> Option<usize> {
    let mut from = 0;
    while let Some(offset) = memchr::memchr(b'\\', &text[from..]) {
        let at = from + offset;
        match text.get(at + 1) {
            Some(b'u') => {
                let unit = hex_unit(text, at)?;
                if (0xDC00..=0xDFFF).contains(&unit) {
                    return Some(at);
                }
                if (0xD800..=0xDBFF).contains(&unit) {
                    let low = (text.get(at + 6) == Some(&b'\\'))
                        .then(|| hex_unit(text, at + 6))
                        .flatten();
                    if !low.is_some_and(|low| (0xDC00..=0xDFFF).contains(&low)) {
                        return Some(at);
                    }
                    from = at + 12;
                } else {
                    from = at + 6;
                }
            }
            // Any other escape is two bytes (`\\` among them: its second backslash
            // starts no escape).
            _ => from = at + 2,
        }
        from = from.min(text.len());
    }
    None
}

/// The code unit of the `\uXXXX` escape whose backslash is at `at`; `None` when it is
/// not one.
fn hex_unit(text: &[u8], at: usize) -> Option<u16> {
    let digits = text.get(at + 2..at + 6)?;
    if text.get(at + 1) != Some(&b'u') {
        return None;
    }
    u16::from_str_radix(std::str::from_utf8(digits).ok()?, 16).ok()
}

/// Line and column (both from 1, the column in bytes, as serde_json counts them) of
/// byte `at` of `text`.
pub(crate) fn line_and_column(text: &[u8], at: usize) -> (usize, usize) {
    let before = &text[..at.min(text.len())];
    let line = 1 + memchr::memchr_iter(b'\n', before).count();
    let line_start = memchr::memrchr(b'\n', before).map_or(0, |newline| newline + 1);
    (line, at - line_start + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// serde_json, reading the string into a `String`, refuses exactly the strings this
    /// finds a lone surrogate in.
    #[test]
    fn lone_surrogates_are_the_strings_serde_refuses() {
        for (text, lone) in [
            (r#""plain""#, None),
            (r#""\u0041\n\\u""#, None),
            (r#""\ud83d\ude00""#, None),
            (r#""\uD83D\uDE00 and \u00e9""#, None),
            (r#""\ud800""#, Some(1)),
            (r#""\udc00""#, Some(1)),
            (r#""a\udbff\u0041""#, Some(2)),
            (r#""\ud800\n""#, Some(1)),
            (r#""\ud800\ud800\udc00""#, Some(1)),
            (r#""\ude00\ud83d""#, Some(1)),
            (r#""\\ud800""#, None),
            (r#""\\\ud800""#, Some(3)),
            (r#""\ud83d\ude00\udc00""#, Some(13)),
        ] {
            assert_eq!(lone_surrogate(text.as_bytes()), lone, "{text}");
            assert_eq!(
                serde_json::from_str::<String>(text).is_ok(),
                lone.is_none(),
                "{text}"
            );
        }
    }

    #[test]
    fn lines_and_columns_count_from_one() {
        let text = b"{\n  \"a\": \"\\ud800\"}";
        let at = lone_surrogate(text).expect("a lone surrogate");
        assert_eq!(line_and_column(text, at), (2, 9));
        assert_eq!(line_and_column(b"x", 0), (1, 1));
    }
}
