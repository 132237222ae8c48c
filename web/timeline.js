// Timeline: the modalities on one time axis (speech words, pointing, attention, hand postures,
// motion gestures, decisions), lines joining each word to the gesture fusion aligned it with;
// scroll back with the buttons, the arrow keys or the mouse wheel.
import { el, clock, num, text, isHidden, kHidden } from "./util.js";
import { explain } from "./live.js";

export const name = "timeline";
// The routes this view uses (README "API"): offered only to roles that may use them all.
export const needs = ["GET /api/v1/stream", "GET /api/v1/decisions/{seq}"];
const $ = (id) => document.getElementById(id);
const kLanes = ["speech", "pointing", "attention", "posture", "motion", "decisions"];
const kColours = { speech: "#2f6db3", pointing: "#c0571b", attention: "#7a4fb0", posture: "#2e7d4f", motion: "#a08300", decisions: "#b3362c" };
const items = [];       // {lane, seq, t0, t1, label, type}
const alignments = [];  // {decision, word, wordAt, kind, seq, prs, dtMs, chosen}
let follow = true;
let end = 0;            // µs at the right edge when not following
let visible = false;
let geometry = null;    // the last drawing's time → x and the decisions lane, for clicks
let pending = false;

const spanUs = () => Number($("tl-span").value) * 1e6;
// The right edge when following: the latest time seen, plus a tenth of the window.
const liveEdge = () => Math.max(Date.now() * 1000, ...items.slice(-1).map((i) => i.t1)) + spanUs() / 10;

function add(e) {
  const p = e.payload || {};
  const at = e.occurred_at;
  switch (e.type) {
    case "speech.utterance":
      if (!Array.isArray(p.words)) { items.push({ lane: "speech", seq: e.seq, t0: p.start || at, t1: p.end || at, label: isHidden(p.words) ? kHidden : "[erased]" }); break; }
      for (const w of p.words) items.push({ lane: "speech", seq: e.seq, t0: w.start, t1: w.end, label: typeof w.text === "string" ? w.text : "…" });
      break;
    case "pointing.vector":
      items.push({ lane: "pointing", seq: e.seq, t0: at, t1: at + (p.duration_s || 0.3) * 1e6, label: `#${e.seq} ${p.hand || ""}` });
      break;
    case "attention.vector":
      items.push({ lane: "attention", seq: e.seq, t0: at, t1: at + (p.duration_s || 0.3) * 1e6, label: `#${e.seq}` });
      break;
    case "gesture.posture":
      items.push({ lane: "posture", seq: e.seq, t0: at, t1: at + 3e5, label: p.name });
      break;
    case "gesture.motion":
      items.push({ lane: "motion", seq: e.seq, t0: p.start_at || at, t1: p.end_at || at + 3e5, label: p.name });
      break;
    case "fusion.result":
      for (const a of p.alignment || [])
        alignments.push({ decision: e.seq, word: a.word, wordAt: a.word_at, kind: a.kind, seq: a.seq, prs: a.prs, dtMs: a.dt_ms, chosen: a.chosen });
      // falls through: a fusion.result is a decision too
    case "dialogue.prompt":
    case "command.issued":
    case "command.stop":
      items.push({ lane: "decisions", seq: e.seq, t0: at, t1: at, label: e.type === "fusion.result" ? p.outcome : e.type.split(".")[1], type: e.type });
      break;
    default:
      return false;
  }
  return true;
}

function draw() {
  pending = false;
  if (!visible) return;
  const canvas = $("timeline");
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  canvas.width = Math.round(w * dpr);
  canvas.height = Math.round(h * dpr);
  const g = canvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  const right = follow ? liveEdge() : end;
  const left = right - spanUs();
  const labelW = 80, laneH = (h - 24) / kLanes.length;
  const x = (t) => labelW + ((t - left) / (right - left)) * (w - labelW - 8);
  geometry = { x, top: kLanes.indexOf("decisions") * laneH, laneH };
  const laneY = (lane) => kLanes.indexOf(lane) * laneH;
  g.font = "12px system-ui, sans-serif";
  kLanes.forEach((lane, i) => {
    g.fillStyle = i % 2 ? "#f3f5f8" : "#fff";
    g.fillRect(0, i * laneH, w, laneH);
    g.fillStyle = "#1d2733";
    g.fillText(lane, 6, i * laneH + laneH / 2 + 4);
  });
  // time axis: a tick every span/6
  g.strokeStyle = "#c5ccd5";
  g.fillStyle = "#5b6876";
  const step = spanUs() / 6;
  for (let t = Math.ceil(left / step) * step; t <= right; t += step) {
    g.beginPath(); g.moveTo(x(t), 0); g.lineTo(x(t), h - 20); g.stroke();
    g.fillText(clock(t), x(t) - 24, h - 6);
  }
  const shown = items.filter((i) => i.t1 >= left && i.t0 <= right);
  const labelEnd = {};  // per lane: a label that would overlap the previous one is left out
  const label = (lane, text, at, y) => {
    if (!text || at <= (labelEnd[lane] ?? -Infinity)) return;
    g.fillText(text, at, y);
    labelEnd[lane] = at + g.measureText(text).width + 4;
  };
  for (const i of shown) {
    const y = laneY(i.lane);
    g.fillStyle = kColours[i.lane];
    if (i.lane === "decisions") {
      g.beginPath(); g.moveTo(x(i.t0), y + 4); g.lineTo(x(i.t0) + 5, y + laneH / 2); g.lineTo(x(i.t0), y + laneH - 4); g.lineTo(x(i.t0) - 5, y + laneH / 2); g.fill();
      label(i.lane, i.label, x(i.t0) + 7, y + laneH / 2 + 4);
    } else {
      const x0 = x(i.t0), x1 = Math.max(x(i.t1), x0 + 3);
      g.globalAlpha = 0.8; g.fillRect(x0, y + 5, x1 - x0, laneH - 10); g.globalAlpha = 1;
      g.fillStyle = "#1d2733";
      label(i.lane, i.label, x0 + 2, y + laneH / 2 + 4);
    }
  }
  // alignment: word lane at word_at → the gesture's centre
  for (const a of alignments) {
    const target = items.find((i) => i.seq === a.seq && i.lane === a.kind);
    if (!target || a.wordAt < left - spanUs() || a.wordAt > right + spanUs()) continue;
    g.strokeStyle = a.chosen ? "#b3362c" : "#9aa5b1";
    g.lineWidth = a.chosen ? 2 : 1;
    g.setLineDash(a.chosen ? [] : [4, 3]);
    g.beginPath();
    g.moveTo(x(a.wordAt), laneY("speech") + laneH - 5);
    g.lineTo(x((target.t0 + target.t1) / 2), laneY(target.lane) + 5);
    g.stroke();
  }
  g.setLineDash([]); g.lineWidth = 1;
  $("tl-range").textContent = `${clock(left)} – ${clock(right)}${follow ? " (live)" : ""}`;
  $("timeline").setAttribute("aria-label", `Timeline ${clock(left)} to ${clock(right)}: ${shown.length} items`);
}

// The decision drawn nearest (within 8 px) to a click at (px, py), if the click is on its lane.
function decisionAt(px, py) {
  if (!geometry || py < geometry.top || py > geometry.top + geometry.laneH) return null;
  let best = null, bestD = 8;
  for (const i of items) {
    if (i.lane !== "decisions") continue;
    const d = Math.abs(geometry.x(i.t0) - px);
    if (d <= bestD) { best = i; bestD = d; }
  }
  return best;
}

function redraw() {
  if (pending) return;
  pending = true;
  requestAnimationFrame(draw);
}

function renderAlignments() {
  const list = $("alignments");
  const rows = alignments.slice(-30).reverse().map((a) => el("li", { class: a.chosen ? "chosen" : "", dataset: { seq: a.seq, kind: a.kind, decision: a.decision } },
    `“${text(a.word)}” at ${clock(a.wordAt, true)} ↔ ${a.kind} #${a.seq}: PRS ${num(a.prs)}, Δt ${a.dtMs} ms${a.chosen ? ", chosen" : ""} (decision #${a.decision}) `,
    el("button", { type: "button", class: "small why", "aria-label": `explain decision ${a.decision}`, onclick: () => explain(a.decision, $("tl-explanation")) }, "why?")));
  list.replaceChildren(...(rows.length ? rows : [el("li", { class: "muted" }, "no aligned gestures yet")]));
}

function shift(by) {
  if (follow) end = liveEdge();
  follow = false;
  end += by;
  if (end >= liveEdge()) follow = true;
  $("tl-live").setAttribute("aria-pressed", String(follow));
  redraw();
}

export function init() {
  $("tl-back").addEventListener("click", () => shift(-spanUs() / 2));
  $("tl-fwd").addEventListener("click", () => shift(spanUs() / 2));
  $("tl-live").addEventListener("click", () => { follow = true; $("tl-live").setAttribute("aria-pressed", "true"); redraw(); });
  $("tl-span").addEventListener("change", redraw);
  const canvas = $("timeline");
  canvas.tabIndex = 0;
  canvas.addEventListener("keydown", (ev) => {
    if (ev.key === "ArrowLeft") shift(-spanUs() / 6);
    else if (ev.key === "ArrowRight") shift(spanUs() / 6);
  });
  canvas.addEventListener("click", (ev) => {
    const hit = decisionAt(ev.offsetX, ev.offsetY);
    if (hit) explain(hit.seq, $("tl-explanation"));
  });
  canvas.addEventListener("wheel", (ev) => { ev.preventDefault(); shift(Math.sign(ev.deltaY || ev.deltaX) * spanUs() / 10); }, { passive: false });
  window.addEventListener("resize", redraw);
  setInterval(() => { if (follow) redraw(); }, 1000);
}

export function shown() {
  visible = true;
  redraw();
}

export function onEvent(e) {
  if (!add(e)) return;
  if (items.length > 20000) items.splice(0, items.length - 20000);
  if (e.type === "fusion.result") renderAlignments();
  visible = !$("view-timeline").hidden;
  redraw();
}

export function loaded() { renderAlignments(); }
