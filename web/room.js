// Room: a top-down map (room metres, x right, y up) of the objects (type and colour), the places,
// the people, the robot, and the latest pointing ray and attention direction.
import { get } from "./api.js";
import { el, svg, num, debounce } from "./util.js";

export const name = "room";
// The routes this view uses (README "API"): offered only to roles that may use them all.
export const needs = ["GET /api/v1/stream", "GET /api/v1/objects", "GET /api/v1/places"];
const $ = (id) => document.getElementById(id);
const state = { objects: [], places: [], people: new Map(), robot: null, pointing: null, attention: null };
const kRay = 4;  // metres drawn along a ray

const colourOf = (c) => (CSS.supports("color", c || "") ? c : "#8a96a3");

const refreshWorld = debounce(async () => {
  try {
    const [o, p] = await Promise.all([get("/api/v1/objects"), get("/api/v1/places")]);
    state.objects = o.objects || [];
    state.places = p.places || [];
  } catch (err) {
    $("room-legend").replaceChildren(el("li", { class: "bad" }, err.message));
  }
  draw();
}, 300);

function ray(v, colour, label) {
  if (!v?.origin || !v?.direction) return null;
  const { origin: o, direction: d } = v;
  const n = Math.hypot(d.x, d.y) || 1;
  return svg("g", { class: "ray" },
    svg("line", { x1: o.x, y1: -o.y, x2: o.x + (d.x / n) * kRay, y2: -(o.y + (d.y / n) * kRay), stroke: colour, "stroke-width": 0.04, "stroke-dasharray": "0.15 0.08" }),
    svg("title", {}, label));
}

function draw() {
  const room = $("room");
  const pts = [[0, 0]];
  for (const o of state.objects) pts.push([o.position.x, o.position.y]);
  for (const p of state.places) pts.push([p.x, p.y]);
  for (const p of state.people.values()) pts.push([p.x, p.y]);
  if (state.robot) pts.push([state.robot.x, state.robot.y]);
  const xs = pts.map((p) => p[0]), ys = pts.map((p) => -p[1]);
  const x0 = Math.min(...xs) - 1, y0 = Math.min(...ys) - 1;
  const w = Math.max(4, Math.max(...xs) + 1 - x0), h = Math.max(3, Math.max(...ys) + 1 - y0);
  room.setAttribute("viewBox", `${x0} ${y0} ${w} ${h}`);
  const grid = [];
  for (let gx = Math.ceil(x0); gx < x0 + w; ++gx) grid.push(svg("line", { x1: gx, y1: y0, x2: gx, y2: y0 + h, class: "grid" }));
  for (let gy = Math.ceil(y0); gy < y0 + h; ++gy) grid.push(svg("line", { x1: x0, y1: gy, x2: x0 + w, y2: gy, class: "grid" }));
  const nodes = [...grid];
  for (const p of state.places)
    nodes.push(svg("g", { class: "place" }, svg("rect", { x: p.x - 0.3, y: -p.y - 0.3, width: 0.6, height: 0.6 }),
      svg("text", { x: p.x, y: -p.y + 0.5 }, p.name)));
  for (const o of state.objects) {
    const s = o.size || { x: 0.12, y: 0.12 };
    nodes.push(svg("g", { class: "object" },
      svg("rect", { x: o.position.x - Math.max(s.x, 0.12) / 2, y: -o.position.y - Math.max(s.y, 0.12) / 2, width: Math.max(s.x, 0.12), height: Math.max(s.y, 0.12), fill: colourOf(o.colour) }),
      svg("text", { x: o.position.x, y: -o.position.y - 0.15 }, o.object_id), svg("title", {}, `${o.object_id}: ${o.colour || ""} ${o.type}`)));
  }
  if (state.robot) {
    const { x, y, yaw_deg: yaw = 0 } = state.robot;
    nodes.push(svg("g", { class: "robot", transform: `translate(${x} ${-y}) rotate(${-yaw})` },
      svg("circle", { r: 0.25 }), svg("line", { x1: 0, y1: 0, x2: 0.4, y2: 0 }), svg("title", {}, "robot")));
  }
  for (const [id, p] of state.people)
    nodes.push(svg("g", { class: "person" }, svg("circle", { cx: p.x, cy: -p.y, r: 0.2 }), svg("text", { x: p.x, y: -p.y + 0.45 }, id)));
  const r1 = ray(state.pointing, "#c0571b", "pointing");
  const r2 = ray(state.attention, "#7a4fb0", "attention");
  if (r1) nodes.push(r1);
  if (r2) nodes.push(r2);
  room.replaceChildren(...nodes);
  $("room-legend").replaceChildren(
    ...state.objects.map((o) => el("li", { class: "object", dataset: { id: o.object_id } }, `${o.object_id}: ${o.colour || ""} ${o.type} at (${num(o.position.x)}, ${num(o.position.y)})${o.place ? ` on ${o.place}` : ""}`)),
    ...state.places.map((p) => el("li", { class: "place" }, `place ${p.name} at (${num(p.x)}, ${num(p.y)})`)),
    ...[...state.people].map(([id, p]) => el("li", { class: "person" }, `person ${id} at (${num(p.x)}, ${num(p.y)})`)),
    state.robot ? el("li", {}, `robot at (${num(state.robot.x)}, ${num(state.robot.y)}), heading ${num(state.robot.yaw_deg || 0, 0)}°`) : el("li", { class: "muted" }, "robot pose unknown"),
    state.pointing ? el("li", {}, `pointing ray from ${state.pointing.person_id || "?"} (orange)`) : "",
    state.attention ? el("li", {}, `attention of ${state.attention.person_id || "?"} (purple)`) : "");
}

const redraw = debounce(draw, 200);

export function init() { refreshWorld(); }

export function onEvent(e) {
  const p = e.payload || {};
  if (e.type.startsWith("object.") || e.type.startsWith("place.")) return refreshWorld();
  if (e.type === "person.appeared" && p.position) state.people.set(p.person_id, p.position);
  else if (e.type === "person.left") state.people.delete(p.person_id);
  else if (e.type === "robot.pose") state.robot = p;
  else if (e.type === "pointing.vector") state.pointing = p;
  else if (e.type === "attention.vector") state.attention = p;
  else return;
  redraw();
}
