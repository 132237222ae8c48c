#include "server/config.h"

#include <openssl/evp.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <type_traits>

#include "storage/events/event.h"

namespace hri {

namespace {

template <typename T>
Status take(const nlohmann::json& j, const char* key, T* out) {
  auto it = j.find(key);
  if (it == j.end()) return Status::Ok();
  const Status wrong = Status::InvalidArgument(
      std::string("config option '") + key + "' has the wrong type", std::string("/") + key);
  if constexpr (std::is_same_v<T, bool>) {
    if (!it->is_boolean()) return wrong;
    *out = it->get<bool>();
  } else if constexpr (std::is_integral_v<T>) {
    auto v = json_int(*it);
    if (!v || *v < std::numeric_limits<T>::min() || *v > std::numeric_limits<T>::max())
      return wrong;
    *out = static_cast<T>(*v);
  } else if constexpr (std::is_floating_point_v<T>) {
    if (!it->is_number()) return wrong;
    *out = it->get<T>();
  } else {
    if (!it->is_string()) return wrong;
    *out = it->get<T>();
  }
  return Status::Ok();
}

Status take_mount(const nlohmann::json& j, std::optional<CameraMount>* out) {
  auto it = j.find("camera_mount");
  if (it == j.end()) return Status::Ok();
  if (it->is_null()) {
    out->reset();
    return Status::Ok();
  }
  if (!it->is_object())
    return Status::InvalidArgument(
        "config option 'camera_mount' must be null or {x, y, height_m, yaw_deg, tilt_deg}",
        "/camera_mount");
  CameraMount m;
  const std::pair<const char*, double*> keys[] = {{"x", &m.x},
                                                  {"y", &m.y},
                                                  {"height_m", &m.height_m},
                                                  {"yaw_deg", &m.yaw_deg},
                                                  {"tilt_deg", &m.tilt_deg}};
  for (auto k = it->begin(); k != it->end(); ++k) {
    double* slot = nullptr;
    for (const auto& [name, p] : keys)
      if (k.key() == name) slot = p;
    const std::string field = "/camera_mount/" + json_pointer_token(k.key());
    if (!slot) return Status::InvalidArgument("unknown camera_mount key '" + k.key() + "'", field);
    if (!k->is_number() || !std::isfinite(k->get<double>()))
      return Status::InvalidArgument("camera_mount." + k.key() + " must be a number", field);
    *slot = k->get<double>();
  }
  if (!(m.height_m > 0) || m.height_m > 3)
    return Status::InvalidArgument("camera_mount.height_m must be in (0, 3] metres",
                                   "/camera_mount/height_m");
  if (std::abs(m.tilt_deg) > 89)
    return Status::InvalidArgument("camera_mount.tilt_deg must be within ±89 degrees",
                                   "/camera_mount/tilt_deg");
  *out = m;
  return Status::Ok();
}

}  // namespace

Result<Config> Config::from_json(const nlohmann::json& j, Config c) {
  if (!j.is_object()) return Status::InvalidArgument("the configuration must be a JSON object");
  const nlohmann::json known = c.to_json();
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known.contains(it.key()))
      return Status::InvalidArgument("unknown config option '" + it.key() + "'", "/" + it.key());
  Status s;
  if (!(s = take(j, "db", &c.db)).ok()) return s;
  if (!(s = take(j, "bind", &c.bind)).ok()) return s;
  if (!(s = take(j, "port", &c.port)).ok()) return s;
  if (!(s = take(j, "web_root", &c.web_root)).ok()) return s;
  if (!(s = take(j, "schema_dir", &c.schema_dir)).ok()) return s;
  if (!(s = take(j, "signing_key", &c.signing_key)).ok()) return s;
  if (!(s = take(j, "http_threads", &c.http_threads)).ok()) return s;
  if (!(s = take(j, "body_limit", &c.body_limit)).ok()) return s;
  if (!(s = take(j, "max_batch", &c.max_batch)).ok()) return s;
  if (!(s = take(j, "ws_queue_limit", &c.ws_queue_limit)).ok()) return s;
  if (!(s = take(j, "queue_capacity", &c.queue_capacity)).ok()) return s;
  if (!(s = take(j, "max_group_events", &c.max_group_events)).ok()) return s;
  if (!(s = take(j, "checkpoint_every", &c.checkpoint_every)).ok()) return s;
  if (!(s = take(j, "reducer_checkpoint_every", &c.reducer_checkpoint_every)).ok()) return s;
  if (!(s = take(j, "source", &c.source)).ok()) return s;
  if (!(s = take(j, "demo_db", &c.demo_db)).ok()) return s;
  if (!(s = take(j, "stall_after_ms", &c.stall_after_ms)).ok()) return s;
  if (!(s = take(j, "sim_seed", &c.sim_seed)).ok()) return s;
  if (!(s = take(j, "source_realtime", &c.source_realtime)).ok()) return s;
  if (!(s = take(j, "sim_navigation", &c.sim_navigation)).ok()) return s;
  if (!(s = take(j, "source_loop", &c.source_loop)).ok()) return s;
  if (!(s = take(j, "data_root", &c.data_root)).ok()) return s;
  if (!(s = take_mount(j, &c.camera_mount)).ok()) return s;
  if (!(s = take(j, "voice", &c.voice)).ok()) return s;
  if (!(s = take(j, "voice_rate_wpm", &c.voice_rate_wpm)).ok()) return s;
  if (!(s = take(j, "voice_cache_bytes", &c.voice_cache_bytes)).ok()) return s;
  if (!(s = take(j, "speaker", &c.speaker)).ok()) return s;
  if (!(s = take(j, "mic", &c.mic)).ok()) return s;
  if (!(s = take(j, "speech_recognition", &c.speech_recognition)).ok()) return s;
  if (!(s = take(j, "command_table", &c.command_table)).ok()) return s;
  if (!(s = take(j, "command_webhook", &c.command_webhook)).ok()) return s;
  if (!(s = take(j, "face_image_days", &c.face_image_days)).ok()) return s;
  if (!(s = take(j, "identification", &c.identification)).ok()) return s;
  if (c.face_image_days < 0 || c.face_image_days > 36500)
    return Status::InvalidArgument("face_image_days must be 0..36500", "/face_image_days");
  if (!(s = take(j, "emotion_model", &c.emotion_model)).ok()) return s;
  if (!(s = take(j, "emotion_alert_s", &c.emotion_alert_s)).ok()) return s;
  if (!(c.emotion_alert_s >= 0))
    return Status::InvalidArgument("emotion_alert_s must be >= 0", "/emotion_alert_s");
  if (!(s = take(j, "auth", &c.auth)).ok()) return s;
  if (c.auth != "on" && c.auth != "off")
    return Status::InvalidArgument("auth must be \"on\" or \"off\"", "/auth");
  if (!(s = take(j, "tokens_file", &c.tokens_file)).ok()) return s;
  if (!(s = take(j, "admin_token_file", &c.admin_token_file)).ok()) return s;
  if (!(s = take(j, "auditor_sees_personal", &c.auditor_sees_personal)).ok()) return s;
  if (!(s = take(j, "tls_cert", &c.tls_cert)).ok()) return s;
  if (!(s = take(j, "tls_key", &c.tls_key)).ok()) return s;
  if (!(s = take(j, "insecure_bind", &c.insecure_bind)).ok()) return s;
  if (!(s = take(j, "nav_heartbeat_ms", &c.nav_heartbeat_ms)).ok()) return s;
  if (!(s = take(j, "stop_resend_ms", &c.stop_resend_ms)).ok()) return s;
  if (!(s = take(j, "command_accept_timeout_s", &c.command_accept_timeout_s)).ok()) return s;
  if (!(s = take(j, "command_done_timeout_s", &c.command_done_timeout_s)).ok()) return s;
  if (c.nav_heartbeat_ms < 0 || c.stop_resend_ms < 0 || !(c.command_accept_timeout_s >= 0) ||
      !(c.command_done_timeout_s >= 0))
    return Status::InvalidArgument(
        "nav_heartbeat_ms, stop_resend_ms and the command timeouts "
        "must be >= 0");
  if (c.tls_cert.empty() != c.tls_key.empty())
    return Status::InvalidArgument("tls_cert and tls_key go together", "/tls_key");
  if (c.command_webhook.rfind("https://", 0) == 0)
    return Status::InvalidArgument(
        "command_webhook: https is not supported, use http://host:port/path", "/command_webhook");
  if (!c.command_webhook.empty() && c.command_webhook.rfind("http://", 0) != 0)
    return Status::InvalidArgument("command_webhook must be an http://host:port/path URL",
                                   "/command_webhook");
  if (c.voice.empty())
    return Status::InvalidArgument("voice must name an espeak-ng voice", "/voice");
  if (c.voice_rate_wpm < 80 || c.voice_rate_wpm > 450)
    return Status::InvalidArgument("voice_rate_wpm must be 80..450", "/voice_rate_wpm");
  if (c.voice_cache_bytes < 0)
    return Status::InvalidArgument("voice_cache_bytes must be >= 0", "/voice_cache_bytes");
  if (c.port < 0 || c.port > 65535)
    return Status::InvalidArgument("port must be 0..65535", "/port");
  if (c.http_threads < 1)
    return Status::InvalidArgument("http_threads must be >= 1", "/http_threads");
  for (auto [v, name] : {std::pair{c.body_limit, "body_limit"},
                         {c.max_batch, "max_batch"},
                         {c.ws_queue_limit, "ws_queue_limit"},
                         {c.queue_capacity, "queue_capacity"},
                         {c.max_group_events, "max_group_events"},
                         {c.reducer_checkpoint_every, "reducer_checkpoint_every"},
                         {c.stall_after_ms, "stall_after_ms"}})
    if (v < 1)
      return Status::InvalidArgument(std::string(name) + " must be >= 1", std::string("/") + name);
  if (c.checkpoint_every < 0)
    return Status::InvalidArgument("checkpoint_every must be >= 0", "/checkpoint_every");
  if (c.db.empty()) return Status::InvalidArgument("db must name a file", "/db");
  if (c.source.empty())
    return Status::InvalidArgument("source must be auto, none or a source spec", "/source");
  return c;
}

Result<Config> Config::from_file(const std::string& path, Config base) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot read config file " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument("config file " + path + " is not JSON: " + e.what());
  }
  auto c = from_json(j, std::move(base));
  if (!c.ok()) return c.status().with_context(path);
  return c;
}

Result<Config> Config::from_json(const nlohmann::json& j) { return from_json(j, Config()); }
Result<Config> Config::from_file(const std::string& path) { return from_file(path, Config()); }

nlohmann::json Config::to_json() const {
  return {{"db", db},
          {"bind", bind},
          {"port", port},
          {"web_root", web_root},
          {"schema_dir", schema_dir},
          {"signing_key", signing_key},
          {"http_threads", http_threads},
          {"body_limit", body_limit},
          {"max_batch", max_batch},
          {"ws_queue_limit", ws_queue_limit},
          {"queue_capacity", queue_capacity},
          {"max_group_events", max_group_events},
          {"checkpoint_every", checkpoint_every},
          {"reducer_checkpoint_every", reducer_checkpoint_every},
          {"source", source},
          {"demo_db", demo_db},
          {"stall_after_ms", stall_after_ms},
          {"sim_seed", sim_seed},
          {"source_realtime", source_realtime},
          {"sim_navigation", sim_navigation},
          {"source_loop", source_loop},
          {"data_root", data_root},
          {"camera_mount", camera_mount ? nlohmann::json{{"x", camera_mount->x},
                                                         {"y", camera_mount->y},
                                                         {"height_m", camera_mount->height_m},
                                                         {"yaw_deg", camera_mount->yaw_deg},
                                                         {"tilt_deg", camera_mount->tilt_deg}}
                                        : nlohmann::json()},
          {"voice", voice},
          {"voice_rate_wpm", voice_rate_wpm},
          {"voice_cache_bytes", voice_cache_bytes},
          {"speaker", speaker},
          {"mic", mic},
          {"speech_recognition", speech_recognition},
          {"command_table", command_table},
          {"command_webhook", command_webhook},
          {"face_image_days", face_image_days},
          {"identification", identification},
          {"emotion_model", emotion_model},
          {"emotion_alert_s", emotion_alert_s},
          {"auth", auth},
          {"tokens_file", tokens_file},
          {"admin_token_file", admin_token_file},
          {"auditor_sees_personal", auditor_sees_personal},
          {"tls_cert", tls_cert},
          {"tls_key", tls_key},
          {"insecure_bind", insecure_bind},
          {"nav_heartbeat_ms", nav_heartbeat_ms},
          {"stop_resend_ms", stop_resend_ms},
          {"command_accept_timeout_s", command_accept_timeout_s},
          {"command_done_timeout_s", command_done_timeout_s}};
}

std::string Config::hash() const {
  std::string text = to_json().dump();
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  EVP_Digest(text.data(), text.size(), md, &n, EVP_sha256(), nullptr);
  static const char* k = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < n; ++i) {
    out += k[md[i] >> 4];
    out += k[md[i] & 15];
  }
  return out;
}

}  // namespace hri
