// Live: who is with the robot, robot status, the current command with its lifecycle, and the
// dialogue transcript (what the person said, the robot's questions and confirmations, the answers).
import { get } from "./api.js";
import { el, clock, pct, text, fieldNode, debounce } from "./util.js";

export const name = "live";
// The routes this view uses (README "API"): offered only to roles that may use them all.
export const needs = ["GET /api/v1/stream", "GET /api/v1/users", "GET /api/v1/commands", "GET /api/v1/commands/{id}", "GET /api/v1/decisions/{seq}"];
const $ = (id) => document.getElementById(id);
const kMaxLines = 200;
const kDecisionTypes = new Set(["fusion.result", "dialogue.prompt", "command.issued", "command.stop"]);
let lastPrompt = "";

// Renders the explanation of decision `seq` into `target` (also used by the audit view).
export async function explain(seq, target) {
  target.replaceChildren(el("p", {}, `loading decision ${seq}…`));
  try {
    const d = await get(`/api/v1/decisions/${seq}`);
    target.replaceChildren(
      el("p", { class: "summary" }, el("b", {}, `#${d.seq} ${d.type}: `), text(d.explanation?.summary)),
      el("pre", { class: "explanation", tabindex: "0" }, (d.explanation?.lines || []).map(text).join("\n")),
      el("p", { class: "muted" }, `caused by ${(d.causes || []).map((c) => `#${c.seq} ${c.type}`).join(", ") || "nothing recorded"}`));
  } catch (err) {
    target.replaceChildren(el("p", { class: "bad" }, `decision ${seq}: ${err.message}`));
  }
}

function whyButton(seq) {
  return el("button", { type: "button", class: "small why", dataset: { seq },
    "aria-label": `why: explain decision ${seq}`, onclick: () => {
      $("explain-card").hidden = false;
      explain(seq, $("explanation"));
      $("explanation").scrollIntoView({ block: "nearest" });
    } }, "why?");
}

// The words of a fusion.result, the ones the word map changed marked ("heard → meant").
function decidedWords(words) {
  if (!Array.isArray(words)) return [el("span", {}, fieldNode(words))];  // erased, or hidden from the role
  return words.map((w) => (w.heard && w.heard !== w.text)
    ? el("mark", { class: "mapped", title: `heard "${w.heard}", word map: ${w.text}` }, `${w.heard}→${w.text} `)
    : el("span", {}, `${text(w.text)} `));
}

function line(e) {
  const p = e.payload || {};
  const t = el("time", {}, clock(e.occurred_at));
  switch (e.type) {
    case "speech.utterance": {
      const words = Array.isArray(p.words) ? `“${p.words.map((w) => text(w.text)).join(" ")}”` : fieldNode(p.words ?? "");
      return el("li", { class: "person" }, t, el("b", {}, `${p.person_id || "someone"}: `), words);
    }
    case "fusion.result":
      return el("li", { class: "decision", dataset: { seq: e.seq } }, t, el("b", {}, "understood: "),
        decidedWords(p.words), el("span", { class: "outcome" }, ` → ${p.outcome}${p.rule ? ` (${p.rule})` : ""}`), " ", whyButton(e.seq));
    case "dialogue.prompt":
      lastPrompt = text(p.text);
      return el("li", { class: "robot question", dataset: { seq: e.seq } }, t, el("b", {}, "robot asks: "), fieldNode(p.text), " ", whyButton(e.seq));
    case "robot.say":
      if (text(p.text) === lastPrompt) return null;
      return el("li", { class: `robot ${p.kind || ""}` }, t, el("b", {}, "robot says: "), fieldNode(p.text));
    case "command.issued":
      return el("li", { class: "command", dataset: { seq: e.seq } }, t, el("b", {}, "command: "),
        `${p.action} ${(p.targets || []).map((x) => x.id || `${x.kind}`).join(", ")}${p.confirmed ? " (confirmed)" : ""}`, " ", whyButton(e.seq));
    case "command.stop":
      return el("li", { class: "command stop", dataset: { seq: e.seq } }, t, el("b", {}, "stop: "),
        `${p.mode}${p.trigger ? ` by ${p.trigger}` : ""}`, " ", whyButton(e.seq));
    default:
      return null;
  }
}

const inView = new Set();  // person ids perception sees (person.appeared … person.left)

const refreshPeople = debounce(async () => {
  try {
    const u = await get("/api/v1/users");
    const names = Object.fromEntries((u.users || []).map((x) => [x.user_id, text(x.name)]));
    const present = { ...u.present };
    for (const person of inView) if (!present[person]) present[person] = { status: "not identified yet" };
    const items = Object.entries(present).map(([person, p]) => {
      const who = p.status === "identified" && p.user_id
        ? `${names[p.user_id] || p.user_id} (${p.method || "identified"}, ${pct(p.score)} sure)`
        : `unknown person ${person}${p.status && p.status !== "unknown" ? ` (${p.status})` : ""}`;
      return el("li", { class: "present", dataset: { person } }, who);
    });
    $("present").replaceChildren(...(items.length ? items : [el("li", { class: "muted" }, "nobody in view")]));
  } catch (err) {
    $("present").replaceChildren(el("li", { class: "bad" }, err.message));
  }
}, 300);

const refreshCommand = debounce(async () => {
  try {
    const list = await get("/api/v1/commands?limit=1");
    const c = list.commands?.[0];
    if (!c) return;
    const full = await get(`/api/v1/commands/${encodeURIComponent(c.id)}`);
    const order = c.kind === "stop" ? ["issued", "accepted", "done"] : ["issued", "accepted", "in_progress", "done"];
    const reached = new Set(["issued", ...(full.reports || []).map((r) => (r.kind === "progress" ? "in_progress" : r.kind))]);
    const stages = order.map((s) => el("li", { class: reached.has(s) ? "reached" : "" }, s.replace("_", " ")));
    if (["failed", "cancelled"].includes(c.status)) stages.push(el("li", { class: "reached bad" }, c.status));
    const steps = (c.payload?.steps || []).map((s, i) => {
      const done = (full.reports || []).some((r) => r.kind === "progress" && r.step >= i) || c.status === "done";
      return el("li", { class: done ? "reached" : "" }, `${s.op}${s.target ? ` ${s.target}` : ""}`);
    });
    $("command").replaceChildren(
      el("p", {}, el("b", {}, `${c.id}: ${c.action}`), ` — ${c.status}`, c.text ? ` — “${text(c.text)}”` : "", ` (${c.mode}, ${clock(c.issued_at)})`),
      el("ol", { class: "lifecycle", "aria-label": "lifecycle" }, stages),
      steps.length ? el("ol", { class: "steps", "aria-label": "steps" }, steps) : "",
      el("ul", { class: "plain reports" }, (full.reports || []).slice(-5).map((r) =>
        el("li", {}, `${clock(r.at)} ${r.kind}${r.kind === "progress" ? ` step ${r.step ?? "?"}, ${pct(r.fraction)}` : ""}${r.message ? ` — ${r.message}` : ""}`))));
  } catch (err) {
    $("command").replaceChildren(el("p", { class: "bad" }, err.message));
  }
}, 300);

export function init() {
  $("explain-close").addEventListener("click", () => { $("explain-card").hidden = true; });
  refreshPeople();
  refreshCommand();
}

export function onEvent(e) {
  if (e.type === "person.appeared") inView.add(e.payload.person_id);
  else if (e.type === "person.left") inView.delete(e.payload.person_id);
  if (e.type.startsWith("person.") || e.type.startsWith("user.")) refreshPeople();
  if (e.type.startsWith("command.")) refreshCommand();
  if (e.type === "robot.status") {
    const p = e.payload;
    $("robot-status").textContent = `${p.state}${p.command_id ? ` (${p.command_id})` : ""}${p.holding ? `, holding ${p.holding}` : ""}${p.text ? ` — ${text(p.text)}` : ""} · ${clock(e.occurred_at)}`;
  }
  const li = line(e);
  if (!li) return;
  if (kDecisionTypes.has(e.type)) li.classList.add("clickable");
  const list = $("transcript");
  list.append(li);
  while (list.children.length > kMaxLines) list.firstChild.remove();
  list.scrollTop = list.scrollHeight;
}
