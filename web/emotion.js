// Emotion: each person's estimated emotional state over time (the `emotion.estimate` events of the
// log: one line per label score, the decided label as a band) and the `alert.raised` events.
import { el, svg, clock, num, text, debounce } from "./util.js";

export const name = "emotion";
// The routes this view uses or whose data it shows (README "API"; the estimates come from the
// event stream, but emotional states are the emotion route's to give): offered only to roles
// that may use them all.
export const needs = ["GET /api/v1/stream", "GET /api/v1/emotions"];
const $ = (id) => document.getElementById(id);
const kLabelColours = { angry: "#b3362c", sad: "#2f6db3", happy: "#2e7d4f", neutral: "#8a96a3", surprised: "#a08300", fear: "#7a4fb0" };
const colour = (l) => kLabelColours[l] || "#5b6876";
const estimates = new Map();  // person_id → [{at, label, scores}]
const raised = [];

function plot(person, list) {
  const W = 800, H = 160, pad = 30;
  const t0 = list[0].at, t1 = Math.max(list[list.length - 1].at, t0 + 1e6);
  const x = (t) => pad + ((t - t0) / (t1 - t0)) * (W - pad - 10);
  const y = (s) => 10 + (1 - s) * (H - 50);
  const labels = [...new Set(list.flatMap((e) => Object.keys(e.scores || {})))];
  const lines = labels.map((l) => svg("polyline", { fill: "none", stroke: colour(l), "stroke-width": 2,
    points: list.filter((e) => typeof e.scores?.[l] === "number").map((e) => `${x(e.at).toFixed(1)},${y(e.scores[l]).toFixed(1)}`).join(" ") },
  svg("title", {}, l)));
  const dots = list.flatMap((e) => Object.entries(e.scores || {}).map(([l, v]) =>
    svg("circle", { cx: x(e.at).toFixed(1), cy: y(v).toFixed(1), r: 3, fill: colour(l) }, svg("title", {}, `${clock(e.at)} ${l} ${num(v)}`))));
  const bands = list.map((e, i) => svg("rect", { x: x(e.at), y: H - 34, width: Math.max(2, x(list[i + 1]?.at ?? t1) - x(e.at)), height: 10, fill: colour(e.label) },
    svg("title", {}, `${clock(e.at)} ${e.label}`)));
  const alertMarks = raised.filter((a) => a.person === person).map((a) => svg("line", { x1: x(a.at), x2: x(a.at), y1: 0, y2: H - 20, stroke: "#b3362c", "stroke-dasharray": "3 2" }, svg("title", {}, `alert: ${a.label}`)));
  const last = list[list.length - 1];
  return el("figure", { class: "emotion", dataset: { person } },
    el("figcaption", {}, `${person}: now ${text(last.label)} (${clock(last.at)}), ${list.length} estimates`),
    svg("svg", { viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": `emotion of ${person} over time` },
      svg("line", { x1: pad, x2: W - 10, y1: y(0), y2: y(0), class: "axis" }),
      svg("text", { x: 2, y: y(1) + 4, class: "tick" }, "1"), svg("text", { x: 2, y: y(0) + 4, class: "tick" }, "0"),
      lines, dots, bands, alertMarks,
      svg("text", { x: pad, y: H - 6, class: "tick" }, clock(t0)), svg("text", { x: W - 70, y: H - 6, class: "tick" }, clock(t1))),
    el("p", { class: "legend" }, labels.map((l) => el("span", { style: `color: ${colour(l)}` }, `■ ${l} `))));
}

const render = debounce(() => {
  const figs = [...estimates].map(([person, list]) => plot(person, list));
  $("emotion-plots").replaceChildren(...(figs.length ? figs : [el("p", { class: "muted" }, "no emotion.estimate events in the log (no emotion model loaded?)")]));
  $("emotion-alerts").replaceChildren(...(raised.length
    ? raised.slice().reverse().map((a) => el("li", { class: "bad" }, `${clock(a.at)} ${a.person}: ${text(a.label)} for ${num(a.duration, 0)} s (threshold ${num(a.threshold, 0)} s)`))
    : [el("li", { class: "muted" }, "no alerts")]));
}, 300);

export function onEvent(e) {
  const p = e.payload || {};
  if (e.type === "emotion.estimate") {
    const key = p.person_id || e.user_id || "?";
    if (!estimates.has(key)) estimates.set(key, []);
    const list = estimates.get(key);
    list.push({ at: e.occurred_at, label: p.label, scores: p.scores });
    if (list.length > 2000) list.shift();
  } else if (e.type === "alert.raised") {
    raised.push({ at: e.occurred_at, person: p.person_id, label: p.label, duration: p.duration_s, threshold: p.threshold_s });
  } else return;
  render();
}

export function loaded() { render(); }
