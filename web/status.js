// Status page: health, event counts and the live stream, from the public API only.
"use strict";
const kMaxRows = 50;
let lastSeq = 0;

async function refresh() {
  const pill = document.getElementById("health");
  try {
    const h = await (await fetch("/api/v1/health")).json();
    pill.textContent = `${h.status} · v${h.version} · ${h.last_seq} events`;
    pill.className = "pill ok";
    const p = await (await fetch("/api/v1/projections/event_counts")).json();
    const body = document.querySelector("#counts tbody");
    body.replaceChildren(...Object.entries(p.state.by_type).map(([type, n]) => row([type, n])));
  } catch (e) {
    pill.textContent = "server unreachable";
    pill.className = "pill bad";
  }
}

function row(cells) {
  const tr = document.createElement("tr");
  for (const c of cells) {
    const td = document.createElement("td");
    td.textContent = String(c);
    tr.appendChild(td);
  }
  return tr;
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const after = Math.max(0, lastSeq);
  const ws = new WebSocket(`${scheme}://${location.host}/api/v1/stream?after=${after}`);
  ws.onmessage = (m) => {
    const e = JSON.parse(m.data);
    lastSeq = e.seq;
    const body = document.querySelector("#live tbody");
    body.prepend(row([e.seq, e.type, e.mode, e.source, new Date(e.occurred_at / 1000).toISOString()]));
    while (body.children.length > kMaxRows) body.lastChild.remove();
  };
  ws.onclose = () => setTimeout(connect, 2000);
}

fetch("/api/v1/health").then((r) => r.json()).then((h) => {
  lastSeq = Math.max(0, h.last_seq - kMaxRows);
  connect();
}).catch(() => setTimeout(connect, 2000));
refresh();
setInterval(refresh, 3000);
