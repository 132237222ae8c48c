// End-to-end tests of the caregiver dashboard (web/) in Debian's headless chromium, driven by
// playwright-core: starts `hri serve --port 0 --source none` on a fresh log with access control
// on, reads the admin token the server writes (`<db>.admin-token`), makes caregiver and auditor
// tokens through the API, posts a scripted scenario through the public API (a person enrolled and
// identified, "pick up the cup" with two cups, a pointing that answers the question, "yes"), and
// asserts in the DOM what each role must see and may do. Fails on any console error but the
// 401/403s it provokes on purpose. Screenshots go to --out (artefacts, not assertions).
//
//   node tests/web/run.mjs --hri build/server/hri [--out build/web-artifacts]
// Exit 0 all passed, 1 a failure, 77 skipped (no chromium / no node modules could be installed).
import { spawn, spawnSync } from "node:child_process";
import { existsSync, mkdtempSync, mkdirSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, "../..");
const arg = (name, def) => { const i = process.argv.indexOf(name); return i > 0 ? process.argv[i + 1] : def; };
const hriBin = path.resolve(arg("--hri", path.join(root, "build/server/hri")));
const outDir = path.resolve(arg("--out", path.join(root, "build/web-artifacts")));
const chromiumBin = arg("--chromium", "/usr/bin/chromium");
// How long a DOM assertion waits (the suite may run beside heavy builds).
const kWaitMs = 20000;
const kFlags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync"];

function skip(why) { console.log(`SKIP: ${why}`); process.exit(77); }

// playwright-core from the lock file (npm ci), unless the installed one already matches it.
function ensureModules() {
  const lock = JSON.parse(readFileSync(path.join(here, "package-lock.json"), "utf8"));
  const want = lock.packages["node_modules/playwright-core"].version;
  const have = path.join(here, "node_modules/playwright-core/package.json");
  if (existsSync(have) && JSON.parse(readFileSync(have, "utf8")).version === want) return;
  const r = spawnSync("npm", ["ci", "--no-audit", "--no-fund"], { cwd: here, stdio: "inherit" });
  if (r.status !== 0) skip("npm ci failed: playwright-core is not installed");
}

// `hri serve` on a free port; resolves with {port, proc, output}.
function startServer(db, port = 0) {
  return new Promise((resolve, reject) => {
    // Access control on (the default): every page signs in with a token.
    const proc = spawn(hriBin, ["serve", "--db", db, "--port", String(port), "--source", "none", "--web-root", path.join(root, "web")],
      { stdio: ["ignore", "pipe", "pipe"] });
    let output = "";
    const timer = setTimeout(() => reject(new Error(`hri serve did not listen within 30 s:\n${output}`)), 30000);
    const onData = (d) => {
      output += d;
      const m = output.match(/listening on http:\/\/[^:\s]+:(\d+)/);
      if (m) { clearTimeout(timer); resolve({ port: Number(m[1]), proc, output: () => output }); }
    };
    proc.stdout.on("data", onData);
    proc.stderr.on("data", onData);
    proc.on("exit", (code) => { clearTimeout(timer); reject(new Error(`hri serve exited ${code}:\n${output}`)); });
  });
}

const results = [];
async function check(name, fn) {
  try {
    await fn();
    results.push([name, null]);
    console.log(`ok - ${name}`);
  } catch (err) {
    results.push([name, err]);
    console.log(`not ok - ${name}\n  ${String(err?.stack || err).split("\n").slice(0, 4).join("\n  ")}`);
  }
}
function assert(cond, message) { if (!cond) throw new Error(message); }

async function main() {
  if (!existsSync(hriBin)) skip(`no hri binary at ${hriBin}`);
  if (!existsSync(chromiumBin)) skip(`no chromium at ${chromiumBin} (scripts/install-deps.sh installs it)`);
  ensureModules();
  const { chromium } = await import("playwright-core");
  mkdirSync(outDir, { recursive: true });
  const tmp = mkdtempSync(path.join(tmpdir(), "hri-web-"));
  let server = await startServer(path.join(tmp, "hri.db"));
  const base = `http://127.0.0.1:${server.port}`;
  const adminToken = readFileSync(path.join(tmp, "hri.db.admin-token"), "utf8").trim();
  // A request with `token` (the admin's by default); throws on a non-2xx answer.
  const call = async (token, method, route, body) => {
    const headers = { Authorization: `Bearer ${token}` };
    if (body) headers["Content-Type"] = "application/json";
    const r = await fetch(base + route, { method, headers, body: body ? JSON.stringify(body) : undefined });
    const j = await r.json().catch(() => null);
    if (!r.ok) throw Object.assign(new Error(`${method} ${route}: ${r.status} ${JSON.stringify(j)}`), { status: r.status });
    return j;
  };
  const api = (method, route, body) => call(adminToken, method, route, body);
  const admin = await api("GET", "/api/v1/tokens/self");
  const carer = await api("POST", "/api/v1/tokens", { name: "carer-jo", role: "caregiver" });
  const auditor = await api("POST", "/api/v1/tokens", { name: "auditor-al", role: "auditor" });
  const event = (type, at, payload) => ({ type, occurred_at: at, source: "web-test", session: "web-test", payload });
  const postEvent = async (e) => (await api("POST", "/api/v1/events", e)).seqs[0];
  const nowUs = () => Date.now() * 1000;
  const waitEvent = async (type, pred = () => true, ms = 15000) => {
    const until = Date.now() + ms;
    while (Date.now() < until) {
      const page = await api("GET", `/api/v1/events?type=${type}&limit=1000`);
      const hit = page.events.find(pred);
      if (hit) return hit;
      await new Promise((r) => setTimeout(r, 100));
    }
    throw new Error(`no ${type} within ${ms} ms`);
  };

  // Console errors the server's current API makes unavoidable, each allowed only while a probe
  // shows the server lacks the feature (the Safety issue adds both): a browser logs every
  // refused request and WebSocket handshake as a console error.
  // Each console error is "<page>: <text> (<url>)"; `allowed` holds the exact ones a check
  // provokes on purpose (a browser logs every refused request as a console error).
  const allowed = [];
  const escapeRe = (x) => x.replace(/[.*+?^${}()|[\]\\/]/g, "\\$&");
  const refusal = (who, status, route) => new RegExp(`^${escapeRe(`${who}: Failed to load resource: the server responded with a status of ${status} (${status === 401 ? "Unauthorized" : "Forbidden"}) (${base}${route})`)}$`);
  const probe = await fetch(`${base}/api/v1/commands/cancel`, { method: "POST", headers: { "Content-Type": "application/json", Authorization: `Bearer ${adminToken}` }, body: JSON.stringify({ by: "web-test:probe" }) });
  const hasCancel = probe.status !== 404 && probe.status !== 405;
  if (!hasCancel) allowed.push(/Failed to load resource: .*status of 40[45].*\/api\/v1\/commands\/cancel/);
  if (!hasCancel) console.log("NOTE: the server has no POST /api/v1/commands/cancel yet: Cancel is checked for its quiet refusal");
  const consoleErrors = [];
  const profile = path.join(tmp, "chromium-profile");
  const browser = await chromium.launchPersistentContext(profile, {
    executablePath: chromiumBin, headless: true, args: kFlags, viewport: { width: 1280, height: 800 },
  });
  // Pages of one context: each tab has its own sessionStorage, so its own sign-in.
  const watch = (p, who) => {
    p.on("console", (m) => { if (m.type() === "error") consoleErrors.push(`${who}: ${m.text()} (${m.location()?.url || ""})`); });
    p.on("pageerror", (e) => consoleErrors.push(`${who}: page error: ${e.message}`));
    if (process.env.HRI_WEB_DEBUG) p.on("console", (m) => console.log(`${who} console.${m.type()}: ${m.text()}`));
    return p;
  };
  const page = watch(browser.pages()[0] || await browser.newPage(), "admin");
  const shotOf = (p, name) => p.screenshot({ path: path.join(outDir, `${name}.png`), fullPage: true });
  const shot = (name) => shotOf(page, name);
  const tabOf = async (p, name) => { await p.click(`#tab-${name}`); await p.waitForSelector(`#view-${name}:not([hidden])`); };
  const tab = (name) => tabOf(page, name);
  const signIn = async (p, who, token) => {
    await p.goto(base + "/");
    await p.waitForSelector("body[data-ready=true]");
    await p.fill("#who", who);
    await p.fill("#token", token);
    await Promise.all([p.waitForNavigation(), p.click("#signin button[type=submit]")]);  // the form reloads the page
    await p.waitForSelector("body[data-ready=true]");
  };
  const visibleTabs = (p) => p.$$eval('[role="tab"]', (t) => t.filter((x) => !x.hidden).map((x) => x.id.slice(4)));

  try {
    // The main flow: an admin (every view); Stop records the name as who pressed it.
    await signIn(page, "admin-ada", adminToken);

    // The scenario: two cups, Anna enrolled and identified as p1, "pick up the cup".
    const t0 = nowUs();
    for (const [id, y, colour] of [["cup1", 0.5, "red"], ["cup2", -0.5, "blue"]])
      await api("POST", "/api/v1/objects", { object_id: id, type: "cup", colour, position: { x: 1.0, y, z: 0.72 } });
    const anna = await api("POST", "/api/v1/users", { name: "Anna", consent: { given_by: "self", keeps: ["name", "face_templates", "transcripts"] }, height_m: 1.62 });
    await postEvent(event("person.appeared", t0 - 4e6, { person_id: "p1", face_id: "f1", position: { x: 2.3, y: 0.0, z: 1.6 }, height_m: 1.62 }));
    await postEvent(event("user.identified", t0 - 4e6, { person_id: "p1", face_id: "f1", user_id: anna.user_id, status: "identified", method: "api", score: 0.93 }));

    await check("the person appears, identified, on the live view", async () => {
      await page.waitForFunction(() => /Anna .*93% sure/.test(document.querySelector("#present")?.textContent || ""), null, { timeout: kWaitMs });
    });

    const words = (start, list) => list.map((text, i) => ({ text, confidence: 0.9, start: start + i * 300000, end: start + i * 300000 + 280000 }));
    const said = nowUs() - 1500000;
    // Anna's word map hears her "cap" as "cup".
    await postEvent({ ...event("profile.word_map", said - 1e6, { op: "set", heard: "cap", intended: "cup", count: 3, of: 3, trained_from: "api" }), user_id: anna.user_id });
    await postEvent(event("speech.utterance", said, { words: words(said, ["pick", "up", "the", "cap"]), start: said, end: said + 1200000, source: "external", person_id: "p1" }));
    const ask = await waitEvent("dialogue.prompt");

    await check("the transcript shows what the person said and the robot's question", async () => {
      await page.waitForFunction((q) => [...document.querySelectorAll("#transcript li.question")].some((li) => li.textContent.includes(q)), ask.payload.text, { timeout: kWaitMs });
      const said = await page.textContent("#transcript");
      assert(said.includes("“pick up the cap”"), `the transcript lacks the utterance: ${said}`);
      const mapped = await page.$$eval("#transcript mark.mapped", (m) => m.map((x) => x.textContent.trim()));
      assert(mapped.includes("cap→cup"), `the word the word map changed is not marked: ${mapped}`);
      assert(ask.payload.text === "Which cup do you want me to pick up?", `unexpected question ${ask.payload.text}`);
    });

    // Point at cup1 from the eyes at (2.3, 0, 1.6), then "yes".
    const [dx, dy, dz] = [1.0 - 2.3, 0.5, 0.77 - 1.6];
    const n = Math.hypot(dx, dy, dz);
    const pointed = nowUs();
    const pointingSeq = await postEvent(event("pointing.vector", pointed, { person_id: "p1", method: "eye_hand", hand: "right",
      origin: { x: 1.95, y: 0.13, z: 1.38 }, eye: { x: 2.3, y: 0.0, z: 1.6 }, direction: { x: dx / n, y: dy / n, z: dz / n },
      duration_s: 1.2, quality: 0.9, output_at: pointed + 1200000 }));
    await waitEvent("robot.say", (e) => e.payload.text.startsWith("Do you want me"));
    const yes = nowUs();
    await postEvent(event("speech.utterance", yes, { words: words(yes, ["yes"]), start: yes, end: yes + 300000, source: "external", person_id: "p1" }));
    const issued = await waitEvent("command.issued");
    const cmd = issued.payload.command_id;
    await api("POST", `/api/v1/commands/${cmd}/accepted`, {});
    await api("POST", `/api/v1/commands/${cmd}/progress`, { step: 0, fraction: 0.5, message: "on my way" });
    // The person walks out of view mid-task and comes back; the sensor stalls once.
    await postEvent(event("person.left", nowUs(), { person_id: "p1", reason: "not_seen" }));
    await check("alerts: a person who left the robot's view during a task, a sensor that stopped", async () => {
      await page.waitForFunction(() => /p1 left the robot's view during a task/.test(document.querySelector("#alerts").textContent), null, { timeout: kWaitMs });
      await postEvent(event("sensor.status", nowUs(), { source: "kinect", state: "stalled", message: "no frame for 2 s" }));
      await page.waitForFunction(() => /Sensor kinect stalled: no frame for 2 s/.test(document.querySelector("#alerts").textContent), null, { timeout: kWaitMs });
    });
    await postEvent(event("person.appeared", nowUs(), { person_id: "p1", face_id: "f1", position: { x: 2.3, y: 0.0, z: 1.6 }, height_m: 1.62 }));
    await check("a person back in view and not identified again shows as unknown", async () => {
      await page.waitForFunction(() => /unknown person p1 \(not identified yet\)/.test(document.querySelector("#present").textContent), null, { timeout: kWaitMs });
    });
    await api("POST", `/api/v1/commands/${cmd}/done`, {});
    await postEvent(event("emotion.estimate", nowUs() - 2e6, { person_id: "p1", label: "happy", scores: { happy: 0.7, neutral: 0.2, sad: 0.1 }, frames: 30, window_s: 3 }));
    await postEvent(event("emotion.estimate", nowUs(), { person_id: "p1", label: "sad", scores: { happy: 0.1, neutral: 0.3, sad: 0.6 }, frames: 30, window_s: 3 }));

    await check("the current command shows its lifecycle through done", async () => {
      await page.waitForFunction((id) => { const c = document.querySelector("#command")?.textContent || ""; return c.includes(id) && c.includes("— done"); }, cmd, { timeout: kWaitMs });
      const reached = await page.$$eval("#command ol.lifecycle li.reached", (li) => li.map((x) => x.textContent));
      assert(JSON.stringify(reached) === JSON.stringify(["issued", "accepted", "in progress", "done"]), `lifecycle ${reached}`);
    });
    await page.waitForFunction(() => document.querySelectorAll("#transcript li.command").length > 0, null, { timeout: kWaitMs });
    await shot("live-1280x800");

    await check("clicking a decision shows its explanation", async () => {
      await page.click(`#transcript li.question[data-seq="${ask.seq}"] button.why`);
      await page.waitForFunction(() => /Which cup/.test(document.querySelector("#explanation")?.textContent || ""), null, { timeout: kWaitMs });
      const text = await page.textContent("#explanation pre");
      assert(text.length > 20, `explanation too short: ${text}`);
    });

    await check("the timeline holds the pointing gesture aligned with the word", async () => {
      await tab("timeline");
      await page.waitForSelector(`#alignments li[data-kind="pointing"][data-seq="${pointingSeq}"]`, { timeout: kWaitMs });
      await page.click(`#alignments li[data-seq="${pointingSeq}"] button.why`);
      await page.waitForFunction(() => /pointing/.test(document.querySelector("#tl-explanation pre")?.textContent || ""), null, { timeout: kWaitMs });
      await shot("timeline-1280x800");
    });

    await check("the room map lists the objects, the person and the pointing ray", async () => {
      await tab("room");
      await page.waitForFunction(() => { const t = document.querySelector("#room-legend").textContent; return t.includes("cup1: red cup") && t.includes("cup2: blue cup") && t.includes("person p1") && t.includes("pointing ray"); }, null, { timeout: kWaitMs });
      assert((await page.$$("#room g.object")).length === 2, "two objects drawn");
      await shot("room-1280x800");
    });

    await check("the people view shows the profile and its pointing heat maps", async () => {
      await tab("people");
      await page.click(`#people-list button[data-user="${anna.user_id}"]`);
      await page.waitForSelector("#profile table.heat", { timeout: kWaitMs });
      assert((await page.textContent("#profile h2")).includes("Anna"), "the profile names Anna");
      const map = await page.textContent("#profile table.wordmap");
      assert(map.includes("cap") && map.includes("cup"), `the word map: ${map}`);
      await shot("people-1280x800");
    });

    await check("enrolment through the form, and erasure only after the typed confirmation", async () => {
      await page.fill("#enrol input[name=name]", "Ben");
      // (an explicit id: two ids the server picks within about a minute of each other collide)
      await page.fill("#enrol input[name=user_id]", "ben");
      await page.click("#enrol button[type=submit]");
      await page.waitForFunction(() => /enrolled as/.test(document.querySelector("#enrol-result").textContent), null, { timeout: kWaitMs });
      await page.waitForFunction(() => /Ben/.test(document.querySelector("#profile h2")?.textContent || ""), null, { timeout: kWaitMs });
      const ben = (await page.textContent("#enrol-result")).replace("enrolled as ", "").trim();
      await page.click("#profile button.danger");
      assert(await page.isDisabled("#confirm-ok"), "Erase is enabled before the name is typed");
      await page.fill("#confirm-input", "Ben");
      await page.click("#confirm-ok");
      await page.waitForFunction(() => /erased \(seq \d+/.test(document.querySelector("#profile").textContent), null, { timeout: kWaitMs });
      const users = await api("GET", "/api/v1/users");
      assert(users.erased.some((u) => u.user_id === ben), `${ben} is not erased: ${JSON.stringify(users.erased)}`);
      assert(users.users.some((u) => u.user_id === anna.user_id), "Anna was erased too");
    });

    await check("the emotion view plots the person's estimates", async () => {
      await tab("emotion");
      await page.waitForFunction(() => /p1: now sad/.test(document.querySelector('#emotion-plots figure[data-person="p1"] figcaption')?.textContent || ""), null, { timeout: kWaitMs });
      assert((await page.$$('#emotion-plots figure[data-person="p1"] polyline')).length === 3, "one line per label");
      await shot("emotion-1280x800");
    });

    await check("the Cancel button posts a cancel, or says quietly that the server has none yet", async () => {
      await page.click("#cancel");
      const expect = hasCancel ? "cancel sent" : "cancel is not available on this server yet";
      await page.waitForFunction((x) => document.querySelector("#alerts").textContent.includes(x), expect, { timeout: kWaitMs });
    });

    await check("the Stop button produces a command.stop recorded with who pressed it; a failed task is an alert", async () => {
      await page.click("#stop");
      const stop = await waitEvent("command.stop", (e) => e.payload.mode === "api");
      assert(stop.payload.trigger === "dashboard:admin-ada", `trigger ${stop.payload.trigger}`);
      await page.waitForFunction(() => /Stop \(api, by dashboard:admin-ada\)/.test(document.querySelector("#alerts").textContent), null, { timeout: kWaitMs });
      // The navigation stack acknowledges the stop, then fails it: a failed task the caregiver must see.
      await api("POST", `/api/v1/commands/${stop.payload.command_id}/accepted`, {});
      await api("POST", `/api/v1/commands/${stop.payload.command_id}/failed`, { message: "brakes jammed" });
      await page.waitForFunction((id) => document.querySelector("#alerts").textContent.includes(`Task failed: ${id} — brakes jammed`), stop.payload.command_id, { timeout: kWaitMs });
    });

    await check("the audit view replays the log, reports reproduction and the verify result", async () => {
      await tab("audit");
      await page.click("#replay-form button[type=submit]");
      await page.waitForSelector('.replay-state[data-state="done"]', { timeout: 60000 });
      await page.waitForSelector(`#decisions tr[data-seq="${ask.seq}"][data-replay="same"]`, { timeout: kWaitMs });
      const counts = await page.textContent(".replay-counts");
      assert(counts.includes("replay reproduced every decision"), counts);
      assert((await page.getAttribute("#verify p", "data-ok")) === "true", await page.textContent("#verify"));
      await page.click(`#decisions tr[data-seq="${issued.seq}"] button.why`);
      await page.waitForFunction(() => /pick_up|pick up/.test(document.querySelector("#audit-explanation")?.textContent || ""), null, { timeout: kWaitMs });
      // An export written by `hri export`, uploaded and replayed whole.
      const exported = path.join(tmp, "session.hri");
      const ex = spawnSync(hriBin, ["export", "--db", path.join(tmp, "hri.db"), "--out", exported], { encoding: "utf8" });
      assert(ex.status === 0, `hri export: ${ex.stdout}${ex.stderr}`);
      await page.setInputFiles("#replay-form input[name=file]", exported);
      await page.click("#replay-form button[type=submit]");
      await page.waitForSelector('.replay-state[data-state="done"][data-source="upload"]', { timeout: 60000 });
      // The page reports what the server's job says (an export's replay is the server's business).
      const newest = (await api("GET", "/api/v1/replays")).replays[0];
      const job = await api("GET", `/api/v1/replays/${newest.id}`);
      const c = job.counts;
      const uploaded = await page.textContent(".replay-counts");
      assert(job.source === "upload" && uploaded.startsWith(`${c.decisions} decisions: ${c.same} same, ${c.differ} differ, ${c.missing} missing, ${c.extra} extra, ${c.erased} erased`), `page: ${uploaded}; job: ${JSON.stringify(c)}`);
      for (const d of job.result.differences) {
        console.log(`NOTE: replaying the uploaded export: ${d.kind} seq ${d.seq} ${d.type} fields ${d.fields}: recorded ${JSON.stringify(d.recorded?.payload)} replayed ${JSON.stringify(d.replayed?.payload)}`);
        const row = await page.getAttribute(`#decisions tr[data-seq="${d.seq}"]`, "data-replay");
        assert(row === d.kind, `the difference at seq ${d.seq} is listed as ${row}`);
      }
      assert((await page.getAttribute("#verify p", "data-ok")) === "true", await page.textContent("#verify"));
      await shot("audit-1280x800");
    });

    // ---- roles: each page signs in with its own token; what it offers follows the role ----------
    const carerPage = watch(await browser.newPage(), "caregiver");
    const auditPage = watch(await browser.newPage(), "auditor");
    await check("a caregiver gets Live, Timeline, Room, People and Emotion, enrols and edits, may not erase", async () => {
      await signIn(carerPage, "carer-jo", carer.token);
      assert((await carerPage.getAttribute("body", "data-role")) === "caregiver", "the page does not know the role");
      assert((await carerPage.textContent("#who-label")).includes("carer-jo · caregiver"), await carerPage.textContent("#who-label"));
      const tabs = await visibleTabs(carerPage);
      assert(JSON.stringify(tabs) === JSON.stringify(["live", "timeline", "room", "people", "emotion"]), `tabs ${tabs}`);
      assert(!(await carerPage.isDisabled("#stop")) && !(await carerPage.isDisabled("#cancel")), "Stop or Cancel disabled");
      assert(await carerPage.isHidden("#controls-why"), "a reason shown for enabled controls");
      await carerPage.waitForFunction(() => /person p1/.test(document.querySelector("#present")?.textContent || ""), null, { timeout: kWaitMs });
      await shotOf(carerPage, "caregiver-live");
      await tabOf(carerPage, "people");
      assert(await carerPage.isVisible("#enrol"), "no enrolment form for a caregiver");
      await carerPage.click(`#people-list button[data-user="${anna.user_id}"]`);
      await carerPage.waitForSelector("#profile form.edit-profile", { timeout: kWaitMs });
      assert((await carerPage.$$("#profile button.danger")).length === 0, "a caregiver is offered erasure");
      assert((await carerPage.textContent("#profile .erase-refused")).includes("for an admin"), "erasure refusal not explained");
      await carerPage.fill("#profile form.edit-profile input[name=notes]", "prefers the left hand");
      await carerPage.click("#profile form.edit-profile button[type=submit]");
      await carerPage.waitForFunction(() => /notes: prefers the left hand/.test(document.querySelector("#profile .notes")?.textContent || ""), null, { timeout: kWaitMs });
      const anna2 = await api("GET", `/api/v1/users/${anna.user_id}`);
      assert(anna2.notes === "prefers the left hand", `notes ${JSON.stringify(anna2.notes)}`);
      await shotOf(carerPage, "caregiver-people");
    });

    await check("a caregiver's Stop is a command.stop caused by a request under the caregiver's token", async () => {
      await carerPage.click("#stop");
      const stop = await waitEvent("command.stop", (e) => e.payload.trigger === "dashboard:carer-jo");
      const request = await api("GET", `/api/v1/events/${stop.caused_by[0]}`);
      assert(request.type === "operator.request" && request.source === `token:${carer.id}`, `caused by ${JSON.stringify(request)}`);
      await carerPage.waitForFunction(() => /Stop \(api, by dashboard:carer-jo\)/.test(document.querySelector("#alerts").textContent), null, { timeout: kWaitMs });
    });

    await check("an auditor gets Timeline, Room and Audit, Stop disabled with the reason, personal fields hidden", async () => {
      await signIn(auditPage, "auditor-al", auditor.token);
      assert((await auditPage.getAttribute("body", "data-role")) === "auditor", "the page does not know the role");
      const tabs = await visibleTabs(auditPage);
      assert(JSON.stringify(tabs) === JSON.stringify(["timeline", "room", "audit"]), `tabs ${tabs}`);
      assert(await auditPage.isDisabled("#stop"), "Stop enabled for an auditor");
      assert(await auditPage.isDisabled("#cancel"), "Cancel enabled for an auditor");
      const why = await auditPage.textContent("#controls-why");
      assert(await auditPage.isVisible("#controls-why") && why.includes("stop and cancel: not for your role (auditor)"), `why: ${why}`);
      assert(!(await auditPage.isVisible("#enrol")) && (await auditPage.$$("button.danger:visible")).length === 0, "enrol or erase controls in view");
      await tabOf(auditPage, "timeline");
      await auditPage.waitForSelector(`#alignments li[data-kind="pointing"][data-seq="${pointingSeq}"]`, { timeout: kWaitMs });
      await tabOf(auditPage, "audit");
      await auditPage.waitForSelector('.replay-state[data-state="done"]', { timeout: 60000 });  // the last job
      await auditPage.fill("#replay-form input[name=from]", "1");
      await auditPage.click("#replay-form button[type=submit]");
      await auditPage.waitForSelector('.replay-state[data-state="done"][data-source="live"]', { timeout: 60000 });
      await auditPage.waitForSelector(`#decisions tr[data-seq="${ask.seq}"] .personal-hidden`, { timeout: kWaitMs });
      assert((await auditPage.textContent(`#decisions tr[data-seq="${ask.seq}"]`)).includes("[hidden]"), "the question's text is not marked hidden");
      assert((await auditPage.getAttribute("#verify p", "data-ok")) === "true", await auditPage.textContent("#verify"));
      await auditPage.click(`#decisions tr[data-seq="${issued.seq}"] button.why`);
      await auditPage.waitForFunction(() => /command\.issued/.test(document.querySelector("#audit-explanation")?.textContent || ""), null, { timeout: kWaitMs });
      const body = await auditPage.textContent("body");
      assert(!body.includes("[object Object]"), "a hidden field rendered as [object Object]");
      await shotOf(auditPage, "auditor-audit");
    });

    await check("a 403 from the server still reads as a message (the auditor's Stop forced on)", async () => {
      allowed.push(refusal("auditor", 403, "/api/v1/commands/stop"));
      await auditPage.evaluate(() => { document.getElementById("stop").disabled = false; });
      await auditPage.click("#stop");
      await auditPage.waitForFunction(() => /stop refused: role auditor \(token [0-9a-f]+\) may not POST \/api\/v1\/commands\/stop/.test(document.querySelector("#alerts").textContent), null, { timeout: kWaitMs });
      assert(await auditPage.isDisabled("#stop"), "Stop stays enabled after the refusal");
    });

    await check("a wrong token: a clear sign-in error, no view", async () => {
      const wrong = watch(await browser.newPage(), "wrong-token");
      allowed.push(refusal("wrong-token", 401, "/api/v1/tokens/self"));
      await signIn(wrong, "someone", `hri_${"0".repeat(64)}`);
      assert((await wrong.textContent("#signin-error")).includes("sign-in failed: the server does not know this token"), await wrong.textContent("#signin-error"));
      assert(await wrong.isVisible("#signin") && await wrong.isHidden("#main") && await wrong.isHidden("#tabs"), "views offered without a valid token");
      assert(await wrong.isDisabled("#stop"), "Stop enabled without a valid token");
      await shotOf(wrong, "signed-out-wrong-token");
      await wrong.close();
    });

    await check("a navigation token is offered no view, and may still stop the robot", async () => {
      const nav = await api("POST", "/api/v1/tokens", { name: "nav-stack", role: "navigation" });
      const navPage = watch(await browser.newPage(), "navigation");
      await signIn(navPage, "nav", nav.token);
      assert((await visibleTabs(navPage)).length === 0, `tabs ${await visibleTabs(navPage)}`);
      assert((await navPage.textContent("#no-views")).includes("Your role (navigation) may use none"), await navPage.textContent("#no-views"));
      assert(!(await navPage.isDisabled("#stop")) && await navPage.isDisabled("#cancel"), "Stop should be enabled, Cancel not");
      await navPage.close();
    });

    await check("an admin sees the tokens with their last use, creates one with a role, revokes one", async () => {
      await tab("tokens");
      await page.waitForSelector(`#token-list tr[data-id="${carer.id}"]`, { timeout: kWaitMs });
      const lastUse = await page.textContent(`#token-list tr[data-id="${carer.id}"] td.last-use`);
      assert(lastUse !== "never" && lastUse.length > 4, `the caregiver's last use: ${lastUse}`);
      assert((await page.textContent(`#token-list tr[data-id="${admin.id}"]`)).includes("(you)"), "the own token is not marked");
      await page.fill("#token-form input[name=name]", "night-carer");
      await page.selectOption("#token-form select[name=role]", "caregiver");
      await page.click("#token-form button[type=submit]");
      await page.waitForSelector("#token-made code.secret", { timeout: kWaitMs });
      const made = { id: await page.getAttribute("#token-made p", "data-id"), token: await page.textContent("#token-made code.secret") };
      const madeSelf = await call(made.token, "GET", "/api/v1/tokens/self");
      assert(madeSelf.role === "caregiver" && madeSelf.name === "night-carer", JSON.stringify(madeSelf));
      await page.waitForSelector(`#token-list tr[data-id="${made.id}"][data-role="caregiver"]`, { timeout: kWaitMs });
      await shot("admin-tokens");
      // Revoke the caregiver's token (the second click confirms): their page is signed out on its next request.
      allowed.push(refusal("caregiver", 401, "/api/v1/tokens/self"));
      await page.click(`#token-list tr[data-id="${carer.id}"] button.revoke`);
      assert(await page.isVisible(`#token-list tr[data-id="${carer.id}"] button.revoke[data-armed=true]`), "revoke did not ask first");
      await page.click(`#token-list tr[data-id="${carer.id}"] button.revoke`);
      await page.waitForSelector(`#token-list tr[data-id="${carer.id}"][data-revoked="true"]`, { timeout: kWaitMs });
      let refused = 0;
      await call(carer.token, "GET", "/api/v1/tokens/self").catch((e) => { refused = e.status; });
      assert(refused === 401, `the revoked token still works (${refused})`);
      await carerPage.waitForSelector("body[data-signed-in=false]", { timeout: kWaitMs });
      const why = await carerPage.textContent("#signin-error");
      assert(why.includes("signed out: the server no longer accepts your token"), why);
      assert(await carerPage.isHidden("#main") && await carerPage.isDisabled("#stop"), "the revoked page still offers views or Stop");
      assert((await carerPage.textContent("#stream-state")) === "stream: signed out" && (await carerPage.$$("#alerts .alert")).length === 0, "the revoked page still streams or shows alerts");
      await shotOf(carerPage, "caregiver-revoked");
    });
    await carerPage.close();
    await auditPage.close();

    await check("the dashboard is usable 768 px wide, and Stop stays in view", async () => {
      await page.setViewportSize({ width: 768, height: 1024 });
      await tab("live");
      const box = await page.locator("#stop").boundingBox();
      assert(box && box.x >= 0 && box.x + box.width <= 768 && box.y >= 0 && box.y < 1024, `Stop at ${JSON.stringify(box)}`);
      for (const name of ["timeline", "room", "people", "emotion", "audit", "tokens", "live"]) {
        await tab(name);
        const wide = await page.evaluate(() => document.documentElement.scrollWidth);
        assert(wide <= 768, `the ${name} view scrolls sideways: ${wide} px`);
      }
      await page.evaluate(() => window.scrollTo(0, document.body.scrollHeight));
      const after = await page.locator("#stop").boundingBox();
      assert(after && after.y >= 0 && after.y < 1024, "Stop scrolls out of view");
      await shot("live-768");
    });

    await check("every control is reachable with the keyboard", async () => {
      await page.setViewportSize({ width: 1280, height: 800 });
      await page.focus("#tab-live");
      await page.keyboard.press("ArrowRight");
      assert(await page.evaluate(() => document.activeElement.id === "tab-timeline" && !document.querySelector("#view-timeline").hidden), "arrow keys move between tabs");
      const seen = new Set();
      await page.focus("body");
      for (let i = 0; i < 40; ++i) {
        await page.keyboard.press("Tab");
        seen.add(await page.evaluate(() => document.activeElement.id || document.activeElement.tagName));
      }
      assert(seen.has("stop"), `Tab never reaches Stop: ${[...seen]}`);
    });

    await check("the stream reconnects after a server restart and catches up without duplicates", async () => {
      await tab("live");
      const before = await page.$$eval("#transcript li", (li) => li.length);
      server.proc.removeAllListeners("exit");
      const exited = new Promise((r) => server.proc.once("exit", r));
      const downFrom = consoleErrors.length;
      server.proc.kill("SIGTERM");
      await exited;
      await page.waitForFunction(() => /reconnecting/.test(document.querySelector("#stream-state").textContent), null, { timeout: kWaitMs });
      server = await startServer(path.join(tmp, "hri.db"), server.port);
      await page.waitForFunction(() => /stream: live/.test(document.querySelector("#stream-state").textContent), null, { timeout: kWaitMs });
      // While the server was down the browser logged each refused connection: expected, and only those.
      const down = consoleErrors.splice(downFrom);
      const other = down.filter((m) => !/ERR_CONNECTION_REFUSED|WebSocket connection to .* failed/.test(m));
      consoleErrors.push(...other);
      const hello = nowUs();
      await postEvent(event("speech.utterance", hello, { words: words(hello, ["hello", "robot"]), start: hello, end: hello + 600000, source: "external", person_id: "p1" }));
      await page.waitForFunction(() => /hello robot/.test(document.querySelector("#transcript").textContent), null, { timeout: kWaitMs });
      const after = await page.$$eval("#transcript li", (li) => li.map((x) => x.textContent));
      assert(after.filter((t) => t.includes("hello robot")).length === 1, "the utterance shows once");
      const seqs = await page.$$eval("#transcript li[data-seq]", (li) => li.map((x) => x.dataset.seq));
      assert(new Set(seqs).size === seqs.length, `a decision shows twice: ${seqs}`);
      assert(after.length > before, "nothing new after the restart");
    });

    await check("a signed-in token goes with every request and stream", async () => {
      await page.click("#signout");
      await page.waitForSelector("body[data-ready=true]");
      await page.waitForTimeout(1000);  // the signed-out page's first (debounced) refreshes
      const seen = [], sockets = [];
      const onRequest = (r) => { if (new URL(r.url()).pathname.startsWith("/api/")) seen.push(r.allHeaders().then((h) => [r.url(), h.authorization])); };
      const onSocket = (ws) => sockets.push(ws.url());
      assert(await page.isHidden("#main") && await page.isDisabled("#stop"), "signed out, the page still offers views or Stop");
      const tok = (await api("POST", "/api/v1/tokens", { name: "tok-check", role: "caregiver" })).token;
      page.on("request", onRequest);
      page.on("websocket", onSocket);
      await page.fill("#who", "carer-jo");
      await page.fill("#token", tok);
      await page.click("#signin button[type=submit]");
      await page.waitForSelector("body[data-ready=true][data-role=caregiver]");
      await page.waitForFunction(() => /stream: live/.test(document.querySelector("#stream-state").textContent), null, { timeout: kWaitMs });
      await page.waitForTimeout(1000);  // the views' first (debounced) fetches
      page.off("request", onRequest);
      page.off("websocket", onSocket);
      assert(seen.length > 3, `only ${seen.length} API requests seen`);
      const bare = (await Promise.all(seen)).filter(([, auth]) => auth !== `Bearer ${tok}`);
      assert(bare.length === 0, `requests without the token: ${bare.map(([u]) => u).join(", ")}`);
      assert(sockets.length > 0 && sockets.every((u) => u.includes(`token=${tok}`)), `stream URLs ${sockets}`);
    });

    await check("no console errors", async () => {
      const bad = consoleErrors.filter((m) => !allowed.some((re) => re.test(m)));
      for (const m of consoleErrors.filter((x) => !bad.includes(x))) console.log(`NOTE: provoked on purpose: ${m}`);
      assert(bad.length === 0, bad.join("\n"));
    });
  } finally {
    await browser.close().catch(() => {});
    server.proc.removeAllListeners("exit");
    server.proc.kill("SIGTERM");
    await new Promise((r) => { server.proc.once("exit", r); setTimeout(r, 5000); });
    rmSync(tmp, { recursive: true, force: true });
  }
  const failed = results.filter(([, e]) => e).length;
  console.log(`screenshots in ${outDir}`);
  console.log(`${results.length - failed} passed, ${failed} failed`);
  process.exit(failed ? 1 : 0);
}

main().catch((err) => { console.error(err); console.log("0 passed, 1 failed"); process.exit(1); });
