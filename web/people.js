// People: profiles, enrolment, the word map, the pointing-preference tables as heat maps,
// self-defined postures and gestures, and erasure (typed confirmation).
import { get, post, request } from "./api.js";
import { el, dateTime, num, text, debounce } from "./util.js";

export const name = "people";
// The routes this view uses (README "API"): offered only to roles that may use them all; the
// enrolment form and the erase button only when the role may POST and DELETE them.
export const needs = ["GET /api/v1/users", "GET /api/v1/users/{id}"];
let may = () => false;  // ctx.may, from init()
const $ = (id) => document.getElementById(id);
let selected = "";

const refreshList = debounce(async () => {
  try {
    const u = await get("/api/v1/users");
    const rows = (u.users || []).map((p) => el("li", {},
      el("button", { type: "button", class: "link", dataset: { user: p.user_id }, "aria-pressed": String(p.user_id === selected),
        onclick: () => showProfile(p.user_id) },
        `${text(p.name)} (${p.user_id})`), p.present_as?.length ? el("span", { class: "pill ok" }, "here") : ""));
    const erased = (u.erased || []).map((p) => el("li", { class: "muted" }, `${p.user_id}: erased ${dateTime(p.erased_at)}`));
    $("people-list").replaceChildren(...(rows.length ? rows : [el("li", { class: "muted" }, "nobody enrolled")]), ...erased);
  } catch (err) {
    $("people-list").replaceChildren(el("li", { class: "bad" }, err.message));
  }
}, 300);

// One heat map per method: rows height (low/medium/high), columns distance (near/middle/far).
function heatMaps(cells) {
  if (!cells?.length) return el("p", { class: "muted" }, "no pointing preferences learned yet (the generic ones apply)");
  const max = Math.max(1, ...cells.map((c) => c.correct));
  const heights = ["high", "medium", "low"], distances = ["near", "middle", "far"];
  const cell = (method, h, d) => {
    const n = cells.find((c) => c.method === method && c.height === h && c.distance === d)?.correct || 0;
    const f = n / max;
    return el("td", { style: `background: rgba(46,125,79,${f.toFixed(2)}); color: ${f > 0.55 ? "#fff" : "#1d2733"}` }, String(n));
  };
  const table = (method) => el("table", { class: "heat", "aria-label": `pointing preference ${method}` },
    el("caption", {}, method.replace("_", "–")),
    el("tr", {}, el("th", {}, "height ↓ distance →"), distances.map((d) => el("th", { scope: "col" }, d))),
    heights.map((h) => el("tr", {}, el("th", { scope: "row" }, h), distances.map((d) => cell(method, h, d)))));
  return el("div", { class: "heatmaps" }, ["eye_hand", "forearm"].map(table));
}

function items(list, label) {
  if (!list?.length) return el("p", { class: "muted" }, `no ${label}`);
  return el("ul", { class: "plain" }, list.map((i) => el("li", {}, `${i.name}${i.variant ? ` (${i.variant})` : ""} — taught from ${i.taught_from || "?"}, ${dateTime(i.at)}`)));
}

async function showProfile(id) {
  selected = id;
  refreshList();
  const box = $("profile");
  try {
    const p = await get(`/api/v1/users/${encodeURIComponent(id)}`);
    const words = p.word_map || [];
    box.replaceChildren(
      el("h2", {}, `${text(p.name)} `, el("small", {}, p.user_id)),
      el("p", {}, `height ${num(p.height_m)} m · enrolled ${dateTime(p.enrolled_at)} via ${p.enrolled_via || "?"} · last seen ${dateTime(p.last_seen)} · ${p.faces?.length || 0} faces`),
      el("p", {}, `consent by ${p.consent?.given_by || "?"}: keeps ${(p.consent?.keeps || []).join(", ")}`),
      p.notes ? el("p", { class: "notes" }, `notes: ${text(p.notes)}`) : "",
      may("PATCH /api/v1/users/{id}") ? editForm(p) : "",
      el("h3", {}, "Word map"),
      words.length ? el("table", { class: "wordmap" }, el("tr", {}, el("th", {}, "heard"), el("th", {}, "means"), el("th", {}, "count")),
        words.map((w) => el("tr", {}, el("td", {}, text(w.heard)), el("td", {}, text(w.intended)), el("td", {}, `${w.count ?? ""}${w.of ? ` / ${w.of}` : ""}`))))
        : el("p", { class: "muted" }, "no word-map entries"),
      el("h3", {}, "Pointing preferences"), heatMaps(p.pointing),
      el("h3", {}, "Own hand postures"), items(p.postures, "postures taught"),
      el("h3", {}, "Own motion gestures"), items(p.gestures, "gestures taught"),
      el("h3", {}, "Erase"),
      el("p", {}, "Erasure destroys this person's keys: their name, faces and words become unreadable for good."),
      may("DELETE /api/v1/users/{id}")
        ? el("button", { type: "button", class: "danger", onclick: () => erase(p) }, `Erase ${text(p.name)}…`)
        : el("p", { class: "muted erase-refused" }, "Erasure is for an admin: your role may not erase a person."));
  } catch (err) {
    box.replaceChildren(el("p", { class: "bad" }, `${id}: ${err.message}`));
  }
}

// Edit the profile's name, height and notes (PATCH: the fields left alone stay).
function editForm(p) {
  const value = (v) => (typeof v === "string" || typeof v === "number" ? String(v) : "");
  const form = el("form", { class: "edit-profile toolbar", "aria-label": `edit ${p.user_id}` },
    el("label", {}, "Name ", el("input", { name: "name", value: value(p.name), maxlength: 128 })),
    el("label", {}, "Height (m) ", el("input", { name: "height_m", type: "number", step: "0.01", min: "0.5", max: "2.5", value: value(p.height_m) })),
    el("label", {}, "Notes ", el("input", { name: "notes", value: value(p.notes), maxlength: 1000 })),
    el("button", { type: "submit" }, "Save"), el("span", { class: "edit-result", role: "status" }));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const f = new FormData(form);
    const body = {};
    for (const k of ["name", "notes"]) if (f.get(k) !== value(p[k])) body[k] = f.get(k);
    if (f.get("height_m") !== value(p.height_m) && f.get("height_m")) body.height_m = Number(f.get("height_m"));
    if (!Object.keys(body).length) return;
    try {
      await request("PATCH", `/api/v1/users/${encodeURIComponent(p.user_id)}`, body);
      await showProfile(p.user_id);
    } catch (err) {
      form.querySelector(".edit-result").textContent = `not saved: ${err.message}`;
    }
  });
  return form;
}

function erase(p) {
  const dialog = $("confirm-dialog");
  const word = typeof p.name === "string" ? p.name : p.user_id;
  $("confirm-text").textContent = `Erase ${word} (${p.user_id})? This cannot be undone.`;
  $("confirm-word").textContent = word;
  $("confirm-input").value = "";
  $("confirm-ok").disabled = true;
  $("confirm-input").oninput = () => { $("confirm-ok").disabled = $("confirm-input").value !== word; };
  dialog.onclose = async () => {
    if (dialog.returnValue !== "ok") return;
    try {
      const r = await request("DELETE", `/api/v1/users/${encodeURIComponent(p.user_id)}`);
      $("profile").replaceChildren(el("p", {}, `${p.user_id} erased (seq ${r.seq}, ${r.keys_destroyed} keys destroyed)`));
    } catch (err) {
      $("profile").append(el("p", { class: "bad" }, `erase failed: ${err.message}`));
    }
    refreshList();
  };
  dialog.showModal();
}

export function init(ctx) {
  may = (route) => ctx.may(route);
  const enrol = may("POST /api/v1/users");
  $("enrol").hidden = !enrol;
  $("enrol-heading").hidden = !enrol;
  $("enrol").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const f = new FormData(ev.target);
    const body = { name: f.get("name"), consent: { given_by: f.get("given_by"), keeps: f.getAll("keeps") } };
    if (f.get("height_m")) body.height_m = Number(f.get("height_m"));
    if (f.get("user_id")) body.user_id = f.get("user_id").trim();
    try {
      const r = await post("/api/v1/users", body);
      $("enrol-result").textContent = `enrolled as ${r.user_id}`;
      ev.target.reset();
      showProfile(r.user_id);
    } catch (err) {
      $("enrol-result").textContent = `not enrolled: ${err.message}`;
    }
  });
  refreshList();
}

export function onEvent(e) {
  if (e.type.startsWith("user.") || e.type.startsWith("profile.")) {
    refreshList();
    if (!selected || e.user_id !== selected) return;
    if (e.type === "user.erased") selected = "";  // the profile is gone (404 from now on)
    else if (!$("view-people").hidden) showProfile(selected);
  }
}
