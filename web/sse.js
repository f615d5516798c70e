// A server-sent events parser (the WHATWG event-stream format) for streams read with
// fetch: EventSource cannot send an Authorization header, so the page reads the
// job's stream as bytes and parses it here. Pure: no DOM, so node's test runner
// checks it too (tests/browser/unit.test.mjs).

/** Parses an event stream fed in arbitrary chunks; calls `onEvent({event, id, data})`
 * for each complete event. `lastId` is the last id the stream set (for Last-Event-ID). */
export class SseParser {
  constructor(onEvent) {
    this.onEvent = onEvent;
    this.buffer = '';
    this.event = '';
    this.data = [];
    this.lastId = null;
    this.retry = null;
    this.sawCr = false;
  }

  /** Feeds decoded text. Lines end with \n, \r\n or \r; a chunk may end anywhere. */
  push(text) {
    let buf = this.buffer + text;
    let start = 0;
    // A \r at the end of the last chunk followed by \n here is one line end.
    if (this.sawCr && buf.startsWith('\n')) start = 1;
    this.sawCr = false;
    if (buf.indexOf('\r', start) < 0) {
      // The usual case (this server ends lines with \n): indexOf, not a scan per character.
      for (let nl = buf.indexOf('\n', start); nl >= 0; nl = buf.indexOf('\n', start)) {
        this.line(buf.slice(start, nl));
        start = nl + 1;
      }
    } else {
      for (;;) {
        let nl = -1;
        let end = -1;
        for (let i = start; i < buf.length; i++) {
          const c = buf.charCodeAt(i);
          if (c === 10) { nl = i; end = i + 1; break; }
          if (c === 13) {
            nl = i;
            if (i + 1 < buf.length) end = buf.charCodeAt(i + 1) === 10 ? i + 2 : i + 1;
            else { end = i + 1; this.sawCr = true; }
            break;
          }
        }
        if (nl < 0) break;
        this.line(buf.slice(start, nl));
        start = end;
      }
    }
    this.buffer = buf.slice(start);
  }

  line(line) {
    if (line === '') {
      this.dispatch();
      return;
    }
    if (line.charCodeAt(0) === 58) return; // ':' a comment (keep-alive)
    const colon = line.indexOf(':');
    let field = line;
    let value = '';
    if (colon >= 0) {
      field = line.slice(0, colon);
      value = line.slice(colon + 1);
      if (value.charCodeAt(0) === 32) value = value.slice(1);
    }
    switch (field) {
      case 'event': this.event = value; break;
      case 'data': this.data.push(value); break;
      case 'id': if (!value.includes('\0')) this.lastId = value; break;
      case 'retry': if (/^\d+$/.test(value)) this.retry = Number(value); break;
      default: break;
    }
  }

  dispatch() {
    if (this.data.length === 0) {
      this.event = '';
      return;
    }
    const event = { event: this.event || 'message', id: this.lastId, data: this.data.join('\n') };
    this.event = '';
    this.data = [];
    this.onEvent(event);
  }
}

/**
 * Reads one event stream with fetch. Resolves with how it ended:
 * `{kind: 'status', status, response}` for a non-200 answer, `{kind: 'end'}` when the
 * server closed the stream, `{kind: 'aborted'}` when `signal` aborted it; rejects on a
 * network error. `onEvent` gets each event, `onChunk` is called after each chunk's
 * events (a place to schedule one redraw per chunk rather than one per event).
 */
export async function readEventStream(url, { headers = {}, signal, onEvent, onChunk, onOpen }) {
  let response;
  try {
    response = await fetch(url, { headers: { Accept: 'text/event-stream', ...headers }, signal, cache: 'no-store' });
  } catch (err) {
    if (signal && signal.aborted) return { kind: 'aborted' };
    throw err;
  }
  if (response.status !== 200 || !response.body) {
    return { kind: 'status', status: response.status, response };
  }
  if (onOpen) onOpen(response);
  const parser = new SseParser(onEvent);
  const reader = response.body.getReader();
  const decoder = new TextDecoder();
  try {
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      parser.push(decoder.decode(value, { stream: true }));
      if (onChunk) onChunk();
    }
  } catch (err) {
    if (signal && signal.aborted) return { kind: 'aborted', lastId: parser.lastId };
    throw Object.assign(err, { lastId: parser.lastId });
  }
  return { kind: 'end', lastId: parser.lastId };
}
