// The HTTP/1.1 + WebSocket API on one port (Boost.Beast stays inside api/*.cpp).
//
//   GET  /api/v1/health                    status, version, last seq, sensor state
//   POST /api/v1/events                    one event or an array; returns the assigned seqs
//   GET  /api/v1/events?after=&limit=&type=&user=&from=&to=   paged
//   GET  /api/v1/schema                    every event type with its JSON schema
//   GET  /api/v1/projections/{name}        a reducer's state snapshot
//   WS   /api/v1/stream?after=SEQ&type=…   catch-up then live, one event per text message
//   GET  /api/v1/utterances/{seq}.wav      a robot.say spoken (api/speech.h, api/README.md)
//   POST /api/v1/audio                     recognise a WAV utterance
//   POST /api/v1/users/{id}/word_map/training   learn a person's word map from read prompts
//   POST /api/v1/replays, GET /api/v1/replays[/{id}]   replay jobs (api/replay.h)
//   WS   /api/v1/replays/{id}/stream       a replay job's progress, then its result
//   GET  /api/v1/commands?status=&mode=&limit=   commands, newest first ("commands" projection)
//   GET  /api/v1/commands/{id}             one command with its lifecycle reports
//   POST /api/v1/commands/{id}/accepted|progress|done|failed|cancelled   a lifecycle report
//   WS   /api/v1/commands/stream?after=SEQ&mode=live&reports=0   commands for a navigation stack
//   GET  /api/v1/decisions/{seq}           a decision with its causes and a readable explanation
//   GET, POST /api/v1/objects              the world model's objects (api/README.md "World model")
//   GET, PUT, DELETE /api/v1/objects/{id}  one object (PUT: object.registered or object.moved)
//   GET, POST /api/v1/places               named places; GET, PUT, DELETE /api/v1/places/{name}
//   GET, POST /api/v1/tokens, DELETE /api/v1/tokens/{id}   access tokens (admin; api/auth.h)
//   POST /api/v1/commands/cancel           operator.request cancel: the running command is
//   cancelled GET  /…                                static files of the dashboard (web/)
//
// Errors are JSON: {"error":{"code":…,"message":…,"field":…}}.
//
// Thread-safety: start() and stop() from one thread (the server's main); the server runs its own
// I/O threads. The EventLog and ReducerHost must outlive the ApiServer.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "storage/event_log.h"
#include "storage/events/status.h"
#include "storage/reducer_host.h"

namespace hri {
class HandTeacher;
class PeopleService;
class ReplayService;
class SpeechService;
namespace api {
class TokenStore;
}
}  // namespace hri

namespace hri {

struct ApiOptions {
  std::string bind = "127.0.0.1";  // address to listen on
  std::uint16_t port = 8080;       // 0: an ephemeral port (see ApiServer::port())
  int threads = 2;                 // I/O threads
  size_t body_limit = 4 << 20;     // bytes; a larger request body gets 413
  size_t max_batch = 10000;        // events in one POST; more gets 413
  size_t page_limit = 10000;       // largest ?limit= on GET /events
  size_t ws_queue_limit = 10000;   // events a stream client may fall behind before it is closed
  std::string web_root;            // folder of static files served at / (empty: none)
  std::string version;             // reported by /health
  // More fields for /health (the perception source's state); called on an I/O thread, so it
  // must be thread-safe and quick. Unset: none.
  std::function<nlohmann::json()> health_extra;
  // Turns demonstrations into posture templates and gesture definitions for the teaching routes
  // (api/teaching.h). Unset: those POSTs answer 503.
  std::shared_ptr<HandTeacher> teacher;
  // Renders robot.say audio and recognises uploaded utterances for the speech routes
  // (api/speech.h). Unset: those routes answer 503.
  std::shared_ptr<SpeechService> speech;
  // Runs replay jobs for the replay routes (api/replay.h). Unset: those routes answer 503.
  std::shared_ptr<ReplayService> replay;
  // Turns uploaded images and live captures into face templates for the people routes
  // (api/people.h). Unset: POST /api/v1/users/{id}/faces answers 503.
  std::shared_ptr<PeopleService> people;
  // Access control (api/auth.h, README "Access"): the tokens that may use the API. Unset: no
  // access control (tests, and `auth: "off"` in the configuration).
  std::shared_ptr<api::TokenStore> tokens;
  // WS /api/v1/commands/stream (api/README.md "Heartbeat and stop acknowledgement"): the server
  // pings every nav_heartbeat/2; a live-mode client that answers nothing for nav_heartbeat is
  // dropped, and an operator.request stop {by: "watchdog"} recorded (the dialogue turns it into
  // command.stop). A command.stop sent and not acknowledged is sent again every stop_resend.
  std::chrono::milliseconds nav_heartbeat{10000};
  std::chrono::milliseconds stop_resend{1000};
  // Whether auditors see personal payload fields; false: they read {"$hidden": true}.
  bool auditor_sees_personal = false;
  // TLS (README "Access"): PEM files of the certificate chain (the server's first) and its
  // unencrypted private key. Set: every connection is HTTPS / WSS (TLS 1.2 or later) over the
  // same routes and access checks; a failed handshake is one line on stderr and the connection
  // closes. Empty: plain HTTP / WS.
  std::string tls_cert;
  std::string tls_key;
};

// Whether `cert` and `key` would serve TLS: both readable, PEM, the key unencrypted and matching
// the certificate. InvalidArgument naming the file (field /tls_cert or /tls_key) otherwise.
// ApiServer::start() checks the same; this lets start-up refuse before the server listens.
Status check_tls_files(const std::string& cert, const std::string& key);

class ApiServer {
 public:
  ApiServer(ApiOptions options, EventLog& log, ReducerHost* host);
  ~ApiServer();  // stop()
  ApiServer(const ApiServer&) = delete;
  ApiServer& operator=(const ApiServer&) = delete;

  // Binds and starts the I/O threads. Fails with IoError naming the address when it cannot bind,
  // and as check_tls_files() when the TLS files do not serve.
  Status start();
  // The bound port (useful with port 0).
  std::uint16_t port() const;
  // Stops accepting, closes streams with "server shutting down", finishes in-flight requests,
  // joins the I/O threads. Idempotent.
  void stop();

  class Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace hri
