//! serde_json's errors in the API's words.
//!
//! serde and serde_json phrase their errors for Rust programmers: "invalid type: sequence,
//! expected f64 at line 1 column 256", "unknown variant `simplex`, expected `exact` or
//! `ep`", "missing field `normal`" (reported at the parent's path). A client sees JSON,
//! so this module rewrites each of serde's message forms as "expected \<what the API
//! takes\>; got \<what was sent\>", names a missing field by its own path, and keeps the
//! line and column only for bodies that are not JSON at all (where no field path
//! exists). The forms are serde's `de::Error` defaults and serde_json's syntax codes;
//! a message of another form (the parsers' own, in `super::fields`) is already in the
//! API's words and passes through. `tests/core/validation.rs` sends a corpus of malformed
//! bodies and fails on any Rust or serde wording that gets through.

use super::json_text::{is_json_whitespace, line_and_column, lone_surrogate};

/// The longest string a message repeats back; longer ones are described, not echoed.
const MAX_ECHOED: usize = 40;

/// A data error (valid JSON of the wrong shape) at `path` (serde_path_to_error's path,
/// empty for the body), as the path of the offending field and what is wrong with it.
pub(super) fn data_error(path: &str, error: &serde_json::Error) -> (String, String) {
    if error.is_syntax() || error.is_eof() {
        return (path.to_owned(), syntax_detail(error));
    }
    let message = without_position(error);
    // serde names these at the parent's path, and the field in its message.
    if let Some(field) = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.strip_suffix('`'))
    {
        return (join(path, field), "is required".to_owned());
    }
    if let Some(field) = message
        .strip_prefix("duplicate field `")
        .and_then(|rest| rest.strip_suffix('`'))
    {
        return (join(path, field), "is given more than once".to_owned());
    }
    (path.to_owned(), data_words(&message))
}

/// What is wrong with `bytes` if they are not JSON at all (with where they stop being
/// JSON), or `None`.
pub fn not_json(bytes: &[u8]) -> Option<String> {
    if bytes.iter().copied().all(is_json_whitespace) {
        return Some("the body is empty: expected a JSON object".to_owned());
    }
    if let Err(error) = serde_json::from_slice::<serde::de::IgnoredAny>(bytes) {
        return Some(syntax_detail(&error));
    }
    // JSON by its grammar, but a string no field could read (`IgnoredAny` does not pair
    // surrogate escapes): not JSON either, said where.
    let at = lone_surrogate(bytes)?;
    let (line, column) = line_and_column(bytes, at);
    Some(format!(
        "the body is not valid JSON: {LONE_SURROGATE} (at line {line}, column {column})"
    ))
}

/// A string's `\u` escape of half a UTF-16 surrogate pair, without the other half.
const LONE_SURROGATE: &str = "a \\u escape of half a UTF-16 surrogate pair without the \
                              other half (\\ud800 to \\udbff, then \\udc00 to \\udfff)";

/// What is wrong with a body that is not JSON, with where it goes wrong (line and
/// column, from 1).
pub fn syntax_detail(error: &serde_json::Error) -> String {
    let message = without_position(error);
    let words = syntax_words(&message);
    // Valid JSON's grammar, but beyond what the API's numbers or the parser's depth
    // hold: the path says where.
    if error.line() == 0
        || message == "number out of range"
        || message == "recursion limit exceeded"
    {
        words
    } else {
        format!(
            "the body is not valid JSON: {words} (at line {}, column {})",
            error.line(),
            error.column()
        )
    }
}

/// Whether `error` says the text is not JSON at all, rather than JSON whose value a
/// field cannot hold (a number beyond f64, nesting beyond the parser's depth: those
/// are said at the field's path).
pub(super) fn is_not_json(error: &serde_json::Error) -> bool {
    if !(error.is_syntax() || error.is_eof()) {
        return false;
    }
    let message = without_position(error);
    message != "number out of range" && message != "recursion limit exceeded"
}

/// What is wrong with a candidate's text that is not JSON (with where, inside it): the
/// candidate fails alone.
pub(super) fn element_syntax_detail(error: &serde_json::Error) -> String {
    let words = syntax_words(&without_position(error)).replace("the body ends", "it ends");
    if error.line() == 0 {
        words
    } else {
        format!(
            "is not valid JSON: {words} (at line {}, column {} of the candidate)",
            error.line(),
            error.column()
        )
    }
}

/// serde_json's message without its " at line L column C" suffix.
fn without_position(error: &serde_json::Error) -> String {
    let message = error.to_string();
    let suffix = format!(" at line {} column {}", error.line(), error.column());
    match message.strip_suffix(&suffix) {
        Some(message) => message.to_owned(),
        None => message,
    }
}

fn syntax_words(message: &str) -> String {
    match message {
        "EOF while parsing a list" => "the body ends inside an array".to_owned(),
        "EOF while parsing an object" => "the body ends inside an object".to_owned(),
        "EOF while parsing a string" => "the body ends inside a string".to_owned(),
        "EOF while parsing a value" => "the body ends where a value was expected".to_owned(),
        "expected ident" => "expected a JSON value (true, false, null, a number, a string, \
                             an array or an object)"
            .to_owned(),
        // In a typed parse this is a number, an array or an object where a name (a
        // string) was expected; in a body that is not JSON, a character no value starts
        // with.
        "expected value" => "expected a JSON value here".to_owned(),
        "expected `:`" => "expected a colon after the key".to_owned(),
        "expected `,` or `]`" => "expected a comma or the closing ] of the array".to_owned(),
        "expected `,` or `}`" => "expected a comma or the closing } of the object".to_owned(),
        "expected `\"`" => "expected a double-quoted key".to_owned(),
        "trailing characters" => "unexpected characters after the JSON value".to_owned(),
        "trailing comma" => "a comma before a closing bracket".to_owned(),
        "recursion limit exceeded" => {
            "is nested too deeply: at most 128 levels of arrays and objects".to_owned()
        }
        "number out of range" => {
            "must be a finite number (at most about 1.8e308 in magnitude)".to_owned()
        }
        "invalid number" => "invalid number".to_owned(),
        // serde_json's words for a lone low surrogate too.
        "lone leading surrogate in hex escape" | "unexpected end of hex escape" => {
            LONE_SURROGATE.to_owned()
        }
        other => other.to_owned(),
    }
}

fn data_words(message: &str) -> String {
    let type_or_value = message
        .strip_prefix("invalid type: ")
        .or_else(|| message.strip_prefix("invalid value: "));
    if let Some((got, expected)) = type_or_value.and_then(|rest| rest.rsplit_once(", expected ")) {
        return format!(
            "expected {}; got {}",
            expected_words(expected),
            got_words(got)
        );
    }
    if let Some((length, expected)) = message
        .strip_prefix("invalid length ")
        .and_then(|rest| rest.split_once(", expected "))
    {
        return format!("expected {}; got {length} values", expected_words(expected));
    }
    if let Some((got, expected)) = message
        .strip_prefix("unknown variant `")
        .and_then(|rest| rest.split_once("`, expected "))
    {
        return format!("expected {}; got {}", names(expected), echo(got));
    }
    if let Some(rest) = message.strip_prefix("unknown field `") {
        // The path already ends with the unknown key.
        if let Some((_, expected)) = rest.rsplit_once("`, expected ") {
            return format!("is not a field here; the fields are {}", names(expected));
        }
        if rest.ends_with("`, there are no fields") {
            return "is not a field here; this object has no fields".to_owned();
        }
    }
    message.to_owned()
}

/// A serde "expected" in the API's words. The parsers' own expectations (`an object`,
/// `a whole number >= 0`) are already.
fn expected_words(expected: &str) -> String {
    let words = match expected {
        "f64" | "f32" => "a number",
        "u8" | "u16" | "u32" | "u64" | "u128" | "usize" => "a whole number >= 0",
        "i8" | "i16" | "i32" | "i64" | "i128" | "isize" => "a whole number",
        "a boolean" => "true or false",
        "a sequence" => "an array",
        "a map" => "an object",
        "a string" | "a borrowed string" => "a string",
        "a character" => "a one-character string",
        other if other.starts_with("struct ") || other.starts_with("tuple struct ") => "an object",
        other => return other.to_owned(),
    };
    words.to_owned()
}

/// What was sent, from serde's `Unexpected` display.
fn got_words(got: &str) -> String {
    if let Some(value) = got
        .strip_prefix("boolean `")
        .or_else(|| got.strip_prefix("integer `"))
        .or_else(|| got.strip_prefix("floating point `"))
        .and_then(|value| value.strip_suffix('`'))
    {
        return value.to_owned();
    }
    if let Some(quoted) = got.strip_prefix("string ") {
        // Debug-quoted: "\"up\"".
        return if quoted.len() <= MAX_ECHOED + 2 {
            format!("the string {quoted}")
        } else {
            "a string".to_owned()
        };
    }
    if let Some(character) = got.strip_prefix("character `") {
        return format!("the string \"{}", character.replacen('`', "\"", 1));
    }
    match got {
        "null" | "unit value" | "Option value" => "null",
        "sequence" => "an array",
        "map" => "an object",
        other => return other.to_owned(),
    }
    .to_owned()
}

/// serde's list of names (`` `a` ``, `` `a` or `b` ``, `` one of `a`, `b`, `c` ``) as
/// JSON strings: `"a"`, `"a" or "b"`, `one of "a", "b", "c"`.
fn names(list: &str) -> String {
    list.replace('`', "\"")
}

/// A name the client sent, quoted, unless it is too long to repeat.
fn echo(name: &str) -> String {
    if name.len() <= MAX_ECHOED {
        format!("{name:?}")
    } else {
        "a longer name".to_owned()
    }
}

fn join(path: &str, field: &str) -> String {
    if path.is_empty() {
        field.to_owned()
    } else {
        format!("{path}.{field}")
    }
}
