//! A `text/event-stream` read as it arrives, in chunks that may split a line or even a
//! UTF-8 character: the events it holds, each an `event:` name and its `data:` text
//! (the WHATWG rules: comments and unknown fields ignored, several `data:` lines joined
//! by newlines, a blank line dispatching the event).

/// One server-sent event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SseEvent {
    pub name: String,
    pub data: String,
}

#[derive(Debug, Default)]
pub struct SseDecoder {
    /// Bytes of a line not yet ended.
    pending: Vec<u8>,
    /// The previous chunk ended in `\r`: a `\n` opening this one ends no second line.
    after_cr: bool,
    name: Option<String>,
    data: Option<String>,
    /// The `id:` field last read (WHATWG's last event ID buffer: it stays until
    /// another `id:` replaces it), and the id of the last event dispatched.
    id_buffer: Option<String>,
    last_id: Option<String>,
}

impl SseDecoder {
    /// The events completed by `chunk`, in order.
    pub fn push(&mut self, chunk: &[u8]) -> Vec<SseEvent> {
        let mut events = Vec::new();
        for &byte in chunk {
            let after_cr = std::mem::replace(&mut self.after_cr, byte == b'\r');
            match byte {
                b'\n' if after_cr => {}
                b'\n' | b'\r' => {
                    let line = std::mem::take(&mut self.pending);
                    if let Some(event) = self.line(&String::from_utf8_lossy(&line)) {
                        events.push(event);
                    }
                }
                _ => self.pending.push(byte),
            }
        }
        events
    }

    /// The id of the last event dispatched, for `Last-Event-ID` when reconnecting.
    pub fn last_id(&self) -> Option<&str> {
        self.last_id.as_deref()
    }

    fn line(&mut self, line: &str) -> Option<SseEvent> {
        if line.is_empty() {
            let data = self.data.take();
            let name = self.name.take();
            if data.is_some() {
                self.last_id.clone_from(&self.id_buffer);
            }
            return data.map(|data| SseEvent {
                name: name.unwrap_or_else(|| "message".to_owned()),
                data,
            });
        }
        if line.starts_with(':') {
            return None;
        }
        let (field, value) = line.split_once(':').unwrap_or((line, ""));
        let value = value.strip_prefix(' ').unwrap_or(value);
        match field {
            "event" => self.name = Some(value.to_owned()),
            // An id with a NUL is ignored, as the WHATWG rules say.
            "id" if !value.contains('\0') => self.id_buffer = Some(value.to_owned()),
            "data" => match &mut self.data {
                Some(data) => {
                    data.push('\n');
                    data.push_str(value);
                }
                None => self.data = Some(value.to_owned()),
            },
            _ => {}
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_split_across_chunks_come_out_whole() {
        let stream = ": keep-alive\n\nid: 1\nevent: progress\ndata: {\"generation\":1}\n\n\
                      id: 2\r\nevent: load\r\ndata: {\"a\":\r\ndata: \"é\"}\r\n\r\n";
        let bytes = stream.as_bytes();
        // Every split point, including inside `\r\n` and inside `é`.
        for split in 0..bytes.len() {
            let mut decoder = SseDecoder::default();
            let mut events = decoder.push(&bytes[..split]);
            events.extend(decoder.push(&bytes[split..]));
            assert_eq!(
                events,
                [
                    SseEvent {
                        name: "progress".into(),
                        data: "{\"generation\":1}".into()
                    },
                    SseEvent {
                        name: "load".into(),
                        data: "{\"a\":\n\"é\"}".into()
                    },
                ],
                "split at {split}"
            );
        }
    }

    #[test]
    fn the_last_id_is_the_last_dispatched_events_and_an_event_without_one_keeps_it() {
        let mut decoder = SseDecoder::default();
        decoder.push(b"id: 7\nevent: progress\ndata: {}\n\nevent: shutdown\ndata: {}\n\n");
        assert_eq!(decoder.last_id(), Some("7"));
        decoder.push(b"id: 8\n");
        assert_eq!(decoder.last_id(), Some("7"), "not dispatched yet");
    }
}
