// Tokens (admin): every access token with its role and last use, a new one with a role (its
// secret shown once), and revocation (a second click confirms). README "Access".
import { get, post, request } from "./api.js";
import { el, dateTime } from "./util.js";

export const name = "tokens";
export const needs = ["GET /api/v1/tokens", "POST /api/v1/tokens", "DELETE /api/v1/tokens/{id}"];
const $ = (id) => document.getElementById(id);
let self = null;  // the signed-in token (GET /api/v1/tokens/self)

const msToUs = (ms) => (ms ? ms * 1000 : 0);

function revokeButton(t) {
  const button = el("button", { type: "button", class: "small danger revoke", dataset: { id: t.id },
    "aria-label": `revoke ${t.name} (${t.id})` }, "Revoke");
  button.addEventListener("click", async () => {
    if (!button.dataset.armed) {  // the first click asks, the second revokes
      button.dataset.armed = "true";
      button.textContent = t.id === self?.id ? "Revoke your own token? (signs you out)" : `Really revoke ${t.name}?`;
      return;
    }
    button.disabled = true;
    try {
      await request("DELETE", `/api/v1/tokens/${encodeURIComponent(t.id)}`);
      await refresh();
    } catch (err) {
      $("token-made").replaceChildren(el("p", { class: "bad" }, `revoke failed: ${err.message}`));
    }
  });
  return button;
}

async function refresh() {
  const body = $("token-list").querySelector("tbody");
  try {
    const list = (await get("/api/v1/tokens")).tokens || [];
    body.replaceChildren(...list.map((t) => el("tr", { dataset: { id: t.id, role: t.role, revoked: String(t.revoked) } },
      el("td", {}, el("code", {}, t.id)), el("td", {}, t.name, t.id === self?.id ? " (you)" : ""), el("td", {}, t.role),
      el("td", {}, dateTime(msToUs(t.created_ms))), el("td", { class: "last-use" }, t.last_used_ms ? dateTime(msToUs(t.last_used_ms)) : "never"),
      el("td", { class: t.revoked ? "revoked" : "ok" }, t.revoked ? "revoked" : "valid"),
      el("td", {}, t.revoked ? "" : revokeButton(t)))));
  } catch (err) {
    body.replaceChildren(el("tr", {}, el("td", { colspan: 7, class: "bad" }, err.message)));
  }
}

export function init(ctx) {
  self = ctx.self;
  $("token-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const f = new FormData(ev.target);
    try {
      const made = await post("/api/v1/tokens", { name: f.get("name").trim(), role: f.get("role") });
      $("token-made").replaceChildren(el("p", { class: "ok", dataset: { id: made.id } },
        `${made.name} (${made.role}, ${made.id}): `, el("code", { class: "secret" }, made.token),
        " — copy it now: the server keeps only its hash and never shows it again."));
      ev.target.reset();
      await refresh();
    } catch (err) {
      $("token-made").replaceChildren(el("p", { class: "bad" }, `not created: ${err.message}`));
    }
  });
}

export function shown() { refresh(); }
