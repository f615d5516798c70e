// The service's JSON API as the page uses it: every call carries the token (when the
// server has one), and every error is turned into an ApiError with the server's own
// words (problem+json `detail` and `field`).

const TOKEN_KEY = 'grasp-force.token';

export function getToken() {
  try {
    return sessionStorage.getItem(TOKEN_KEY) || '';
  } catch {
    return '';
  }
}

export function setToken(token) {
  try {
    if (token) sessionStorage.setItem(TOKEN_KEY, token);
    else sessionStorage.removeItem(TOKEN_KEY);
  } catch {
    // Storage refused (a sandboxed frame): the token then lives for this page only.
  }
  memoryToken = token;
}

let memoryToken = '';

export function authHeaders() {
  const token = getToken() || memoryToken;
  return token ? { Authorization: `Bearer ${token}` } : {};
}

/** An error answer of the API (or of the network), with what the page shows of it. */
export class ApiError extends Error {
  constructor({ status = 0, type = '', title = '', detail = '', field = null, retryAfter = null }) {
    super(detail || title || `HTTP ${status}`);
    this.status = status;
    this.type = type;
    this.title = title;
    this.detail = detail;
    this.field = field;
    this.retryAfter = retryAfter;
  }

  get unauthorized() {
    return this.status === 401;
  }
}

/** Reads an error response: problem+json when the server sent it, else its text. */
export async function errorFrom(response) {
  let body = null;
  const text = await response.text().catch(() => '');
  try {
    body = JSON.parse(text);
  } catch {
    body = null;
  }
  const retry = response.headers.get('Retry-After');
  if (body && typeof body === 'object') {
    return new ApiError({
      status: response.status,
      type: String(body.type || ''),
      title: String(body.title || ''),
      detail: String(body.detail || body.title || text || ''),
      field: typeof body.field === 'string' ? body.field : null,
      retryAfter: retry,
    });
  }
  return new ApiError({ status: response.status, detail: text.trim() || `HTTP ${response.status} ${response.statusText}`, retryAfter: retry });
}

/** A JSON call: resolves with the parsed body, rejects with an ApiError. */
export async function call(method, path, body) {
  const headers = { Accept: 'application/json', ...authHeaders() };
  const init = { method, headers, cache: 'no-store' };
  if (body !== undefined) {
    headers['Content-Type'] = 'application/json';
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (err) {
    throw new ApiError({ status: 0, detail: `The server could not be reached (${err.message}).` });
  }
  if (!response.ok) throw await errorFrom(response);
  if (response.status === 204) return null;
  const text = await response.text();
  try {
    return JSON.parse(text);
  } catch {
    throw new ApiError({ status: response.status, detail: `The server's answer is not JSON: ${text.slice(0, 200)}` });
  }
}

export const api = {
  examples: () => call('GET', '/v1/examples'),
  jobs: (limit = 50) => call('GET', `/v1/jobs?limit=${limit}`),
  job: (id) => call('GET', `/v1/jobs/${encodeURIComponent(id)}`),
  history: (id) => call('GET', `/v1/jobs/${encodeURIComponent(id)}/history`),
  startJob: (request) => call('POST', '/v1/jobs', request),
  solve: (request) => call('POST', '/v1/solve', request),
  batch: (request) => call('POST', '/v1/batch', request),
  setLoad: (id, load) => call('PUT', `/v1/jobs/${encodeURIComponent(id)}/load`, load),
  cancel: (id) => call('DELETE', `/v1/jobs/${encodeURIComponent(id)}`),
  eventsUrl: (id, every) => `/v1/jobs/${encodeURIComponent(id)}/events${every > 1 ? `?every=${every}` : ''}`,
};

/** Where JSON.parse stopped, as "line L, column C" of `text` (browsers say it differently). */
export function jsonErrorMessage(text, err) {
  const message = String(err && err.message ? err.message : err);
  let position = null;
  const pos = /position (\d+)/.exec(message);
  const lc = /line (\d+) column (\d+)/.exec(message);
  if (lc) return `The JSON is malformed at line ${lc[1]}, column ${lc[2]}: ${message}`;
  if (pos) position = Number(pos[1]);
  if (position === null && /end of (JSON )?input|Unexpected end/i.test(message)) position = text.length;
  if (position === null) return `The JSON is malformed: ${message}`;
  const before = text.slice(0, position);
  const line = before.split('\n').length;
  const column = position - before.lastIndexOf('\n');
  return `The JSON is malformed at line ${line}, column ${column}: ${message}`;
}
