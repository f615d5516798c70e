//! One server-sent event block, parsed: shared by the tests' and the benches' stream
//! readers (the benches include this file by path).

use serde_json::Value;

/// One server-sent event.
#[derive(Debug, Clone, PartialEq)]
pub struct SseEvent {
    pub id: Option<u64>,
    pub event: String,
    pub data: Value,
}

/// Parses the text of one block (up to the blank line that ends it): its event, if it
/// has any field, and how many comment lines (keep-alives) it held. `data` is JSON when
/// it parses as JSON, a string otherwise.
pub fn parse_block(block: &str) -> (Option<SseEvent>, usize) {
    let (mut id, mut event, mut data) = (None, String::from("message"), String::new());
    let (mut fields, mut comments) = (0, 0);
    for line in block.lines() {
        if line.is_empty() {
            continue;
        }
        if line.starts_with(':') {
            comments += 1;
            continue;
        }
        let (name, value) = line.split_once(':').unwrap_or((line, ""));
        let value = value.strip_prefix(' ').unwrap_or(value);
        fields += 1;
        match name {
            "id" => id = value.parse().ok(),
            "event" => event = value.to_owned(),
            "data" => {
                if !data.is_empty() {
                    data.push('\n');
                }
                data.push_str(value);
            }
            _ => {}
        }
    }
    if fields == 0 {
        return (None, comments);
    }
    let data = serde_json::from_str(&data).unwrap_or(Value::String(data));
    (Some(SseEvent { id, event, data }), comments)
}
