// Audit: replay a range of the log (or an uploaded `hri export` file), follow the job, show the
// `hri verify` result of the replayed copy, and list every decision with its explanation and
// whether replay reproduced it.
import { get, request, wsUrl, readEvents } from "./api.js";
import { el, clock, fieldNode } from "./util.js";
import { explain } from "./live.js";

export const name = "audit";
// The routes this view uses (README "API"): offered only to roles that may use them all.
export const needs = ["GET /api/v1/replays", "POST /api/v1/replays", "GET /api/v1/events", "GET /api/v1/decisions/{seq}"];
const $ = (id) => document.getElementById(id);
const kDecisionTypes = "fusion.result,dialogue.prompt,command.issued,command.stop";

function showJob(job) {
  const c = job.counts;
  const pr = job.progress || {};
  $("replay-status").replaceChildren(
    el("p", { class: `replay-state ${job.state}`, dataset: { state: job.state, source: job.source || "" } },
      el("b", {}, `replay ${job.id}${job.source === "upload" ? ` (an uploaded export, ${job.upload_bytes ?? "?"} bytes)` : ""}: ${job.state}`),
      job.state === "running" ? ` — ${pr.applied ?? 0} / ${pr.total ?? "?"} events` : "",
      job.error ? el("span", { class: "bad" }, ` — ${job.error}`) : ""),
    c ? el("p", { class: "replay-counts" }, `${c.decisions} decisions: ${c.same} same, ${c.differ} differ, ${c.missing} missing, ${c.extra} extra, ${c.erased} erased — `,
      el("b", { class: c.differ + c.missing + c.extra === 0 ? "ok" : "bad" }, c.differ + c.missing + c.extra === 0 ? "replay reproduced every decision" : "replay did not reproduce every decision")) : "");
  const v = job.verify;
  if (v) {
    $("verify").replaceChildren(el("p", { class: v.ok ? "ok" : "bad", dataset: { ok: String(v.ok) } },
      el("b", {}, v.ok ? "hri verify: ok" : "hri verify: FAILED"),
      ` — ${v.events} events, seq ${v.first_seq}–${v.last_seq}, ${v.checkpoints} signed checkpoints, unsigned tail ${v.unsigned_tail}${v.key_id ? `, key ${v.key_id}` : ""}${v.problem ? ` — ${v.problem} at seq ${v.bad_seq}` : ""}`));
  }
}

async function showDecisions(job) {
  const body = $("decisions").querySelector("tbody");
  const diffs = new Map((job.result?.differences || []).map((d) => [d.seq, d]));
  let decisions = [];
  if (job.source === "live") {
    const from = job.result?.from || job.from || 1, to = job.result?.to || job.to || job.result?.last_seq;
    decisions = (await readEvents(`type=${kDecisionTypes}`, 2000, from - 1)).filter((e) => !to || e.seq <= to);
  }
  const rows = decisions.map((e) => {
    const d = diffs.get(e.seq);
    const verdict = d ? d.kind : "same";
    return el("tr", { dataset: { seq: e.seq, replay: verdict } },
      el("td", {}, e.seq), el("td", {}, clock(e.occurred_at)), el("td", {}, e.type),
      el("td", {}, fieldNode(e.payload?.summary || e.payload?.text || e.payload?.action || e.payload?.trigger || "")),
      el("td", { class: d ? "bad" : "ok" }, d ? `${d.kind}${d.fields?.length ? ` (${d.fields.join(", ")})` : ""}` : "reproduced"),
      el("td", {}, el("button", { type: "button", class: "small why", onclick: () => explain(e.seq, $("audit-explanation")) }, "explain")));
  });
  // Differences the log has no decision for (extra ones, or an upload's).
  for (const d of diffs.values()) {
    if (decisions.some((e) => e.seq === d.seq)) continue;
    rows.push(el("tr", { dataset: { seq: d.seq ?? "", replay: d.kind } }, el("td", {}, d.seq ?? "–"), el("td", {}, clock((d.recorded || d.replayed)?.occurred_at)),
      el("td", {}, d.type), el("td", {}, fieldNode((d.recorded || d.replayed)?.payload?.summary || "")), el("td", { class: "bad" }, d.kind), el("td", {}, "")));
  }
  body.replaceChildren(...(rows.length ? rows : [el("tr", {}, el("td", { colspan: 6, class: "muted" }, "no decisions in the range"))]));
}

// A range bound from local time `value` ("2026-12-18T14:05:00"): for a start (start = 1) the
// first seq whose event occurred at or after it; for an end (start = 0) the seq before that one,
// or undefined (the log's last) when no event is that late.
async function seqAt(value, start) {
  const us = new Date(value).getTime() * 1000;
  const page = await get(`/api/v1/events?from=${us}&limit=1`);
  if (!page.events.length) return start ? page.last_seq + 1 : undefined;
  return start ? page.events[0].seq : Math.max(1, page.events[0].seq - 1);
}

function follow(id) {
  let job = { id };
  const ws = new WebSocket(wsUrl(`/api/v1/replays/${encodeURIComponent(id)}/stream`));
  ws.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    if (msg.type === "state") showJob(job = msg.job);
    else if (msg.type === "progress") showJob({ ...job, state: "running", progress: msg, counts: null });
    else if (msg.type === "result") { showJob(msg.job); showDecisions(msg.job).catch((err) => $("replay-status").append(el("p", { class: "bad" }, err.message))); }
  };
  ws.onerror = () => {};
}

export function init() {
  $("replay-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const f = new FormData(ev.target);
    const file = f.get("file");
    $("verify").replaceChildren();
    try {
      let job;
      if (file && file.size) {
        job = await request("POST", "/api/v1/replays?upload=1", new Blob([await file.arrayBuffer()]));
      } else {
        const body = {};
        if (f.get("from")) body.from = Number(f.get("from"));
        if (f.get("to")) body.to = Number(f.get("to"));
        // A time range picks the seqs: the first event at or after each time (seq order follows time).
        if (!body.from && f.get("from_time")) body.from = await seqAt(f.get("from_time"), 1);
        if (!body.to && f.get("to_time")) body.to = await seqAt(f.get("to_time"), 0);
        job = await request("POST", "/api/v1/replays", body);
      }
      showJob(job);
      follow(job.id);
    } catch (err) {
      $("replay-status").replaceChildren(el("p", { class: "bad" }, `replay refused: ${err.message}`));
    }
  });
}

export async function shown() {
  if ($("replay-status").childElementCount) return;
  try {
    const list = await get("/api/v1/replays");
    const last = list.replays?.[0];
    if (last) { showJob(last); if (last.state === "done" || last.state === "failed") follow(last.id); }
  } catch { /* shown again on the next visit */ }
}
