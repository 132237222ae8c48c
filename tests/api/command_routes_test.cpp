// The command stream and lifecycle over real loopback HTTP and WebSocket (api/command_routes.cpp,
// api/nav_client.h, server/command_webhook.h): an in-process EventLog with the "commands"
// projection, an ApiServer on an ephemeral port, the reference navigation client library, and a
// raw-socket HTTP server standing in for a webhook receiver. Commands are appended in-process
// (derived types are refused only through the API), as the dialogue reducer will append them.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/api_server.h"
#include "api/nav_client.h"
#include "fusion/commands.h"
#include "server/command_webhook.h"
#include "storage/events/dialogue_events.h"
#include "storage/reducer_host.h"
#include "tests/api/loopback_server.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using json = nlohmann::json;
using namespace std::chrono_literals;

namespace {

constexpr Micros kT0 = 1'700'000'000'000'000;

// The commands projection behind a loopback API (tests/api/loopback_server.h).
std::vector<std::unique_ptr<Reducer>> commands_only() {
  std::vector<std::unique_ptr<Reducer>> r;
  r.push_back(std::make_unique<CommandsProjection>());
  return r;
}

class Server : public test::LoopbackServer {
 public:
  Server() : LoopbackServer(ApiOptions{}, commands_only()) {}
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port()); }

  test::HttpResponse get(const std::string& target) {
    return test::http_request("127.0.0.1", port(), "GET", target);
  }
  test::HttpResponse post(const std::string& target, const std::string& body = {}) {
    return test::http_request("127.0.0.1", port(), "POST", target, body);
  }
  std::int64_t append(Event e) {
    auto r = log().append({std::move(e)});
    INFO(r.status().to_string());
    REQUIRE(r.ok());
    return r->seqs.at(0);
  }
  // The projection has seen everything appended so far.
  void settle() { REQUIRE(host().wait_applied(log().last_seq(), 5s)); }
};

Event command(const std::string& id, const std::string& action, int steps,
              Mode mode = Mode::kLive) {
  Event e;
  e.type = kCommandIssued;
  e.mode = mode;
  e.source = "reducer:dialogue";
  e.session = "s1";
  e.occurred_at = now_micros();
  CommandIssued p;
  p.command_id = id;
  p.action = action;
  p.text = action + " cup 1";
  for (int i = 0; i < steps; ++i) p.steps.push_back({"step" + std::to_string(i + 1), "cup1"});
  e.payload = p;
  return e;
}

Event stop_event(const std::string& id, std::vector<std::string> stops) {
  Event e;
  e.type = kCommandStop;
  e.source = "reducer:dialogue";
  e.session = "s1";
  e.occurred_at = now_micros();
  e.payload = CommandStop{id, std::move(stops), "speech", "stop", 0.3};
  return e;
}

// Collects what a NavClient reports and receives, for the test thread to wait on.
struct Observer {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<NavReport> reports;
  std::vector<NavDelivery> deliveries;

  void attach(NavClient& c) {
    c.on_report = [this](const NavReport& r) {
      std::lock_guard lock(mu);
      reports.push_back(r);
      cv.notify_all();
    };
    c.on_delivery = [this](const NavDelivery& d) {
      std::lock_guard lock(mu);
      deliveries.push_back(d);
      cv.notify_all();
    };
  }
  bool wait_reports(size_t n, std::chrono::milliseconds timeout = 10s) {
    std::unique_lock lock(mu);
    return cv.wait_for(lock, timeout, [&] { return reports.size() >= n; });
  }
  bool wait_deliveries(size_t n, std::chrono::milliseconds timeout = 10s) {
    std::unique_lock lock(mu);
    return cv.wait_for(lock, timeout, [&] { return deliveries.size() >= n; });
  }
  std::vector<std::string> lines() {
    std::lock_guard lock(mu);
    std::vector<std::string> out;
    for (const NavReport& r : reports)
      out.push_back(r.kind + " " + r.command_id + (r.message.empty() ? "" : " " + r.message) + " " +
                    std::to_string(r.http_status));
    return out;
  }
};

// Waits until the client has connected to the command stream.
void wait_connected(NavClient& c) {
  for (int i = 0; i < 500 && c.connects() == 0; ++i) std::this_thread::sleep_for(10ms);
  REQUIRE(c.connects() >= 1);
}

}  // namespace

TEST_CASE("The reference client executes a command over the stream and reports its lifecycle") {
  Server s;
  NavClientOptions o;
  o.url = s.url();
  o.step = 20ms;
  o.once = true;
  NavClient client(o);
  Observer seen;
  seen.attach(client);
  std::thread t([&] { REQUIRE(client.run().ok()); });
  wait_connected(client);
  const std::int64_t seq = s.append(command("cmd-1", "pick_up", 2));
  t.join();  // --once: returns after the command finished
  CHECK(seen.lines() ==
        std::vector<std::string>{"accepted cmd-1 201", "progress cmd-1 step1 cup1 201",
                                 "progress cmd-1 step2 cup1 201", "done cmd-1 201"});
  REQUIRE(seen.deliveries.size() == 1);
  CHECK(seen.deliveries[0].seq == seq);
  CHECK(seen.deliveries[0].envelope["payload"]["action"] == "pick_up");

  s.settle();
  auto list = json::parse(s.get("/api/v1/commands").body);
  REQUIRE(list["commands"].size() == 1);
  CHECK(list["last_seq"] == s.log().last_seq());
  CHECK(list["commands"][0]["status"] == "done");
  CHECK(list["commands"][0]["reports_count"] == 4);
  auto one = s.get("/api/v1/commands/cmd-1");
  REQUIRE(one.status == 200);
  json c = json::parse(one.body);
  REQUIRE(c["reports"].size() == 4);
  CHECK(c["reports"][1]["kind"] == "progress");
  CHECK(c["reports"][1]["step"] == 1);
  CHECK(c["reports"][1]["fraction"] == Approx(0.5));
  CHECK(c["issued_seq"] == seq);
  // The report events carry the command's mode and session, and the navigation source.
  Query q;
  q.after = seq;
  q.types = {"command.*"};
  auto events = s.log().read(q);
  REQUIRE(events.ok());
  REQUIRE(events->size() == 4);
  for (const Event& e : *events) {
    CHECK(e.source == "api:navigation");
    CHECK(e.session == "s1");
    CHECK(e.mode == Mode::kLive);
  }
  CHECK(json::parse(s.get("/api/v1/commands?status=done").body)["commands"].size() == 1);
  CHECK(json::parse(s.get("/api/v1/commands?status=issued,failed").body)["commands"].empty());
  CHECK(s.get("/api/v1/commands?status=finished").status == 400);
}

TEST_CASE("A report for an unknown command is 404, an out-of-order one 409, neither appends") {
  Server s;
  s.append(command("cmd-1", "turn", 1));
  s.settle();
  const std::int64_t before = s.log().last_seq();

  auto unknown = s.post("/api/v1/commands/cmd-9/accepted");
  CHECK(unknown.status == 404);
  CHECK(unknown.body.find("cmd-9") != std::string::npos);

  auto early = s.post("/api/v1/commands/cmd-1/done", R"({"message":"there"})");
  CHECK(early.status == 409);
  json err = json::parse(early.body)["error"];
  CHECK(err["message"].get<std::string>().find("is issued") != std::string::npos);
  CHECK(err["message"].get<std::string>().find("allowed now: accepted, failed, cancelled") !=
        std::string::npos);

  CHECK(s.post("/api/v1/commands/cmd-1/accepted", "{not json").status == 400);
  CHECK(s.post("/api/v1/commands/cmd-1/progress", R"({"fraction":2})").status == 400);
  CHECK(s.post("/api/v1/commands/cmd-1/accepted", R"({"colour":"red"})").status == 400);
  CHECK(s.post("/api/v1/commands/cmd-1/finished").status == 404);
  CHECK(s.get("/api/v1/commands/cmd-1/accepted").status == 405);
  CHECK(s.log().last_seq() == before);

  // In order, a report right after another sees it (the desk waits for the projection).
  auto a = s.post("/api/v1/commands/cmd-1/accepted");
  REQUIRE(a.status == 201);
  CHECK(json::parse(a.body)["status"] == "accepted");
  REQUIRE(s.post("/api/v1/commands/cmd-1/done").status == 201);
  auto after_done = s.post("/api/v1/commands/cmd-1/progress");
  CHECK(after_done.status == 409);
  CHECK(after_done.body.find("no report is allowed after done") != std::string::npos);
  CHECK(s.log().last_seq() == before + 2);
}

TEST_CASE("Concurrent duplicate reports: exactly one is appended") {
  Server s;
  s.append(command("cmd-1", "turn", 1));
  s.settle();
  std::atomic<int> created{0}, conflicts{0};
  std::vector<std::thread> ts;
  for (int i = 0; i < 6; ++i) {
    ts.emplace_back([&] {
      int st = s.post("/api/v1/commands/cmd-1/accepted").status;
      (st == 201 ? created : conflicts) += 1;
    });
  }
  for (auto& t : ts) t.join();
  CHECK(created == 1);
  CHECK(conflicts == 5);
}

TEST_CASE("A simulated command reaches only a client that asked for simulated commands") {
  Server s;
  const std::int64_t sim = s.append(command("cmd-sim", "turn", 1, Mode::kSimulated));
  const std::int64_t live = s.append(command("cmd-live", "turn", 1));
  {
    test::WsClient ws("127.0.0.1", s.port(), "/api/v1/commands/stream?after=0");
    auto m = ws.read(5s);
    REQUIRE(m);
    CHECK(json::parse(*m)["seq"] == live);  // the simulated one before it was skipped
    CHECK_FALSE(ws.read(300ms));
  }
  {
    test::WsClient ws("127.0.0.1", s.port(), "/api/v1/commands/stream?after=0&mode=simulated");
    auto m = ws.read(5s);
    REQUIRE(m);
    CHECK(json::parse(*m)["seq"] == sim);
    CHECK(json::parse(*m)["mode"] == "simulated");
    CHECK_FALSE(ws.read(300ms));
  }
  {
    test::WsClient ws("127.0.0.1", s.port(), "/api/v1/commands/stream?after=0&mode=live,simulated");
    REQUIRE(ws.read(5s));
    REQUIRE(ws.read(5s));
  }
  // With the reference client: a live-only client never executes it.
  NavClientOptions o;
  o.url = s.url();
  o.after = 0;
  o.step = 10ms;
  o.once = true;
  NavClient client(o);
  Observer seen;
  seen.attach(client);
  std::thread t([&] { REQUIRE(client.run().ok()); });
  t.join();
  REQUIRE(seen.deliveries.size() == 1);
  CHECK(seen.deliveries[0].command_id == "cmd-live");
  s.settle();
  CHECK(json::parse(s.get("/api/v1/commands/cmd-sim").body)["status"] == "issued");
  CHECK(json::parse(s.get("/api/v1/commands?mode=simulated").body)["commands"].size() == 1);
  CHECK(s.get("/api/v1/commands/stream").status == 400);  // not an upgrade
  CHECK_THROWS(test::WsClient("127.0.0.1", s.port(), "/api/v1/commands/stream?mode=dream"));
}

TEST_CASE("A stop is delivered at once, acknowledged, and cancels the running command") {
  Server s;
  NavClientOptions o;
  o.url = s.url();
  o.step = 5s;  // the command would run 15 s: only the stop ends it
  NavClient client(o);
  Observer seen;
  seen.attach(client);
  std::thread t([&] { REQUIRE(client.run().ok()); });
  wait_connected(client);
  s.append(command("cmd-1", "go_to", 3));
  REQUIRE(seen.wait_reports(1));  // accepted, now in its first step
  const auto appended = std::chrono::steady_clock::now();
  const std::int64_t stop_seq = s.append(stop_event("stop-2", {"cmd-1"}));
  REQUIRE(seen.wait_reports(4, 3s));
  client.stop();
  t.join();
  CHECK(seen.lines() == std::vector<std::string>{"accepted cmd-1 201",
                                                 "accepted stop-2 stopping 201",
                                                 "cancelled cmd-1 stopped 201", "done stop-2 201"});
  REQUIRE(seen.deliveries.size() == 2);
  CHECK(seen.deliveries[1].seq == stop_seq);
  const double ms =
      std::chrono::duration<double, std::milli>(seen.deliveries[1].received - appended).count();
  WARN("stop append → delivery on the command stream: " << ms << " ms (one sample)");
  CHECK(ms < 1000);
  s.settle();
  CHECK(json::parse(s.get("/api/v1/commands/cmd-1").body)["status"] == "cancelled");
  CHECK(json::parse(s.get("/api/v1/commands/cmd-1").body)["stopped_by"] == "stop-2");
  CHECK(json::parse(s.get("/api/v1/commands/stop-2").body)["status"] == "done");
}

TEST_CASE("The reference client fails the actions it is told to and reconnects after a drop") {
  Server s;
  NavClientOptions o;
  o.url = s.url();
  o.step = 10ms;
  o.fail_actions = {"bring"};
  NavClient client(o);
  Observer seen;
  seen.attach(client);
  std::thread t([&] { REQUIRE(client.run().ok()); });
  wait_connected(client);
  s.append(command("cmd-1", "bring", 2));
  REQUIRE(seen.wait_reports(3));
  client.stop();
  t.join();
  CHECK(seen.lines() == std::vector<std::string>{"accepted cmd-1 201",
                                                 "progress cmd-1 step1 cup1 201",
                                                 "failed cmd-1 simulated failure of bring 201"});
  s.settle();
  CHECK(json::parse(s.get("/api/v1/commands/cmd-1").body)["status"] == "failed");
}

TEST_CASE("The reference client picks up after the last seq it saw when the server comes back") {
  test::TempDir dir;
  LogOptions lo;
  lo.path = dir.file("log.db");
  lo.checkpoint_every = 0;
  auto log = EventLog::open(lo, test::catalogue());
  REQUIRE(log.ok());
  ReducerHost host(**log);
  host.add(std::make_unique<CommandsProjection>());
  REQUIRE(host.start().ok());
  ApiOptions ao;
  ao.port = 0;
  auto api = std::make_unique<ApiServer>(ao, **log, &host);
  REQUIRE(api->start().ok());
  const std::uint16_t port = api->port();

  NavClientOptions o;
  o.url = "http://127.0.0.1:" + std::to_string(port);
  o.step = 10ms;
  o.reconnect_delay = 50ms;
  NavClient client(o);
  Observer seen;
  seen.attach(client);
  std::thread t([&] { REQUIRE(client.run().ok()); });
  wait_connected(client);
  REQUIRE((*log)->append({command("cmd-1", "turn", 1)}).ok());
  REQUIRE(seen.wait_reports(3));
  api.reset();                                                  // the socket drops
  REQUIRE((*log)->append({command("cmd-2", "turn", 1)}).ok());  // issued while away
  ao.port = port;
  api = std::make_unique<ApiServer>(ao, **log, &host);
  REQUIRE(api->start().ok());
  REQUIRE(seen.wait_reports(6));
  client.stop();
  t.join();
  CHECK(client.connects() >= 2);
  REQUIRE(seen.deliveries.size() == 2);  // no duplicate of cmd-1
  CHECK(seen.deliveries[1].command_id == "cmd-2");
  api.reset();
  host.stop();
}

namespace {

// A one-thread HTTP server on a raw socket: answers each request with `status`, records bodies.
class WebhookReceiver {
 public:
  explicit WebhookReceiver(int status) : status_(status) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    REQUIRE(fd_ >= 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    REQUIRE(bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    REQUIRE(listen(fd_, 8) == 0);
    socklen_t n = sizeof a;
    getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { loop(); });
  }
  ~WebhookReceiver() {
    shutdown(fd_, SHUT_RDWR);
    close(fd_);
    thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/hook"; }
  bool wait(size_t n, std::chrono::milliseconds timeout = 10s) {
    std::unique_lock lock(mu_);
    return cv_.wait_for(lock, timeout, [&] { return requests_.size() >= n; });
  }
  std::vector<std::string> requests() {
    std::lock_guard lock(mu_);
    return requests_;
  }

 private:
  void loop() {
    for (;;) {
      int c = accept(fd_, nullptr, nullptr);
      if (c < 0) return;
      std::string in;
      char buf[4096];
      size_t need = std::string::npos;
      while (need == std::string::npos || in.size() < need) {
        ssize_t k = read(c, buf, sizeof buf);
        if (k <= 0) break;
        in.append(buf, static_cast<size_t>(k));
        const size_t end = in.find("\r\n\r\n");
        if (end != std::string::npos && need == std::string::npos) {
          size_t len = 0;
          const size_t cl = in.find("Content-Length: ");
          if (cl != std::string::npos && cl < end) len = std::stoul(in.substr(cl + 16));
          need = end + 4 + len;
        }
      }
      const std::string reply = "HTTP/1.1 " + std::to_string(status_) +
                                " X\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
      (void)!write(c, reply.data(), reply.size());
      close(c);
      std::lock_guard lock(mu_);
      requests_.push_back(in);
      cv_.notify_all();
    }
  }
  int fd_ = -1;
  std::uint16_t port_ = 0;
  int status_;
  std::thread thread_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::string> requests_;
};

}  // namespace

TEST_CASE("The webhook receives each live command in order, and counts failures") {
  Server s;
  WebhookReceiver ok(200);
  auto hook = CommandWebhook::start(s.log(), WebhookOptions{ok.url()});
  REQUIRE(hook.ok());
  const std::int64_t a = s.append(command("cmd-1", "turn", 1));
  s.append(command("cmd-sim", "turn", 1, Mode::kSimulated));
  const std::int64_t b = s.append(stop_event("stop-3", {"cmd-1"}));
  REQUIRE(ok.wait(2));
  std::this_thread::sleep_for(200ms);
  auto got = ok.requests();
  REQUIRE(got.size() == 2);  // the simulated command was not posted
  CHECK(got[0].rfind("POST /hook HTTP/1.1", 0) == 0);
  json first = json::parse(got[0].substr(got[0].find("\r\n\r\n") + 4));
  json second = json::parse(got[1].substr(got[1].find("\r\n\r\n") + 4));
  CHECK(first["seq"] == a);
  CHECK(first["payload"]["command_id"] == "cmd-1");
  CHECK(second["seq"] == b);
  CHECK(second["type"] == "command.stop");
  json st = (*hook)->status_json();
  CHECK(st["delivered"] == 2);
  CHECK(st["failed"] == 0);

  WebhookReceiver down(503);
  WebhookOptions wo{down.url()};
  wo.attempts = 3;
  wo.backoff = 10ms;
  auto failing = CommandWebhook::start(s.log(), wo);
  REQUIRE(failing.ok());
  s.append(command("cmd-4", "turn", 1));
  REQUIRE(down.wait(3));
  for (int i = 0; i < 100 && (*failing)->status_json()["failed"] != 1; ++i)
    std::this_thread::sleep_for(10ms);
  json fs = (*failing)->status_json();
  CHECK(fs["failed"] == 1);
  CHECK(fs["retries"] == 2);
  CHECK(fs["last_error"].get<std::string>().find("HTTP 503") != std::string::npos);

  CHECK(CommandWebhook::start(s.log(), WebhookOptions{"https://example.org/x"}).status().code() ==
        Status::Code::kInvalidArgument);
}

TEST_CASE("decisions/{seq} explains a fusion.result with its causes and tables") {
  Server s;
  Event cause = test::sample(1);
  const std::int64_t cause_seq = s.append(cause);
  Event fr;
  fr.type = kFusionResult;
  fr.source = "reducer:dialogue";
  fr.session = "s1";
  fr.occurred_at = kT0;
  fr.caused_by = {cause_seq};
  fr.payload = json::parse(R"({
    "turn": "t1", "trigger": "speech", "person_id": "p1",
    "action": {"value": "pick_up", "how": "spoken", "prs": 0.9,
               "candidates": [{"value": "pick_up", "prs": 0.9}]},
    "classes": {"object": {"needed": true, "value": "", "decided": false,
                           "ambiguous": ["cup1", "cup2"],
                           "candidates": [
                             {"value": "cup1", "prs": 0.41,
                              "modes": {"speech": 0.5, "pointing": 0.3, "attention": 0.4}},
                             {"value": "cup2", "prs": 0.41,
                              "modes": {"speech": 0.5, "pointing": 0.32}}]}},
    "alignment": [{"word": "that", "word_at": 1, "kind": "pointing", "seq": 7, "prs": 0.8,
                   "dt_ms": 120, "quality": 0.9, "chosen": true}],
    "missing": [], "ambiguous": ["object"],
    "outcome": "ask_which", "rule": "tie_within_margin",
    "summary": "asked which cup: cup 1 and cup 2 tie at 0.41"})");
  const std::int64_t seq = s.append(fr);
  auto r = s.get("/api/v1/decisions/" + std::to_string(seq));
  REQUIRE(r.status == 200);
  json d = json::parse(r.body);
  CHECK(d["seq"] == seq);
  CHECK(d["type"] == "fusion.result");
  CHECK(d["event"]["payload"]["rule"] == "tie_within_margin");
  REQUIRE(d["causes"].size() == 1);
  CHECK(d["causes"][0]["seq"] == cause_seq);
  CHECK(d["explanation"]["summary"] == "asked which cup: cup 1 and cup 2 tie at 0.41");
  std::string text;
  for (const auto& l : d["explanation"]["lines"]) text += l.get<std::string>() + "\n";
  INFO(text);
  CHECK(text.find("object: ambiguous between cup1, cup2") != std::string::npos);
  CHECK(text.find("candidate  speech  pointing  attention  combined") != std::string::npos);
  CHECK(text.find("cup1       0.50    0.30      0.40       0.41") != std::string::npos);
  CHECK(text.find("cup2       0.50    0.32      -          0.41") != std::string::npos);
  CHECK(text.find("\"that\" ↔ pointing #7: PRS 0.80, Δt 120 ms, quality 0.90, chosen") !=
        std::string::npos);
  CHECK(text.find("outcome: ask_which (rule tie_within_margin)") != std::string::npos);

  CHECK(s.get("/api/v1/decisions/" + std::to_string(cause_seq)).status == 404);
  CHECK(s.get("/api/v1/decisions/999").status == 404);
  CHECK(s.get("/api/v1/decisions/x").status == 400);

  const std::int64_t stop_seq = s.append(stop_event("stop-9", {}));
  json sd = json::parse(s.get("/api/v1/decisions/" + std::to_string(stop_seq)).body);
  CHECK(sd["explanation"]["summary"].get<std::string>().find("preempting nothing") !=
        std::string::npos);
}

// Not a check (hidden, run by name): the time from appending a command.stop to its arrival on a
// live command stream, for the figures in the issue note. The lead's benchmark supersedes it.
TEST_CASE("Stop append to command-stream delivery latency", "[.latency]") {
  Server s;
  test::WsClient ws("127.0.0.1", s.port(), "/api/v1/commands/stream");
  std::vector<double> ms;
  for (int i = 0; i < 200; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    s.append(stop_event("stop-" + std::to_string(i), {}));
    auto m = ws.read(5s);
    REQUIRE(m);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  WARN("stop append→delivery over 200 stops: p50 " << ms[100] << " ms, p99 " << ms[197]
                                                   << " ms, max " << ms.back() << " ms");
}
