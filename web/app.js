// The caregiver dashboard's shell: sign-in, the Stop button, health, alerts, tabs, and one event
// stream that feeds every view. Only the public API (README "API").
//
// Roles: after sign-in the shell asks GET /api/v1/tokens/self what the token's role may use
// (the server's permission table, README "Access"). Each view lists the routes it `needs`; a
// view is offered only when the role may use all of them, and controls inside views ask
// ctx.may("METHOD /route") the same way. Nothing here is a second table of roles.
import { session, get, post, ApiError, EventStream } from "./api.js";
import { el, clock, debounce, text } from "./util.js";
import * as live from "./live.js";
import * as timeline from "./timeline.js";
import * as room from "./room.js";
import * as people from "./people.js";
import * as emotion from "./emotion.js";
import * as audit from "./audit.js";
import * as tokens from "./tokens.js";

// The types the dashboard follows (the high-rate face.tracked, hand.tracked, clock.tick, … are not).
const kTypes = [
  "person.*", "user.*", "speech.utterance", "pointing.vector", "attention.vector", "gesture.*",
  "fusion.result", "dialogue.prompt", "command.*", "robot.say", "robot.status", "robot.pose",
  "alert.raised", "emotion.estimate", "sensor.status", "object.*", "place.*", "profile.*",
  "operator.request",
];
// At start-up: up to kHistory followed events from the last 5 × kHistory seqs of the log (a page
// of GET /events; the stream then catches up from the page's last seq).
const kHistory = 3000;
const views = [live, timeline, room, people, emotion, audit, tokens];
let offered = [];  // the views the signed-in role may use
const $ = (id) => document.getElementById(id);

// ---- alerts the caregiver should not miss -------------------------------------------------------
const alerts = {
  shown: new Set(),
  add(key, level, message, at) {
    if (this.shown.has(key)) return;
    this.shown.add(key);
    const item = el("div", { class: `alert ${level}`, dataset: { key } },
      el("span", {}, `${clock(at)} · ${message}`),
      el("button", { type: "button", class: "small", "aria-label": `dismiss: ${message}`,
        onclick: (ev) => ev.target.closest(".alert").remove() }, "dismiss"));
    $("alerts").prepend(item);
    while ($("alerts").children.length > 6) $("alerts").lastChild.remove();
  },
};

function alertFor(e, ctx) {
  const p = e.payload || {};
  switch (e.type) {
    case "command.stop":
      return ["warn", `Stop (${p.mode}${p.trigger ? `, by ${p.trigger}` : ""})`];
    case "command.failed":
      return ["bad", `Task failed: ${p.command_id}${p.message ? ` — ${p.message}` : ""}`];
    case "person.left":
      return ctx.taskRunning() ? ["bad", `Person ${p.person_id} left the robot's view during a task`] : null;
    case "sensor.status":
      return ["stalled", "lost", "error", "ended"].includes(p.state)
        ? ["bad", `Sensor ${p.source || ""} ${p.state}${p.message ? `: ${p.message}` : ""}`] : null;
    case "alert.raised":
      return ["bad", `${p.person_id}: ${text(p.label)} for ${Math.round(p.duration_s)} s`];
    default:
      return null;
  }
}

// ---- the shared context every view gets ---------------------------------------------------------
const ctx = {
  events: [],           // followed events in seq order, at most kKeep
  byType(type) { return this.events.filter((e) => e.type === type); },
  lastOf(type) { for (let i = this.events.length - 1; i >= 0; --i) if (this.events[i].type === type) return this.events[i]; return null; },
  taskRunning() {
    const open = new Set();
    for (const e of this.events) {
      const id = e.payload?.command_id;
      if (e.type === "command.issued") open.add(id);
      else if (["command.done", "command.failed", "command.cancelled"].includes(e.type)) open.delete(id);
      else if (e.type === "command.stop") open.clear();
    }
    return open.size > 0;
  },
  who() { return session.who || "dashboard"; },
  // GET /api/v1/tokens/self: {auth, id, name, role, source, permissions: {"METHOD /route": bool}}.
  self: null,
  may(route) { return this.self?.permissions?.[route] === true; },
};
const offers = (v) => (v.needs || []).every((route) => ctx.may(route));
const kKeep = 20000;

function onEvent(e) {
  ctx.events.push(e);
  if (ctx.events.length > kKeep) ctx.events.splice(0, ctx.events.length - kKeep);
  const a = alertFor(e, ctx);
  if (a && ctx.ready) alerts.add(`${e.seq}`, a[0], a[1], e.occurred_at);
  for (const v of offered) v.onEvent?.(e, ctx);
  if (ctx.ready) healthSoon();
}
const healthSoon = debounce(() => refreshHealth(), 1000);

// ---- tabs: arrow keys move between them ---------------------------------------------------------
function initTabs() {
  for (const v of views) {
    const on = offered.includes(v);
    $(`tab-${v.name}`).hidden = !on;
    if (!on) $(`view-${v.name}`).hidden = true;
  }
  $("tabs").hidden = false;
  const tabs = offered.map((v) => $(`tab-${v.name}`));
  if (!tabs.length) return;
  const select = (tab) => {
    for (const t of tabs) {
      const on = t === tab;
      t.setAttribute("aria-selected", String(on));
      t.tabIndex = on ? 0 : -1;
      $(t.getAttribute("aria-controls")).hidden = !on;
    }
    const name = tab.id.slice(4);
    history.replaceState(null, "", `#${name}`);
    offered.find((v) => v.name === name)?.shown?.(ctx);
  };
  tabs.forEach((t, i) => {
    t.addEventListener("click", () => select(t));
    t.addEventListener("keydown", (ev) => {
      const d = ev.key === "ArrowRight" ? 1 : ev.key === "ArrowLeft" ? -1 : 0;
      if (!d) return;
      const next = tabs[(i + d + tabs.length) % tabs.length];
      next.focus();
      select(next);
    });
  });
  select(tabs.find((t) => `#${t.id.slice(4)}` === location.hash) || tabs[0]);
}

// ---- sign-in, Stop, Cancel ----------------------------------------------------------------------
function showSession() {
  const signed = !!session.who && !session.closed && (!!ctx.self || !session.token);
  $("signin").hidden = signed;
  $("signed-in").hidden = !signed;
  const self = ctx.self;
  $("who-label").textContent = !signed ? ""
    : self?.role ? `${session.who} · ${self.role} (token ${self.name})` : session.who;
  $("who-label").dataset.role = self?.role || "";
}

function initSession() {
  $("signin").addEventListener("submit", (ev) => {
    ev.preventDefault();
    session.signIn($("who").value.trim(), $("token").value.trim());
    $("token").value = "";
    location.reload();  // every request and stream again, with the token
  });
  $("signout").addEventListener("click", () => { session.signOut(); location.reload(); });
  showSession();
}

// Signed out: the sign-in form with `why`, no view, nothing more sent (until the next sign-in).
function signedOut(why) {
  session.closed = true;
  session.forgetToken();
  ctx.stream?.stop();
  $("stream-state").textContent = "stream: signed out";
  $("stream-state").className = "pill";
  $("alerts").replaceChildren();  // what the page may no longer see goes with it
  for (const id of ["tabs", "main"]) $(id).hidden = true;
  for (const v of views) $(`view-${v.name}`).hidden = true;
  ctx.self = null;
  showSession();
  $("who").value = session.who;
  $("signin-error").textContent = why;
  $("signin-error").hidden = !why;
  controls();
  document.body.dataset.signedIn = "false";
  document.body.dataset.ready = "true";
}

// Stop and Cancel, enabled as the role allows; a disabled one says why.
function controls() {
  const refused = [];
  for (const kind of ["stop", "cancel"]) {
    const route = `POST /api/v1/commands/${kind}`;
    const may = ctx.may(route);
    $(kind).disabled = !may;
    $(kind).title = may ? $(kind).dataset.title
      : ctx.self ? `${kind}: not for your role (${ctx.self.role}: ${route} is refused)` : `sign in to ${kind}`;
    if (!may) refused.push(kind);
  }
  $("controls-why").textContent = !refused.length ? ""
    : ctx.self ? `${refused.join(" and ")}: not for your role (${ctx.self.role})` : `sign in to ${refused.join(" or ")}`;
  $("controls-why").hidden = !refused.length;
}

async function sendOperator(kind) {
  const button = $(kind);
  button.disabled = true;
  try {
    const r = await post(`/api/v1/commands/${kind}`, { by: `dashboard:${ctx.who()}` });
    alerts.add(`sent-${kind}-${r.seq}`, "info", `${kind} sent (seq ${r.seq})`, Date.now() * 1000);
  } catch (err) {
    const message = err instanceof ApiError && (err.status === 404 || err.status === 405)
      ? `${kind} is not available on this server yet`
      : err instanceof ApiError && err.status === 403 ? `${kind} refused: ${err.message}` : `${kind} failed: ${err.message}`;
    alerts.add(`err-${kind}-${Date.now()}`, "bad", message, Date.now() * 1000);
  } finally {
    controls();
  }
}

// ---- health -------------------------------------------------------------------------------------
async function refreshHealth() {
  const pill = $("health");
  try {
    const h = await get("/api/v1/health");
    const sensor = h.sensor ? ` · sensor ${h.sensor.state}` : " · no sensor";
    pill.textContent = `${h.status} · ${h.last_seq} events${sensor}`;
    pill.className = "pill ok";
    return h;
  } catch (err) {
    pill.textContent = err instanceof ApiError && err.status === 401 ? "sign-in needed" : "server unreachable";
    pill.className = "pill bad";
    return null;
  }
}

// Who the token is and what its role may use; null (and signed out) when the server refuses it.
async function whoAmI() {
  try {
    return await get("/api/v1/tokens/self");
  } catch (err) {
    if (err instanceof ApiError && err.status === 401) {
      signedOut("sign-in failed: the server does not know this token (mistyped, or revoked)");
    } else {
      signedOut(`sign-in failed: ${err.message}`);
    }
    return null;
  }
}

async function main() {
  session.onRejected = () => signedOut("signed out: the server no longer accepts your token (revoked?); sign in again");
  initSession();
  $("stop").addEventListener("click", () => sendOperator("stop"));
  $("cancel").addEventListener("click", () => sendOperator("cancel"));
  for (const kind of ["stop", "cancel"]) $(kind).dataset.title = $(kind).title;
  let h = await refreshHealth();
  while (!h) {
    await new Promise((r) => setTimeout(r, 2000));
    h = await refreshHealth();
  }
  $("token").required = h.auth === "on";
  if (h.auth === "on" && !session.token) {
    return signedOut(session.who ? "this server needs an API token: sign in with one" : "");
  }
  ctx.self = await whoAmI();
  if (!ctx.self) return;
  offered = views.filter(offers);
  $("main").hidden = false;
  showSession();
  controls();
  document.body.dataset.signedIn = "true";
  document.body.dataset.role = ctx.self.role || "";
  for (const v of offered) v.init?.(ctx);
  initTabs();
  $("no-views").hidden = offered.length > 0;
  $("no-views").textContent = `Your role (${ctx.self.role}) may use none of the dashboard's views.`;
  // The health poll, and with a token its check: a revoked token signs the page out at once.
  setInterval(() => { refreshHealth(); if (session.token && !session.closed) get("/api/v1/tokens/self").catch(() => {}); }, 5000);
  if (!ctx.may("GET /api/v1/stream")) { document.body.dataset.ready = "true"; return; }
  // History first (the last kHistory followed events), then the stream from there on.
  const page = await get(`/api/v1/events?type=${encodeURIComponent(kTypes.join(","))}&after=${Math.max(0, h.last_seq - 5 * kHistory)}&limit=${kHistory}`).catch(() => null);
  const stream = new EventStream(kTypes, onEvent, (s) => {
    $("stream-state").textContent = `stream: ${s}`;
    $("stream-state").className = `pill ${s === "live" ? "ok" : "bad"}`;
  });
  ctx.stream = stream;
  ctx.ready = false;
  let after = 0;
  if (page) {
    for (const e of page.events) onEvent(e);
    after = page.events.length ? page.events[page.events.length - 1].seq : page.next_after ?? 0;
  }
  ctx.ready = true;
  for (const v of offered) v.loaded?.(ctx);
  if (!session.closed) stream.start(after);
  document.body.dataset.ready = "true";
}

main();
