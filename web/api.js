// The public REST and WebSocket API, with the signed-in token on every request.
// The token (README "Access") is sent as `Authorization: Bearer <token>` and as `?token=` on
// WebSocket URLs; without one, requests go out unauthenticated. A 401 to a request that carried
// the token (revoked, unknown) calls session.onRejected once, so the shell can sign out.

const kTokenKey = "hri.token";
const kWhoKey = "hri.who";

export const session = {
  get token() { return sessionStorage.getItem(kTokenKey) || ""; },
  get who() { return sessionStorage.getItem(kWhoKey) || ""; },
  signIn(who, token) {
    sessionStorage.setItem(kWhoKey, who);
    if (token) sessionStorage.setItem(kTokenKey, token);
    else sessionStorage.removeItem(kTokenKey);
  },
  signOut() { sessionStorage.removeItem(kTokenKey); sessionStorage.removeItem(kWhoKey); },
  forgetToken() { sessionStorage.removeItem(kTokenKey); },  // the name stays for the next sign-in
  onRejected: null,  // (ApiError) => void, set by the shell
  closed: false,     // set by the shell once the server refused the token
};

export class ApiError extends Error {
  constructor(status, body) {
    super(body?.error?.message || `HTTP ${status}`);
    this.status = status;
    this.code = body?.error?.code || "";
    this.field = body?.error?.field || "";
  }
}

// request("GET", "/api/v1/users") → parsed JSON; throws ApiError for a non-2xx answer.
export async function request(method, path, body, { raw = false } = {}) {
  // Signed out after a refusal: nothing more goes out until the next sign-in (a reload).
  if (session.closed && path !== "/api/v1/health") throw new ApiError(401, { error: { message: "signed out" } });
  const headers = {};
  const token = session.token;
  if (token) headers.Authorization = `Bearer ${token}`;
  let payload;
  if (body instanceof Blob || body instanceof ArrayBuffer) payload = body;
  else if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    payload = JSON.stringify(body);
  }
  const r = await fetch(path, { method, headers, body: payload });
  const textBody = await r.text();
  let json = null;
  try { json = textBody ? JSON.parse(textBody) : null; } catch { json = null; }
  if (!r.ok) {
    const err = new ApiError(r.status, json);
    if (r.status === 401 && token && token === session.token) session.onRejected?.(err);
    throw err;
  }
  return raw ? textBody : json;
}

export const get = (path) => request("GET", path);
export const post = (path, body) => request("POST", path, body);

export function wsUrl(path) {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const sep = path.includes("?") ? "&" : "?";
  const token = session.token ? `${sep}token=${encodeURIComponent(session.token)}` : "";
  return `${scheme}://${location.host}${path}${token}`;
}

// Follows WS /api/v1/stream for `types`, from `after`, reconnecting with catch-up from the last
// seq seen (the stream gives stored events after it, then live ones, without gap or duplicate).
export class EventStream {
  constructor(types, onEvent, onState) {
    this.types = types;
    this.onEvent = onEvent;
    this.onState = onState;
    this.lastSeq = 0;
    this.ws = null;
    this.delay = 500;
    this.stopped = false;
  }
  start(after) {
    this.lastSeq = Math.max(0, after);
    this.connect();
  }
  connect() {
    if (this.stopped) return;
    const q = `after=${this.lastSeq}&type=${encodeURIComponent(this.types.join(","))}`;
    const ws = new WebSocket(wsUrl(`/api/v1/stream?${q}`));
    this.ws = ws;
    ws.onopen = () => { this.delay = 500; this.onState("live"); };
    ws.onmessage = (m) => {
      const e = JSON.parse(m.data);
      if (e.seq <= this.lastSeq) return;
      this.lastSeq = e.seq;
      this.onEvent(e);
    };
    ws.onerror = () => {};
    ws.onclose = (ev) => {
      if (this.stopped || session.closed) return;
      // 1008 "token revoked": the server closed the stream of a token it no longer accepts; a
      // reconnection would only be refused (and logged as an error by the browser).
      if (ev.code === 1008) {
        this.stopped = true;
        if (session.onRejected) session.onRejected(new ApiError(401, { error: { message: ev.reason || "token revoked" } }));
        return;
      }
      this.onState("reconnecting");
      setTimeout(() => this.connect(), this.delay);
      this.delay = Math.min(this.delay * 2, 8000);
    };
  }
  stop() { this.stopped = true; if (this.ws) this.ws.close(); }
}

// The pages of GET /api/v1/events for `query` (e.g. "type=emotion.estimate") after seq `after`,
// at most `max` events.
export async function readEvents(query, max = 5000, after = 0) {
  const out = [];
  while (out.length < max) {
    const page = await get(`/api/v1/events?${query}&after=${after}&limit=1000`);
    out.push(...page.events);
    if (!page.events.length || page.next_after === undefined || page.next_after <= after) break;
    after = page.next_after;
    if (after >= page.last_seq) break;
  }
  return out;
}
