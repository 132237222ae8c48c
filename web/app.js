// The caregiver dashboard's shell: sign-in, the Stop button, health, alerts, tabs, and one event
// stream that feeds every view. Only the public API (README "API").
import { session, get, post, ApiError, EventStream } from "./api.js";
import { el, clock, debounce } from "./util.js";
import * as live from "./live.js";
import * as timeline from "./timeline.js";
import * as room from "./room.js";
import * as people from "./people.js";
import * as emotion from "./emotion.js";
import * as audit from "./audit.js";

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
const views = [live, timeline, room, people, emotion, audit];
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
      return ["bad", `${p.person_id}: ${p.label} for ${Math.round(p.duration_s)} s`];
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
};
const kKeep = 20000;

function onEvent(e) {
  ctx.events.push(e);
  if (ctx.events.length > kKeep) ctx.events.splice(0, ctx.events.length - kKeep);
  const a = alertFor(e, ctx);
  if (a && ctx.ready) alerts.add(`${e.seq}`, a[0], a[1], e.occurred_at);
  for (const v of views) v.onEvent?.(e, ctx);
  if (ctx.ready) healthSoon();
}
const healthSoon = debounce(() => refreshHealth(), 1000);

// ---- tabs: arrow keys move between them ---------------------------------------------------------
function initTabs() {
  const tabs = [...document.querySelectorAll('[role="tab"]')];
  const select = (tab) => {
    for (const t of tabs) {
      const on = t === tab;
      t.setAttribute("aria-selected", String(on));
      t.tabIndex = on ? 0 : -1;
      $(t.getAttribute("aria-controls")).hidden = !on;
    }
    const name = tab.id.slice(4);
    history.replaceState(null, "", `#${name}`);
    views.find((v) => v.name === name)?.shown?.(ctx);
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
function initSession() {
  const show = () => {
    const signed = !!session.who;
    $("signin").hidden = signed;
    $("signed-in").hidden = !signed;
    $("who-label").textContent = signed ? `${session.who}${session.token ? " (token)" : ""}` : "";
  };
  $("signin").addEventListener("submit", (ev) => {
    ev.preventDefault();
    session.signIn($("who").value.trim(), $("token").value.trim());
    $("token").value = "";
    show();
    location.reload();  // every request and stream again, with the token
  });
  $("signout").addEventListener("click", () => { session.signOut(); show(); location.reload(); });
  show();
}

async function sendOperator(kind) {
  const button = $(kind);
  button.disabled = true;
  try {
    const r = await post(`/api/v1/commands/${kind}`, { by: `dashboard:${ctx.who()}` });
    alerts.add(`sent-${kind}-${r.seq}`, "info", `${kind} sent (seq ${r.seq})`, Date.now() * 1000);
  } catch (err) {
    const message = err instanceof ApiError && (err.status === 404 || err.status === 405)
      ? `${kind} is not available on this server yet` : `${kind} failed: ${err.message}`;
    alerts.add(`err-${kind}-${Date.now()}`, "bad", message, Date.now() * 1000);
  } finally {
    button.disabled = false;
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

async function main() {
  initSession();
  initTabs();
  $("stop").addEventListener("click", () => sendOperator("stop"));
  $("cancel").addEventListener("click", () => sendOperator("cancel"));
  for (const v of views) v.init?.(ctx);
  let h = await refreshHealth();
  while (!h) {
    await new Promise((r) => setTimeout(r, 2000));
    h = await refreshHealth();
  }
  setInterval(refreshHealth, 5000);
  // History first (the last kHistory followed events), then the stream from there on.
  const page = await get(`/api/v1/events?type=${encodeURIComponent(kTypes.join(","))}&after=${Math.max(0, h.last_seq - 5 * kHistory)}&limit=${kHistory}`).catch(() => null);
  const stream = new EventStream(kTypes, onEvent, (s) => {
    $("stream-state").textContent = `stream: ${s}`;
    $("stream-state").className = `pill ${s === "live" ? "ok" : "bad"}`;
  });
  ctx.ready = false;
  let after = 0;
  if (page) {
    for (const e of page.events) onEvent(e);
    after = page.events.length ? page.events[page.events.length - 1].seq : page.next_after ?? 0;
  }
  ctx.ready = true;
  for (const v of views) v.loaded?.(ctx);
  stream.start(after);
  document.body.dataset.ready = "true";
}

main();
