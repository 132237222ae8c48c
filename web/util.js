// Small DOM and formatting helpers shared by the dashboard's views.

// el("li", {class: "x", onclick: f}, "text", child…): an element with attributes and children.
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(e.dataset, v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children.flat()) {
    if (c === undefined || c === null || c === false) continue;
    e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return e;
}

export const svgNs = "http://www.w3.org/2000/svg";
export function svg(tag, attrs = {}, ...children) {
  const e = document.createElementNS(svgNs, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null) e.setAttribute(k, String(v));
  for (const c of children.flat()) if (c !== undefined && c !== null) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

// µs since the epoch → "14:03:07" (local time); with ms → "14:03:07.250".
export function clock(us, ms = false) {
  if (!us) return "–";
  const d = new Date(us / 1000);
  const t = d.toLocaleTimeString([], { hour12: false });
  return ms ? `${t}.${String(d.getMilliseconds()).padStart(3, "0")}` : t;
}

export function dateTime(us) {
  return us ? new Date(us / 1000).toLocaleString([], { hour12: false }) : "–";
}

export const pct = (x) => (typeof x === "number" ? `${Math.round(x * 100)}%` : "–");
export const num = (x, d = 2) => (typeof x === "number" ? x.toFixed(d) : "–");

// A personal field erased by `DELETE /users/{id}` reads {"$erased": true}; one the signed-in
// role may not read (an auditor, unless `auditor_sees_personal`) reads {"$hidden": true}.
export const isErased = (v) => v && typeof v === "object" && v.$erased === true;
export const isHidden = (v) => v && typeof v === "object" && v.$hidden === true;
export const kHidden = "[hidden]";
export const text = (v) => (isErased(v) ? "[erased]" : isHidden(v) ? kHidden : v ?? "");
// text() as a DOM node: a hidden field becomes a marked span saying why.
export const fieldNode = (v) => (isHidden(v)
  ? el("span", { class: "personal-hidden", title: "a personal field your role may not read" }, kHidden)
  : String(text(v)));

// Calls fn at most once per `ms`, trailing (for refetches triggered by bursts of events).
export function debounce(fn, ms) {
  let timer = null;
  return (...args) => {
    if (timer) return;
    timer = setTimeout(() => { timer = null; fn(...args); }, ms);
  };
}
