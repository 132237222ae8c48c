// End-to-end tests of the caregiver dashboard (web/) in Debian's headless chromium, driven by
// playwright-core: starts `hri serve --port 0 --source none` on a fresh log, posts a scripted
// scenario through the public API (a person enrolled and identified, "pick up the cup" with two
// cups, a pointing that answers the question, "yes"), and asserts in the DOM what the caregiver
// must see. Fails on any console error. Screenshots go to --out (artefacts, not assertions).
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
    // --auth off as the C++ integration tests run it: the flow here is the dashboard, not access.
    const proc = spawn(hriBin, ["serve", "--db", db, "--port", String(port), "--source", "none", "--auth", "off", "--web-root", path.join(root, "web")],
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
  const api = async (method, route, body) => {
    const r = await fetch(base + route, { method, headers: body ? { "Content-Type": "application/json" } : {}, body: body ? JSON.stringify(body) : undefined });
    const j = await r.json().catch(() => null);
    if (!r.ok) throw new Error(`${method} ${route}: ${r.status} ${JSON.stringify(j)}`);
    return j;
  };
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
  const allowed = [];
  const probe = await fetch(`${base}/api/v1/commands/cancel`, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ by: "web-test:probe" }) });
  const hasCancel = probe.status !== 404 && probe.status !== 405;
  if (!hasCancel) allowed.push(/Failed to load resource: .*status of 40[45].*\/api\/v1\/commands\/cancel/);
  const tokenProbe = await fetch(`${base}/api/v1/events?limit=1&token=probe`);
  const knowsTokens = tokenProbe.status !== 400;
  if (!knowsTokens) allowed.push(/WebSocket connection to .*token=tok-123.* failed: Error during WebSocket handshake: Unexpected response code: 400/);
  if (!hasCancel) console.log("NOTE: the server has no POST /api/v1/commands/cancel yet: Cancel is checked for its quiet refusal");
  if (!knowsTokens) console.log("NOTE: the server refuses ?token= (no API tokens yet): the token is checked as sent, not as accepted");
  const consoleErrors = [];
  const profile = path.join(tmp, "chromium-profile");
  const browser = await chromium.launchPersistentContext(profile, {
    executablePath: chromiumBin, headless: true, args: kFlags, viewport: { width: 1280, height: 800 },
  });
  const page = browser.pages()[0] || await browser.newPage();
  page.on("console", (m) => { if (m.type() === "error") consoleErrors.push(`${m.text()} (${m.location()?.url || ""})`); });
  page.on("pageerror", (e) => consoleErrors.push(`page error: ${e.message}`));
  if (process.env.HRI_WEB_DEBUG) page.on("console", (m) => console.log(`console.${m.type()}: ${m.text()}`));
  const shot = (name) => page.screenshot({ path: path.join(outDir, `${name}.png`), fullPage: true });
  const tab = async (name) => { await page.click(`#tab-${name}`); await page.waitForSelector(`#view-${name}:not([hidden])`); };

  try {
    // Sign in (no tokens exist yet: the name is who pressed Stop).
    await page.goto(base + "/");
    await page.fill("#who", "carer-jo");
    await page.click("#signin button[type=submit]");
    await page.waitForSelector("body[data-ready=true]");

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
      assert(stop.payload.trigger === "dashboard:carer-jo", `trigger ${stop.payload.trigger}`);
      await page.waitForFunction(() => /Stop \(api, by dashboard:carer-jo\)/.test(document.querySelector("#alerts").textContent), null, { timeout: kWaitMs });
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

    await check("the dashboard is usable 768 px wide, and Stop stays in view", async () => {
      await page.setViewportSize({ width: 768, height: 1024 });
      await tab("live");
      const box = await page.locator("#stop").boundingBox();
      assert(box && box.x >= 0 && box.x + box.width <= 768 && box.y >= 0 && box.y < 1024, `Stop at ${JSON.stringify(box)}`);
      for (const name of ["timeline", "room", "people", "emotion", "audit", "live"]) {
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
      page.on("request", onRequest);
      page.on("websocket", onSocket);
      await page.fill("#who", "carer-jo");
      await page.fill("#token", "tok-123");
      await page.click("#signin button[type=submit]");
      await page.waitForSelector("body[data-ready=true]");
      if (knowsTokens) await page.waitForFunction(() => /stream: live/.test(document.querySelector("#stream-state").textContent), null, { timeout: kWaitMs });
      else await page.waitForTimeout(1000);
      page.off("request", onRequest);
      page.off("websocket", onSocket);
      assert(seen.length > 3, `only ${seen.length} API requests seen`);
      const bare = (await Promise.all(seen)).filter(([, auth]) => auth !== "Bearer tok-123");
      assert(bare.length === 0, `requests without the token: ${bare.map(([u]) => u).join(", ")}`);
      assert(sockets.length > 0 && sockets.every((u) => u.includes("token=tok-123")), `stream URLs ${sockets}`);
    });

    await check("no console errors", async () => {
      const bad = consoleErrors.filter((m) => !allowed.some((re) => re.test(m)));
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
