// TLS on a non-loopback bind (issue 11): the real `hri serve --bind 0.0.0.0` with a self-signed
// certificate made at test time by the `openssl` command, reached over 127.0.0.1 with real
// OpenSSL clients: HTTPS and WSS over the same routes and access checks, untrusting clients and
// plain HTTP refused without an answer while the server keeps serving, bad TLS files refused at
// start-up naming the file, and `hri nav-client --ca` executing a command over wss.
#include <signal.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "api/nav_client.h"
#include "tests/integration/hri_process.h"
#include "tests/integration/http_call.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;

namespace {

// A self-signed certificate for CN=localhost, IP 127.0.0.1 and DNS localhost, and its key.
struct SelfSigned {
  std::string cert;
  std::string key;
};

// Makes one with the `openssl` command; false (the test then skips, saying so) when it cannot.
bool make_self_signed(const TempDir& dir, const std::string& name, SelfSigned* out) {
  out->cert = dir.file(name + ".crt");
  out->key = dir.file(name + ".key");
  const std::string cmd =
      "openssl req -x509 -newkey rsa:2048 -nodes -subj /CN=localhost -addext "
      "subjectAltName=IP:127.0.0.1,DNS:localhost -days 2 -keyout '" +
      out->key + "' -out '" + out->cert + "' > '" + dir.file(name + ".log") + "' 2>&1";
  if (std::system(cmd.c_str()) == 0) return true;
  WARN("SKIPPED: the openssl command could not make a self-signed certificate (" + cmd + ")");
  return false;
}

std::string write_config(const TempDir& dir, const nlohmann::json& config) {
  const std::string path = dir.file("config.json");
  std::ofstream(path) << config.dump();
  return path;
}

// `hri serve --bind 0.0.0.0` with the certificate, on an ephemeral port, reached as 127.0.0.1.
std::vector<std::string> tls_serve_args(const TempDir& dir, const SelfSigned& pki,
                                        const std::string& auth = "off") {
  return {"--db",         dir.file("hri.db"),
          "--schema-dir", schema_dir(),
          "--bind",       "0.0.0.0",
          "--auth",       auth,
          "--config",     write_config(dir, {{"tls_cert", pki.cert}, {"tls_key", pki.key}})};
}

Result<HttpAnswer> https_get(std::uint16_t port, const std::string& target,
                             const std::string& ca_file) {
  HttpUrl url;
  url.host = "127.0.0.1";
  url.port = std::to_string(port);
  url.tls = true;
  url.ca_file = ca_file;
  return http_exchange(url, "GET", target, "", std::chrono::seconds(10));
}

nlohmann::json sample_event(int n) {
  return {{"type", "test.sample"},
          {"occurred_at", 1'700'000'000'000'000 + n},
          {"source", "tls-test"},
          {"session", "tls"},
          {"payload", {{"n", n}}}};
}

// A child `hri ARGS...` whose output is read while it runs.
class HriChild {
 public:
  explicit HriChild(const std::vector<std::string>& args) {
    if (pipe(fds_) != 0) throw std::runtime_error("pipe failed");
    pid_ = hri::test::detail::spawn(args, fds_[1]);
    close(fds_[1]);
  }
  ~HriChild() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    close(fds_[0]);
  }
  HriChild(const HriChild&) = delete;
  HriChild& operator=(const HriChild&) = delete;

  // Reads until `text` appears in the output or `timeout` passes (or the child's output ends).
  bool wait_for(const std::string& text, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (out_.find(text) == std::string::npos && std::chrono::steady_clock::now() < deadline)
      if (!hri::test::detail::read_some(fds_[0], &out_, std::chrono::milliseconds(100)))
        return out_.find(text) != std::string::npos;
    return out_.find(text) != std::string::npos;
  }
  // Waits for the exit (killing the child after `timeout`); the exit code, -1 when killed.
  int wait_exit(std::chrono::milliseconds timeout) {
    wait_for("\x01never\x01", timeout);  // reads everything until EOF or the timeout
    if (pid_ <= 0) return -1;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) != pid_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status, 0);
    }
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  const std::string& output() const { return out_; }

 private:
  pid_t pid_ = -1;
  int fds_[2] = {-1, -1};
  std::string out_;
};

}  // namespace

TEST_CASE("TlsOnANonLoopbackBindServesHttpsAndWssWithAccessControl", "[integration][tls]") {
  TempDir dir;
  SelfSigned pki;
  if (!make_self_signed(dir, "server", &pki)) return;
  HriServer server(tls_serve_args(dir, pki, "on"));
  CHECK_THAT(server.output(), Catch::Contains("listening on https://0.0.0.0:"));
  std::string secret;
  std::ifstream(dir.file("hri.db") + ".admin-token") >> secret;
  REQUIRE(secret.rfind("hri_", 0) == 0);

  auto health = call_tls(server, pki.cert, "GET", "/api/v1/health", nullptr, 200);
  CHECK(health["tls"] == true);
  CHECK(health["status"] == "ok");
  // The access checks are the same over TLS: no token, no events.
  call_tls(server, pki.cert, "GET", "/api/v1/events", nullptr, 401);

  // WSS: the event stream delivers an event posted over HTTPS.
  WsOptions wss;
  wss.tls_ca = pki.cert;
  WsClient stream("127.0.0.1", server.port(),
                  "/api/v1/stream?type=test.sample&after=0&token=" + secret, wss);
  auto posted = call_tls(server, pki.cert, "POST", "/api/v1/events", sample_event(7), 201, secret);
  const std::int64_t seq = posted["seqs"][0].get<std::int64_t>();
  auto message = stream.read(std::chrono::seconds(10));
  REQUIRE(message.has_value());
  auto event = nlohmann::json::parse(*message);
  CHECK(event["seq"] == seq);
  CHECK(event["payload"]["n"] == 7);
  CHECK(event["source"].get<std::string>().rfind("token:", 0) == 0);
  // Without a token the upgrade is refused (401) after a successful TLS handshake.
  CHECK_THROWS_WITH(WsClient("127.0.0.1", server.port(), "/api/v1/stream?after=0", wss),
                    Catch::Contains("401"));
  CHECK(server.stop_with(SIGTERM) == 0);
}

TEST_CASE("TlsRefusesUntrustingClientsAndPlainHttpWithoutAnAnswerAndKeepsServing",
          "[integration][tls]") {
  TempDir dir;
  SelfSigned pki, stranger;
  if (!make_self_signed(dir, "server", &pki) || !make_self_signed(dir, "stranger", &stranger))
    return;
  HriServer server(tls_serve_args(dir, pki));

  // A client that trusts another certificate, or only the system's store, fails its handshake.
  auto other = https_get(server.port(), "/api/v1/health", stranger.cert);
  REQUIRE_FALSE(other.ok());
  CHECK_THAT(other.status().message(), Catch::StartsWith("handshake "));
  CHECK_THAT(other.status().message(), Catch::Contains("certificate verify failed"));
  auto system = https_get(server.port(), "/api/v1/health", "");
  REQUIRE_FALSE(system.ok());
  CHECK_THAT(system.status().message(), Catch::Contains("certificate verify failed"));
  WsOptions untrusting;
  untrusting.tls_ca = stranger.cert;
  CHECK_THROWS_WITH(WsClient("127.0.0.1", server.port(), "/api/v1/stream", untrusting),
                    Catch::Contains("TLS handshake"));

  // Plain HTTP on the TLS port gets no HTTP answer (the connection just ends).
  bool answered = false;
  std::string why;
  try {
    auto r = http_request("127.0.0.1", server.port(), "GET", "/api/v1/health", "", {},
                          std::chrono::seconds(15));
    answered = r.status != 0;
    why = std::to_string(r.status) + " " + r.body;
  } catch (const std::exception& e) {
    why = e.what();
  }
  INFO("plain HTTP on the TLS port: " << why);
  CHECK_FALSE(answered);

  // The server keeps serving, and said why each handshake failed.
  auto health = call_tls(server, pki.cert, "GET", "/api/v1/health", nullptr, 200);
  CHECK(health["tls"] == true);
  CHECK(server.stop_with(SIGTERM) == 0);
  CHECK_THAT(server.output(), Catch::Contains("TLS handshake with 127.0.0.1:"));
  CHECK_THAT(server.output(), Catch::Contains("plain HTTP to this https port"));
}

TEST_CASE("ServeRefusesUnusableTlsFilesAtStartUpNamingTheFile", "[integration][tls]") {
  TempDir dir;
  SelfSigned pki, stranger;
  if (!make_self_signed(dir, "server", &pki) || !make_self_signed(dir, "stranger", &stranger))
    return;
  const std::string not_pem = dir.file("not-pem.crt");
  std::ofstream(not_pem) << "this is no certificate\n";
  const std::string missing = dir.file("missing.crt");
  struct Case {
    nlohmann::json config;
    std::string says;
  };
  const std::vector<Case> cases = {
      {{{"tls_cert", missing}, {"tls_key", pki.key}}, "tls_cert " + missing + " cannot be read"},
      {{{"tls_cert", not_pem}, {"tls_key", pki.key}},
       "tls_cert " + not_pem + " holds no PEM certificate"},
      {{{"tls_cert", pki.cert}, {"tls_key", pki.cert}},
       "tls_key " + pki.cert + " holds no unencrypted PEM private key"},
      {{{"tls_cert", pki.cert}, {"tls_key", stranger.key}},
       "tls_key " + stranger.key + " does not match the certificate in tls_cert " + pki.cert},
      {{{"tls_cert", pki.cert}}, "tls_cert and tls_key go together"},
  };
  for (const Case& c : cases) {
    auto r =
        run_hri({"serve", "--port", "0", "--source", "none", "--auth", "off", "--db",
                 dir.file("hri.db"), "--bind", "0.0.0.0", "--config", write_config(dir, c.config)},
                std::chrono::seconds(60));
    INFO(c.config.dump() << "\n" << r.out);
    CHECK(r.exit_code != 0);
    CHECK_THAT(r.out, Catch::Contains(c.says));
    CHECK_THAT(r.out, !Catch::Contains("listening on"));
  }
}

TEST_CASE("NavClientWithCaReceivesACommandOverWssAndReportsOverHttps", "[integration][tls]") {
  TempDir dir;
  SelfSigned pki;
  if (!make_self_signed(dir, "server", &pki)) return;
  HriServer server(tls_serve_args(dir, pki));
  const std::string url = "https://127.0.0.1:" + std::to_string(server.port());
  HriChild nav({"nav-client", "--url", url, "--ca", pki.cert, "--once", "--step-ms", "10"});
  REQUIRE(nav.wait_for("connected: wss://127.0.0.1:", std::chrono::seconds(30)));
  // A stop from the dashboard's route becomes command.stop at once; the client acknowledges it.
  auto stop =
      call_tls(server, pki.cert, "POST", "/api/v1/commands/stop", {{"by", "tls-test"}}, 202);
  CHECK(stop["seq"].get<std::int64_t>() > 0);
  CHECK(nav.wait_exit(std::chrono::seconds(30)) == 0);
  INFO(nav.output());
  CHECK_THAT(nav.output(), Catch::Contains("accepted stop-"));
  CHECK_THAT(nav.output(), Catch::Contains("done stop-"));
  CHECK_THAT(nav.output(), !Catch::Contains("refused"));
  auto commands = call_tls(server, pki.cert, "GET", "/api/v1/commands?status=done", nullptr, 200);
  REQUIRE(commands["commands"].size() == 1);
  CHECK(commands["commands"][0]["kind"] == "stop");

  // An unreadable --ca stops the client at once, naming the file.
  auto bad_ca = run_hri({"nav-client", "--url", url, "--ca", dir.file("none.pem"), "--once"},
                        std::chrono::seconds(30));
  CHECK(bad_ca.exit_code == 1);
  CHECK_THAT(bad_ca.out, Catch::Contains("ca file " + dir.file("none.pem") + " cannot be read"));
  // Without --ca (the system's store) the client cannot reach the server, and says why.
  HriChild untrusting({"nav-client", "--url", url, "--once"});
  CHECK(untrusting.wait_for("certificate verify failed", std::chrono::seconds(30)));
  CHECK(server.stop_with(SIGTERM) == 0);
}
