// The `hri` command line: serve, verify, export, eval (README "CLI").
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "api/api_server.h"
#include "api/auth.h"
#include "api/nav_client.h"
#include "perception/hands/posture_eval.h"
#include "perception/pipeline.h"
#include "perception/sim/scenario.h"
#include "perception/sources/freenect_capture.h"
#include "perception/sources/record_command.h"
#include "perception/vision/vision_eval.h"
#include "server/command_webhook.h"
#include "server/config.h"
#include "server/emotion_command.h"
#include "server/emotion_wiring.h"
#include "server/eval.h"
#include "server/hands_wiring.h"
#include "server/memory_status.h"
#include "server/people_wiring.h"
#include "server/reducers.h"
#include "server/replay.h"
#include "server/sensing.h"
#include "server/sim_scene.h"
#include "server/speech_training.h"
#include "server/speech_wiring.h"
#include "storage/chain.h"
#include "storage/event_log.h"
#include "storage/events/foundation_events.h"
#include "storage/reducer_host.h"

#ifndef HRI_VERSION
#define HRI_VERSION "0.0.0"
#endif
#ifndef HRI_SOURCE_DIR
#define HRI_SOURCE_DIR "."
#endif

namespace hri {
namespace {

constexpr char kUsage[] =
    "usage: hri COMMAND [OPTIONS]\n"
    "\n"
    "commands:\n"
    "  serve   [--db PATH] [--bind ADDR] [--port N] [--config FILE] [--web-root DIR] [--schema-dir "
    "DIR]\n"
    "          [--source auto|none|kinect|fakenect:DIR|recorded:DIR|sim:SCENARIO]\n"
    "          [--speaker ALSA_DEVICE] [--mic ALSA_DEVICE]   speak robot.say / listen (off)\n"
    "          [--auth on|off]   access tokens (README \"Access\"; default on)\n"
    "          run the server (defaults: ./var/hri.db, 127.0.0.1:8080, source auto: a Kinect, or\n"
    "          the bundled demo scenario into ./var/demo.db); SIGINT/SIGTERM stop it cleanly\n"
    "  verify  --db PATH [--key PUBKEY]\n"
    "          check the hash chain, signed checkpoints and invariants; last line 'verified N "
    "events'\n"
    "  export  --db PATH [--from SEQ] [--to SEQ] --out FILE\n"
    "          write a self-contained log of a seq range that 'hri verify' accepts\n"
    "  replay  --db PATH [--from SEQ] [--to SEQ] [--config FILE] [--json]\n"
    "          re-derive every decision of a log or export and compare it with the recorded one;\n"
    "          last line 'replay: N decisions, M differ' (exit 1 when M > 0, 2 on an error)\n"
    "  eval    TASK [--train DIR] [--data DIR] [--json]   measure a recogniser (hri eval list)\n"
    "  speech  train --user U --prompts FILE --audio DIR [--db PATH] [--replace] [--dry-run]\n"
    "          learn a person's word map from prompts they read (profile.word_map events)\n"
    "  emotion train --data DIR --out MODEL [--seed N]\n"
    "          fit the body-posture emotion classifier (thesis 7) on a Bandai Namco-layout folder\n"
    "  posture-templates --out FILE   render the generic hand posture templates (simulator)\n"
    "  record  --source SPEC --out DIR [--frames N | --seconds S] [--fast]\n"
    "          copy frames from a source (kinect, fakenect:DIR, ...) into a recorded folder\n"
    "  nav-client [--url http://127.0.0.1:8080] [--mode live|simulated]... [--step-ms 300]\n"
    "          [--fail ACTION]... [--after SEQ] [--once] [--ca PEM]   token: $HRI_TOKEN\n"
    "          (navigation role); https:// URLs speak wss, trusting --ca (default: the system's)\n"
    "          the reference navigation stack: execute streamed commands, report their lifecycle\n"
    "  version print the version\n";

std::string build_description() {
  std::string s = "g++ " __VERSION__;
#ifdef NDEBUG
  s += ", release";
#else
  s += ", debug";
#endif
#if defined(__SANITIZE_ADDRESS__)
  s += ", asan";
#endif
  return s;
}

// Parses "--name value" pairs; flags listed in `bools` take no value.
struct Flags {
  std::map<std::string, std::string> values;
  std::string error;
};

Flags parse_flags(const std::vector<std::string>& args, const std::vector<std::string>& known) {
  Flags f;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (std::find(known.begin(), known.end(), a) == known.end()) {
      f.error = "unknown option '" + a + "'";
      return f;
    }
    if (i + 1 >= args.size()) {
      f.error = a + " needs a value";
      return f;
    }
    f.values[a] = args[++i];
  }
  return f;
}

Result<std::int64_t> to_int(const std::string& flag, const std::string& v) {
  try {
    size_t pos = 0;
    long long x = std::stoll(v, &pos);
    if (pos != v.size()) throw std::invalid_argument(v);
    return static_cast<std::int64_t>(x);
  } catch (const std::exception&) {
    return Status::InvalidArgument(flag + " takes a whole number, not '" + v + "'");
  }
}

// The builtin catalogue plus an integrator's schema folder.
Result<Catalogue> load_catalogue(const std::string& schema_dir) {
  Catalogue cat = Catalogue::builtin();
  if (schema_dir.empty()) return cat;
  Status s = cat.add_schema_dir(schema_dir);
  if (!s.ok()) return s;
  return cat;
}

int fail(const Status& s, const char* what) {
  std::fprintf(stderr, "hri %s: %s\n", what, s.to_string().c_str());
  return 1;
}

bool is_loopback(const std::string& bind) {
  return bind == "localhost" || bind == "::1" || bind.rfind("127.", 0) == 0;
}

// Access (README "Access"): the token store, the first admin token, the bind rule.
Status setup_access(const Config& cfg, ApiOptions* ao) {
  // TLS: the files are checked now, so a bad one stops start-up before the server listens.
  if (!cfg.tls_cert.empty()) {
    if (Status s = check_tls_files(cfg.tls_cert, cfg.tls_key); !s.ok()) return s;
    ao->tls_cert = cfg.tls_cert;
    ao->tls_key = cfg.tls_key;
  }
  if (!is_loopback(cfg.bind) && cfg.tls_cert.empty() && !cfg.insecure_bind) {
    return Status::InvalidArgument("binding to " + cfg.bind +
                                       " (not loopback) needs TLS: set tls_cert and tls_key, or "
                                       "insecure_bind: true to override",
                                   "/bind");
  }
  if (cfg.auth == "off") {
    std::printf("hri: access control is off (auth: off): every client may use every route\n");
    return Status::Ok();
  }
  const std::string tokens_path =
      cfg.tokens_file.empty() ? cfg.db + ".tokens.json" : cfg.tokens_file;
  auto store = api::TokenStore::open(tokens_path);
  if (!store.ok()) return store.status();
  if (!(*store)->has_admin()) {
    const std::string admin_path =
        cfg.admin_token_file.empty() ? cfg.db + ".admin-token" : cfg.admin_token_file;
    auto made = (*store)->create("admin (first start)", api::Role::kAdmin);
    if (!made.ok()) return made.status();
    const int fd = ::open(admin_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (fd < 0) return Status::IoError("cannot write the admin token to " + admin_path);
    (void)::fchmod(fd, 0600);
    const std::string line = made->secret + "\n";
    const bool ok = ::write(fd, line.data(), line.size()) == static_cast<ssize_t>(line.size());
    ::close(fd);
    if (!ok) return Status::IoError("cannot write the admin token to " + admin_path);
    std::printf("hri: admin token written to %s (readable only by this user)\n",
                admin_path.c_str());
  }
  std::printf("hri: access control on, tokens in %s\n", tokens_path.c_str());
  ao->tokens = std::shared_ptr<api::TokenStore>(std::move(*store));
  ao->auditor_sees_personal = cfg.auditor_sees_personal;
  return Status::Ok();
}

int cmd_serve(const std::vector<std::string>& args) {
  limit_malloc_arenas();  // before any thread (memory_status.h says why)
  Flags f = parse_flags(args, {"--db", "--bind", "--port", "--config", "--web-root", "--schema-dir",
                               "--source", "--speaker", "--mic", "--auth"});
  if (!f.error.empty()) {
    std::fprintf(stderr, "hri serve: %s\n%s", f.error.c_str(), kUsage);
    return 2;
  }
  Config cfg;
  cfg.web_root = std::string(HRI_SOURCE_DIR) + "/web";
  if (f.values.count("--config")) {
    auto c = Config::from_file(f.values["--config"], cfg);
    if (!c.ok()) return fail(c.status(), "serve");
    cfg = *c;
  }
  if (f.values.count("--db")) cfg.db = f.values["--db"];
  if (f.values.count("--bind")) cfg.bind = f.values["--bind"];
  if (f.values.count("--web-root")) cfg.web_root = f.values["--web-root"];
  if (f.values.count("--schema-dir")) cfg.schema_dir = f.values["--schema-dir"];
  if (f.values.count("--source")) cfg.source = f.values["--source"];
  if (f.values.count("--speaker")) cfg.speaker = f.values["--speaker"];
  if (f.values.count("--mic")) cfg.mic = f.values["--mic"];
  if (f.values.count("--auth")) cfg.auth = f.values["--auth"];
  if (f.values.count("--port")) {
    auto p = to_int("--port", f.values["--port"]);
    if (!p.ok() || *p < 0 || *p > 65535) {
      std::fprintf(stderr, "hri serve: --port takes 0..65535\n");
      return 2;
    }
    cfg.port = static_cast<int>(*p);
  }
  auto checked = Config::from_json(cfg.to_json());
  if (!checked.ok()) return fail(checked.status(), "serve");

  auto cat = load_catalogue(cfg.schema_dir);
  if (!cat.ok()) return fail(cat.status(), "serve");

  // The source decides the log: the auto fallback's demo never writes into a robot's own log.
  SourceOptions so;
  so.seed = static_cast<std::uint64_t>(cfg.sim_seed);
  so.realtime = cfg.source_realtime;
  so.loop = cfg.source_loop;
  so.data_root = cfg.data_root;
  auto plan = plan_source(cfg.source, so);
  if (!plan.ok()) return fail(plan.status(), "serve");
  if (plan->demo) cfg.db = cfg.demo_db;

  // Signals go to sigwait below, not to whichever thread happens to run.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  signal(SIGPIPE, SIG_IGN);
  // Past a file-size limit, writes must fail with EFBIG (a clear append error), not kill us.
  signal(SIGXFSZ, SIG_IGN);

  LogOptions lo;
  lo.path = cfg.db;
  lo.signing_key_path = cfg.signing_key;
  lo.queue_capacity = static_cast<size_t>(cfg.queue_capacity);
  lo.max_group_events = static_cast<size_t>(cfg.max_group_events);
  lo.checkpoint_every = cfg.checkpoint_every;
  lo.subscription_buffer = static_cast<size_t>(cfg.ws_queue_limit);
  // The reducers first: a command table that cannot work stops the server before it writes.
  std::vector<std::unique_ptr<Reducer>> reducers;
  try {
    reducers = make_reducers(cfg);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hri serve: %s\n", e.what());
    return 1;
  }
  auto log = EventLog::open(lo, *cat);
  if (!log.ok()) return fail(log.status(), "serve");

  const Micros started_at = now_micros();
  Event started;
  started.type = kServerStarted;
  started.source = "server";
  started.session = "server";
  started.occurred_at = started_at;
  started.payload = ServerStarted{HRI_VERSION,
                                  build_description(),
                                  cfg.hash(),
                                  cfg.to_json(),
                                  static_cast<std::int64_t>(getpid()),
                                  (*log)->signing_key_id()};
  if (auto r = (*log)->append({started}); !r.ok()) return fail(r.status(), "serve");

  ReducerHostOptions ho;
  ho.checkpoint_every = cfg.reducer_checkpoint_every;
  ReducerHost host(**log, ho);
  for (auto& r : reducers) host.add(std::move(r));
  if (Status s = host.start(); !s.ok()) return fail(s, "serve");

  // The robot's voice (robot.say audio for the API, and the speaker when configured), the
  // recogniser (loading on its own thread) and the live microphone; a missing device is reported
  // in /health, never fatal. Before perception, which hands it the source's audio.
  SpeechSettings ss;
  ss.voice = cfg.voice;
  ss.rate_wpm = static_cast<int>(cfg.voice_rate_wpm);
  ss.cache_bytes = cfg.voice_cache_bytes;
  ss.speaker = cfg.speaker;
  ss.mic = cfg.mic;
  ss.recognise = cfg.speech_recognition;
  auto speech = SpeechWiring::create(**log, ss);
  if (!speech.ok()) {
    host.stop();
    return fail(speech.status(), "serve");
  }

  // The emotion model (issue 10): without one, /health says "no model" and nothing is guessed.
  // Its follower turns body.skeleton events into emotion.estimate (server/emotion_wiring.h).
  auto emotion = EmotionWiring::create(**log, cfg.emotion_model);
  if (emotion.ok()) {
    if (Status s = (*emotion)->start(); !s.ok()) emotion = s;
  }
  if (!emotion.ok()) {
    (*speech)->stop();
    host.stop();
    return fail(emotion.status(), "serve");
  }

  // Perception first, so the API's health report can read its state from the start.
  std::unique_ptr<Sensing> sensing;
  auto speaker = std::make_shared<std::atomic<IdentityStage*>>(nullptr);
  if (plan->source) {
    PerceptionOptions po;
    po.session = "sensing-" + new_uuid_v7().substr(0, 8);
    po.stall_after_s = static_cast<double>(cfg.stall_after_ms) / 1000.0;
    po.identity.enabled = cfg.identification;
    // The simulator's truth joints stand in for a skeleton tracker when there is an emotion
    // model to read them (issue 10); 5 a second is the emotion stage's candidate rate.
    if ((plan->spec.rfind("sim:", 0) == 0 || plan->demo) && !cfg.emotion_model.empty())
      po.sim_skeleton_hz = 5;
    ClipOrigin origin;
    origin.source = plan->spec.rfind("sim:", 0) == 0 ? "simulator" : "microphone";
    origin.mode = plan->source->mode();
    origin.session = po.session;
    // Speech is the identified person's when exactly one person is in view and identified:
    // their words are then sealed with their key (and erased with them).
    po.on_audio = [w = speech->get(), origin, speaker](AudioClip clip) {
      ClipOrigin o = origin;
      if (IdentityStage* id = speaker->load())
        if (std::string user = id->sole_user(); !user.empty()) o.user_id = std::move(user);
      (void)w->hear(std::move(clip), o);
    };
    // A simulated room's objects and places stand for what an operator registers at home.
    if (plan->spec.rfind("sim:", 0) == 0) {
      auto scene = sim::load_scenario(plan->spec.substr(4));
      auto reg = scene.ok() ? register_sim_scene(**log, *scene, po.session, plan->source->mode())
                            : Result<SceneRegistration>(scene.status());
      if (!reg.ok()) {
        (*speech)->stop();
        host.stop();
        return fail(reg.status(), "serve");
      }
      if (reg->objects + reg->places > 0)
        std::printf("hri: the simulated scene: %d objects and %d places registered\n", reg->objects,
                    reg->places);
    }
    sensing = std::make_unique<Sensing>(**log);
    if (Status s = sensing->start(std::move(plan->source), po, cfg.camera_mount); !s.ok()) {
      (*speech)->stop();
      host.stop();
      return fail(s, "serve");
    }
    speaker->store(sensing->perception()->identity());
  }

  // People: enrolment from images (a recogniser of its own, so it works without a camera), live
  // captures and learning by dialogue through perception, face image retention.
  PeopleWiringOptions pwo;
  pwo.face_image_days = static_cast<int>(cfg.face_image_days);
  auto people = PeopleWiring::create(
      **log, &host, sensing && sensing->perception() ? sensing->perception()->identity() : nullptr,
      pwo);
  if (!people.ok()) {
    if (sensing) sensing->stop();
    (*speech)->stop();
    host.stop();
    return fail(people.status(), "serve");
  }
  (*people)->start();

  // The command webhook: its own thread reading the log, never in the fusion thread's way.
  std::unique_ptr<CommandWebhook> webhook;
  if (!cfg.command_webhook.empty()) {
    auto w = CommandWebhook::start(**log, WebhookOptions{cfg.command_webhook});
    if (!w.ok()) {
      if (sensing) sensing->stop();
      (*speech)->stop();
      host.stop();
      return fail(w.status(), "serve");
    }
    webhook = std::move(w).value();
  }

  ApiOptions ao;
  if (Status s = setup_access(cfg, &ao); !s.ok()) {
    if (sensing) sensing->stop();
    (*speech)->stop();
    host.stop();
    return fail(s, "serve");
  }
  ao.bind = cfg.bind;
  ao.nav_heartbeat = std::chrono::milliseconds(cfg.nav_heartbeat_ms);
  ao.stop_resend = std::chrono::milliseconds(cfg.stop_resend_ms);
  ao.port = static_cast<std::uint16_t>(cfg.port);
  ao.threads = cfg.http_threads;
  ao.body_limit = static_cast<size_t>(cfg.body_limit);
  ao.max_batch = static_cast<size_t>(cfg.max_batch);
  ao.ws_queue_limit = static_cast<size_t>(cfg.ws_queue_limit);
  ao.web_root = cfg.web_root;
  ao.version = HRI_VERSION;
  Sensing* sensing_ptr = sensing.get();
  SpeechWiring* speech_ptr = speech->get();
  CommandWebhook* webhook_ptr = webhook.get();
  PeopleWiring* people_ptr = people->get();
  EmotionWiring* emotion_ptr = emotion->get();
  ao.health_extra = [sensing_ptr, speech_ptr, webhook_ptr, people_ptr, emotion_ptr,
                     log_ptr = log->get()]() -> nlohmann::json {
    return {{"sensor", sensing_ptr ? sensing_ptr->status_json() : nlohmann::json()},
            {"speech", speech_ptr->status_json()},
            {"people", people_ptr->status_json()},
            {"webhook", webhook_ptr ? webhook_ptr->status_json() : nlohmann::json()},
            {"emotion", emotion_ptr->status_json()},
            {"memory", memory_status_json(*log_ptr)}};
  };
  // /api/v1/health says whether this port speaks TLS.
  ao.health_extra = [inner = std::move(ao.health_extra), tls = !ao.tls_cert.empty()] {
    nlohmann::json j = inner();
    j["tls"] = tls;
    return j;
  };
  ao.speech = (*speech)->service();
  ao.people = *people;
  // Teaching from uploaded frames, recordings and trajectories works without a camera; live
  // demonstrations need the hands stage.
  ao.teacher = std::make_shared<PerceptionTeacher>(
      sensing && sensing->perception() ? sensing->perception()->hands() : nullptr);
  // Replay jobs of the API (server/replay.h) over this log and its reducers.
  auto replays = std::make_shared<ReplayJobs>(cfg, *cat, **log, &host);
  ao.replay = replays;
  ApiServer api(ao, **log, &host);
  if (Status s = api.start(); !s.ok()) {
    if (sensing) sensing->stop();
    (*speech)->stop();
    host.stop();
    return fail(s, "serve");
  }
  // The loop (issue 12): a simulated scene's commands are performed by the reference navigation
  // client, in this process, over the API as any navigation stack would; it asks for simulated
  // commands only, so nothing of the scene reaches a live robot.
  std::unique_ptr<NavClient> sim_nav;
  std::thread sim_nav_thread;
  std::string sim_nav_token;
  if (cfg.sim_navigation && plan->spec.rfind("sim:", 0) == 0) {
    NavClientOptions no;
    const bool any = cfg.bind == "0.0.0.0" || cfg.bind == "::";
    no.url = std::string(ao.tls_cert.empty() ? "http" : "https") + "://" +
             (any ? std::string("127.0.0.1") : cfg.bind) + ":" + std::to_string(api.port());
    no.ca_file = ao.tls_cert;
    no.modes = {"simulated"};
    no.step = std::chrono::milliseconds(400);
    if (ao.tokens) {
      auto made = ao.tokens->create("simulated navigation (hri serve)", api::Role::kNavigation);
      if (made.ok()) {
        no.token = made->secret;
        sim_nav_token = made->info.id;
      }
    }
    sim_nav = std::make_unique<NavClient>(no);
    sim_nav_thread = std::thread([c = sim_nav.get()] { (void)c->run(); });
    std::printf("hri: the reference navigation client performs the simulated commands\n");
  }
  std::printf("hri: %s\n", plan->message.c_str());
  std::printf("hri %s: log %s (last seq %lld), signing key %s\n", HRI_VERSION, cfg.db.c_str(),
              static_cast<long long>((*log)->last_seq()), (*log)->signing_key_id().c_str());
  std::printf("listening on %s://%s:%u\n", ao.tls_cert.empty() ? "http" : "https", cfg.bind.c_str(),
              static_cast<unsigned>(api.port()));
  std::fflush(stdout);

  int sig = 0;
  sigwait(&sigs, &sig);
  const char* reason = sig == SIGINT ? "SIGINT" : "SIGTERM";
  std::printf("hri: %s received, shutting down\n", reason);
  std::fflush(stdout);

  if (sim_nav) {
    sim_nav->stop();
    sim_nav_thread.join();
    if (!sim_nav_token.empty()) (void)ao.tokens->revoke(sim_nav_token);
  }
  if (sensing) sensing->stop();
  api.stop();
  (*people)->stop();
  (*emotion)->stop();
  replays->stop();
  if (webhook) webhook->stop();
  (*speech)->stop();
  host.stop();
  Event stopped;
  stopped.type = kServerStopped;
  stopped.source = "server";
  stopped.session = "server";
  stopped.occurred_at = now_micros();
  stopped.payload = ServerStopped{reason, stopped.occurred_at - started_at};
  if (auto r = (*log)->append({stopped}); !r.ok()) fail(r.status(), "serve");
  (*log)->close();
  std::printf("hri: stopped at seq %lld\n", static_cast<long long>((*log)->last_seq()));
  return 0;
}

int cmd_verify(const std::vector<std::string>& args) {
  Flags f = parse_flags(args, {"--db", "--key"});
  if (!f.error.empty() || !f.values.count("--db")) {
    std::fprintf(stderr, "hri verify: %s\nusage: hri verify --db PATH [--key PUBKEY]\n",
                 f.error.empty() ? "--db is required" : f.error.c_str());
    return 2;
  }
  VerifyOptions o;
  o.path = f.values["--db"];
  if (f.values.count("--key")) o.public_key = f.values["--key"];
  o.progress = [](std::int64_t n, std::int64_t seq) {
    std::fprintf(stderr, "verify: %lld events checked (seq %lld)\n", static_cast<long long>(n),
                 static_cast<long long>(seq));
  };
  auto r = verify_log(o);
  if (!r.ok()) return fail(r.status(), "verify");
  const VerifyReport& rep = *r;
  if (!rep.ok) {
    if (rep.bad_seq > 0)
      std::printf("FAILED at seq %lld: %s\n", static_cast<long long>(rep.bad_seq),
                  rep.problem.c_str());
    else
      std::printf("FAILED: %s\n", rep.problem.c_str());
    return 1;
  }
  std::printf(
      "chain: seqs %lld..%lld, %lld signed checkpoints (key %s), %lld events after the last one\n",
      static_cast<long long>(rep.first_seq), static_cast<long long>(rep.last_seq),
      static_cast<long long>(rep.checkpoints), rep.key_id.empty() ? "-" : rep.key_id.c_str(),
      static_cast<long long>(rep.unsigned_tail));
  std::printf("verified %lld events\n", static_cast<long long>(rep.events));
  return 0;
}

int cmd_export(const std::vector<std::string>& args) {
  Flags f = parse_flags(args, {"--db", "--from", "--to", "--out"});
  if (!f.error.empty() || !f.values.count("--db") || !f.values.count("--out")) {
    std::fprintf(stderr,
                 "hri export: %s\nusage: hri export --db PATH [--from SEQ] [--to SEQ] --out FILE\n",
                 f.error.empty() ? "--db and --out are required" : f.error.c_str());
    return 2;
  }
  ExportOptions o;
  o.path = f.values["--db"];
  o.out = f.values["--out"];
  for (auto [flag, dst] : {std::pair{"--from", &o.from}, {"--to", &o.to}}) {
    if (!f.values.count(flag)) continue;
    auto v = to_int(flag, f.values[flag]);
    if (!v.ok() || *v < 1) {
      std::fprintf(stderr, "hri export: %s takes a seq >= 1\n", flag);
      return 2;
    }
    *dst = *v;
  }
  o.progress = [](std::int64_t n, std::int64_t total) {
    std::fprintf(stderr, "export: %lld / %lld events\n", static_cast<long long>(n),
                 static_cast<long long>(total));
  };
  auto r = export_log(o);
  if (!r.ok()) return fail(r.status(), "export");
  std::printf("exported %lld events to %s\n", static_cast<long long>(*r), o.out.c_str());
  return 0;
}

// Exit 2: the replay could not run (1 means it ran and found differences).
int replay_error(const Status& s) {
  fail(s, "replay");
  return 2;
}

int cmd_replay(const std::vector<std::string>& args) {
  std::vector<std::string> rest;
  bool json = false;
  for (const auto& a : args) {
    if (a == "--json")
      json = true;
    else
      rest.push_back(a);
  }
  Flags f = parse_flags(rest, {"--db", "--from", "--to", "--config"});
  constexpr char kReplayUsage[] =
      "usage: hri replay --db PATH [--from SEQ] [--to SEQ] [--config FILE] [--json]\n";
  if (!f.error.empty() || !f.values.count("--db")) {
    std::fprintf(stderr, "hri replay: %s\n%s",
                 f.error.empty() ? "--db is required" : f.error.c_str(), kReplayUsage);
    return 2;
  }
  ReplayOptions o;
  if (f.values.count("--config")) {
    auto c = Config::from_file(f.values["--config"]);
    if (!c.ok()) return replay_error(c.status());
    o.cfg = *c;
  }
  for (auto [flag, dst] : {std::pair{"--from", &o.from_seq}, {"--to", &o.to_seq}}) {
    if (!f.values.count(flag)) continue;
    auto v = to_int(flag, f.values[flag]);
    if (!v.ok() || *v < 1) {
      std::fprintf(stderr, "hri replay: %s takes a seq >= 1\n", flag);
      return 2;
    }
    *dst = *v;
  }
  auto cat = load_catalogue(o.cfg.schema_dir);
  if (!cat.ok()) return replay_error(cat.status());
  o.catalogue = &*cat;
  // A progress line on stderr at most every ~5% (the replay reports every ~1% or 100 ms).
  std::int64_t shown = -1;
  auto progress = [&shown](const ReplayProgress& p) {
    if (p.total < 10000) return;
    const std::int64_t pct = p.applied * 100 / p.total;
    if (pct / 5 == shown / 5 && pct != 100) return;
    shown = pct;
    std::fprintf(stderr, "replay: %lld / %lld events (%lld%%)\n", static_cast<long long>(p.applied),
                 static_cast<long long>(p.total), static_cast<long long>(pct));
  };
  auto r = replay_log(f.values["--db"], o, progress);
  if (!r.ok()) return replay_error(r.status());
  const ReplayReport& rep = *r;
  if (json) {
    std::printf("%s\n", to_json(rep).dump(2).c_str());
  } else {
    for (const auto& d : rep.differences) {
      std::printf("%-7s seq %lld  %s  %s\n", std::string(to_string(d.kind)).c_str(),
                  static_cast<long long>(d.seq), d.type.c_str(), d.id.c_str());
      for (const auto& line : describe_difference(d)) std::printf("    %s\n", line.c_str());
    }
    if (static_cast<std::int64_t>(rep.differences.size()) < rep.mismatches())
      std::printf("(%lld more differences not shown)\n",
                  static_cast<long long>(rep.mismatches() - rep.differences.size()));
    std::printf(
        "%s %s, seqs %lld..%lld: %lld events applied; %lld same, %lld differ, %lld missing, "
        "%lld extra, %lld erased (%.2f s)\n",
        rep.kind.c_str(), rep.path.c_str(), static_cast<long long>(rep.from_seq),
        static_cast<long long>(rep.to_seq), static_cast<long long>(rep.events),
        static_cast<long long>(rep.same), static_cast<long long>(rep.differ),
        static_cast<long long>(rep.missing), static_cast<long long>(rep.extra),
        static_cast<long long>(rep.erased), rep.seconds);
  }
  std::printf("replay: %lld decisions, %lld differ\n", static_cast<long long>(rep.decisions),
              static_cast<long long>(rep.mismatches()));
  return rep.mismatches() > 0 ? 1 : 0;
}

// hri nav-client: the reference navigation stack (api/nav_client.h) until SIGINT/SIGTERM (or,
// with --once, the first command finished).
int cmd_nav_client(const std::vector<std::string>& args) {
  NavClientOptions o;
  std::vector<std::string> modes;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--once") {
      o.once = true;
      continue;
    }
    if (a != "--url" && a != "--mode" && a != "--step-ms" && a != "--fail" && a != "--after" &&
        a != "--ca") {
      std::fprintf(stderr, "hri nav-client: unknown option '%s'\n%s", a.c_str(), kUsage);
      return 2;
    }
    if (i + 1 >= args.size()) {
      std::fprintf(stderr, "hri nav-client: %s needs a value\n", a.c_str());
      return 2;
    }
    const std::string& v = args[++i];
    if (a == "--url") {
      o.url = v;
    } else if (a == "--ca") {
      o.ca_file = v;
    } else if (a == "--mode") {
      if (!parse_mode(v)) {
        std::fprintf(stderr, "hri nav-client: --mode takes live, simulated or replay\n");
        return 2;
      }
      modes.push_back(v);
    } else if (a == "--fail") {
      o.fail_actions.push_back(v);
    } else {
      auto n = to_int(a, v);
      if (!n.ok() || *n < 0) {
        std::fprintf(stderr, "hri nav-client: %s takes a whole number >= 0\n", a.c_str());
        return 2;
      }
      if (a == "--step-ms")
        o.step = std::chrono::milliseconds(*n);
      else
        o.after = *n;
    }
  }
  if (!modes.empty()) o.modes = modes;
  // A navigation token from the environment, not the command line (where `ps` shows it).
  if (const char* token = std::getenv("HRI_TOKEN")) o.token = token;
  NavClient client(o);
  client.on_log = [](const std::string& line) {
    std::printf("nav-client: %s\n", line.c_str());
    std::fflush(stdout);
  };
  // SIGINT/SIGTERM are taken by a waiting thread (not a handler: stop() locks and posts).
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  static std::mutex client_mu;
  static NavClient* running = nullptr;
  {
    std::lock_guard lock(client_mu);
    running = &client;
  }
  std::thread([sigs] {
    int sig = 0;
    sigwait(&sigs, &sig);
    std::lock_guard lock(client_mu);
    if (running) running->stop();
  }).detach();
  Status s = client.run();
  {
    std::lock_guard lock(client_mu);
    running = nullptr;
  }
  if (!s.ok()) return fail(s, "nav-client");
  return 0;
}

}  // namespace
}  // namespace hri

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "help" || args[0] == "--help" || args[0] == "-h") {
    std::fputs(hri::kUsage, args.empty() ? stderr : stdout);
    return args.empty() ? 2 : 0;
  }
  std::string cmd = args[0];
  args.erase(args.begin());
  if (cmd == "serve") return hri::cmd_serve(args);
  if (cmd == "verify") return hri::cmd_verify(args);
  if (cmd == "export") return hri::cmd_export(args);
  if (cmd == "replay") return hri::cmd_replay(args);
  if (cmd == "eval") return hri::run_eval_command(args);
  if (cmd == "record") return hri::record_command(args);
  if (cmd == "speech") return hri::speech_command(args);
  if (cmd == "emotion") return hri::emotion_command(args);
  if (cmd == "nav-client") return hri::cmd_nav_client(args);
  if (cmd == "_freenect-capture") return hri::freenect_capture_main(args);  // the sources' child
  if (cmd == "skin-model") return hri::skin_model_command(args);  // rebuilds the skin model
  if (cmd == "posture-templates") return hri::posture_templates_command(args);  // generic set
  if (cmd == "version" || cmd == "--version") {
    std::printf("hri %s (%s)\n", HRI_VERSION, hri::build_description().c_str());
    return 0;
  }
  std::fprintf(stderr, "hri: unknown command '%s'\n%s", cmd.c_str(), hri::kUsage);
  return 2;
}
