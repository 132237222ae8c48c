// Tokens, the permission table and the failed-attempt limiter (api/auth.h).
#include "api/auth.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <nlohmann/json.hpp>

#include "storage/crypto.h"

namespace hri::api {
namespace {

constexpr std::string_view kFormat = "hri-tokens/1";
constexpr auto kLastUseSaveEvery = std::chrono::seconds(60);

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string hash_hex(std::string_view secret) { return crypto::to_hex(crypto::sha256(secret)); }

// Constant-time comparison of two equal-length hex strings.
bool same(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char d = 0;
  for (size_t i = 0; i < a.size(); ++i) d |= static_cast<unsigned char>(a[i] ^ b[i]);
  return d == 0;
}

// "/a/*/b/**": "*" one segment, a trailing "**" any rest (also none).
bool path_matches(std::string_view pattern, std::string_view path) {
  while (true) {
    if (pattern == "/**") return true;
    if (pattern.empty() || path.empty()) return pattern.empty() && path.empty();
    if (pattern.front() != '/' || path.front() != '/') return false;
    pattern.remove_prefix(1);
    path.remove_prefix(1);
    const size_t ps = pattern.find('/');
    const size_t ts = path.find('/');
    const std::string_view pseg = pattern.substr(0, ps);
    const std::string_view tseg = path.substr(0, ts);
    if (pseg != "*" && pseg != tseg) return false;
    if (pseg == "*" && tseg.empty()) return false;
    pattern = ps == std::string_view::npos ? std::string_view() : pattern.substr(ps);
    path = ts == std::string_view::npos ? std::string_view() : path.substr(ts);
  }
}

using R = Role;
constexpr auto kRobot = R::kRobot;
constexpr auto kNav = R::kNavigation;
constexpr auto kCare = R::kCaregiver;
constexpr auto kAudit = R::kAuditor;
constexpr auto kAdmin = R::kAdmin;

struct Rule {
  std::string_view methods;  // "GET,POST" ("*": any)
  std::string_view pattern;
  std::vector<Role> roles;  // admin is always added
  bool open = false;
};

// First match wins. README "Access" is this table in prose.
const std::vector<Rule>& rules() {
  static const std::vector<Rule> table = {
      {"GET", "/api/v1/health", {}, true},
      {"GET", "/api/v1/schema", {kRobot, kNav, kCare, kAudit}},
      {"POST", "/api/v1/events", {kRobot, kNav, kCare}},  // then per type: may_post_type
      {"GET", "/api/v1/events", {kCare, kAudit}},
      {"GET", "/api/v1/events/*", {kCare, kAudit}},
      {"GET", "/api/v1/stream", {kCare, kAudit}},
      {"GET", "/api/v1/projections/people", {kCare}},  // names and notes
      {"GET", "/api/v1/projections", {kNav, kCare, kAudit}},
      {"GET", "/api/v1/projections/*", {kNav, kCare, kAudit}},
      {"POST", "/api/v1/commands/stop", {kRobot, kNav, kCare}},  // anyone may stop the robot
      {"POST", "/api/v1/commands/cancel", {kCare}},
      {"GET", "/api/v1/commands/stream", {kNav, kCare, kAudit}},
      {"GET", "/api/v1/commands", {kNav, kCare, kAudit}},
      {"GET", "/api/v1/commands/*", {kNav, kCare, kAudit}},
      {"POST", "/api/v1/commands/*/*", {kNav}},  // lifecycle reports
      {"GET", "/api/v1/decisions/*", {kCare, kAudit}},
      {"GET", "/api/v1/objects/**", {kRobot, kNav, kCare, kAudit}},
      {"GET", "/api/v1/places/**", {kRobot, kNav, kCare, kAudit}},
      {"POST,PUT,DELETE", "/api/v1/objects/**", {kRobot, kCare}},  // external recognisers
      {"POST,PUT,DELETE", "/api/v1/places/**", {kCare}},
      {"POST", "/api/v1/audio", {kRobot, kCare}},
      {"GET", "/api/v1/utterances/*", {kRobot, kCare}},
      {"DELETE", "/api/v1/users/*", {}},  // erasure: admin only
      {"GET", "/api/v1/users/**", {kCare}},
      {"POST,PUT,PATCH,DELETE", "/api/v1/users/**", {kCare}},  // enrolment with consent
      {"GET", "/api/v1/emotions", {kCare}},                    // emotional states: personal
      {"GET,POST", "/api/v1/replays/**", {kAudit}},
      {"GET", "/api/v1/tokens/self", {kRobot, kNav, kCare, kAudit}},  // a token's own role
      {"GET,POST,DELETE", "/api/v1/tokens/**", {}},
  };
  return table;
}

// The routes route_permissions() reports on, as README "API" names them.
constexpr std::string_view kNamedRoutes[] = {
    "GET /api/v1/schema",
    "POST /api/v1/events",
    "GET /api/v1/events",
    "GET /api/v1/events/{seq}",
    "GET /api/v1/stream",
    "GET /api/v1/projections",
    "GET /api/v1/projections/{name}",
    "GET /api/v1/projections/people",
    "GET /api/v1/commands",
    "GET /api/v1/commands/{id}",
    "GET /api/v1/commands/stream",
    "POST /api/v1/commands/{id}/{report}",
    "POST /api/v1/commands/stop",
    "POST /api/v1/commands/cancel",
    "GET /api/v1/decisions/{seq}",
    "GET /api/v1/objects",
    "POST /api/v1/objects",
    "GET /api/v1/places",
    "POST /api/v1/places",
    "POST /api/v1/audio",
    "GET /api/v1/utterances/{seq}.wav",
    "GET /api/v1/users",
    "POST /api/v1/users",
    "GET /api/v1/users/{id}",
    "PATCH /api/v1/users/{id}",
    "DELETE /api/v1/users/{id}",
    "POST /api/v1/users/{id}/faces",
    "GET /api/v1/emotions",
    "GET /api/v1/replays",
    "POST /api/v1/replays",
    "GET /api/v1/tokens",
    "POST /api/v1/tokens",
    "DELETE /api/v1/tokens/{id}",
    "GET /api/v1/tokens/self",
};

bool method_in(std::string_view methods, std::string_view method) {
  if (methods == "*") return true;
  while (!methods.empty()) {
    const size_t comma = methods.find(',');
    if (methods.substr(0, comma) == method) return true;
    if (comma == std::string_view::npos) break;
    methods.remove_prefix(comma + 1);
  }
  return false;
}

nlohmann::json info_json(const TokenInfo& t) {
  return {{"id", t.id},
          {"name", t.name},
          {"role", std::string(role_name(t.role))},
          {"hash", t.hash},
          {"created_ms", t.created_ms},
          {"last_used_ms", t.last_used_ms},
          {"revoked_ms", t.revoked_ms}};
}

}  // namespace

std::string_view role_name(Role r) {
  switch (r) {
    case Role::kRobot:
      return "robot";
    case Role::kNavigation:
      return "navigation";
    case Role::kCaregiver:
      return "caregiver";
    case Role::kAuditor:
      return "auditor";
    case Role::kAdmin:
      return "admin";
  }
  return "robot";
}

std::optional<Role> role_from_name(std::string_view name) {
  for (Role r : {kRobot, kNav, kCare, kAudit, kAdmin})
    if (role_name(r) == name) return r;
  return std::nullopt;
}

RouteRule route_rule(std::string_view method, std::string_view path) {
  // Everything outside /api is the dashboard's static files: open (they hold no data).
  if (path != "/api" && path.substr(0, 5) != "/api/") return RouteRule{true, {}};
  for (const Rule& r : rules()) {
    if (!method_in(r.methods, method)) continue;
    // "/x/**" also matches "/x" itself.
    const bool match = path_matches(r.pattern, path) ||
                       (r.pattern.size() > 3 && r.pattern.substr(r.pattern.size() - 3) == "/**" &&
                        path == r.pattern.substr(0, r.pattern.size() - 3));
    if (match) return RouteRule{r.open, r.roles};
  }
  return RouteRule{false, {}};  // unknown: admin only (the router then answers 404 or 405)
}

bool allowed(const RouteRule& rule, std::optional<Role> role) {
  if (rule.open) return true;
  if (!role) return false;
  if (*role == Role::kAdmin) return true;
  return std::find(rule.roles.begin(), rule.roles.end(), *role) != rule.roles.end();
}

std::vector<std::pair<std::string_view, bool>> route_permissions(Role role) {
  std::vector<std::pair<std::string_view, bool>> out;
  for (std::string_view named : kNamedRoutes) {
    const size_t space = named.find(' ');
    // Each "{placeholder}" becomes one ordinary segment ("{seq}.wav" → "_.wav").
    std::string path;
    for (size_t i = space + 1; i < named.size(); ++i) {
      if (named[i] != '{') {
        path += named[i];
        continue;
      }
      path += '_';
      i = named.find('}', i);
    }
    out.emplace_back(named, allowed(route_rule(named.substr(0, space), path), role));
  }
  return out;
}

bool may_post_type(Role role, std::string_view type) {
  if (role == Role::kAdmin) return true;
  auto prefix = [type](std::string_view p) { return type.substr(0, p.size()) == p; };
  switch (role) {
    case Role::kNavigation:
      return type == "robot.pose" || type == "command.accepted" || type == "command.progress" ||
             type == "command.done" || type == "command.failed" || type == "command.cancelled";
    case Role::kCaregiver:
      return type == "operator.request" || prefix("object.") || prefix("place.");
    case Role::kRobot:
      // Perception and external recognisers: input observations, not profiles, people's records,
      // the robot's pose or command reports.
      return !prefix("profile.") && !prefix("user.enrolled") && !prefix("user.erased") &&
             !prefix("command.") && type != "robot.pose" && type != "operator.request" &&
             !prefix("place.");
    default:
      return false;
  }
}

std::string bearer_secret(std::string_view authorization) {
  constexpr std::string_view kScheme = "bearer ";
  if (authorization.size() <= kScheme.size()) return {};
  for (size_t i = 0; i < kScheme.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(authorization[i])) != kScheme[i]) return {};
  std::string_view s = authorization.substr(kScheme.size());
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  return std::string(s);
}

// ---------------------------------------------------------------------------------------------

Result<std::unique_ptr<TokenStore>> TokenStore::open(std::string path) {
  std::unique_ptr<TokenStore> store(new TokenStore(path));
  std::ifstream in(path, std::ios::binary);
  if (!in) return store;  // none yet
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    if (j.value("format", "") != kFormat)
      return Status::Corruption(path + " is not a token file (format " + std::string(kFormat) +
                                ")");
    for (const auto& t : j.at("tokens")) {
      TokenInfo info;
      info.id = t.at("id").get<std::string>();
      info.name = t.at("name").get<std::string>();
      auto role = role_from_name(t.at("role").get<std::string>());
      if (!role) return Status::Corruption(path + ": unknown role of token " + info.id);
      info.role = *role;
      info.hash = t.at("hash").get<std::string>();
      info.created_ms = t.value("created_ms", std::int64_t{0});
      info.last_used_ms = t.value("last_used_ms", std::int64_t{0});
      info.revoked_ms = t.value("revoked_ms", std::int64_t{0});
      store->tokens_.push_back(std::move(info));
    }
  } catch (const std::exception& e) {
    return Status::Corruption(path + " is not a token file: " + e.what());
  }
  return store;
}

Status TokenStore::save_locked() {
  nlohmann::json tokens = nlohmann::json::array();
  for (const TokenInfo& t : tokens_) tokens.push_back(info_json(t));
  const std::string text = nlohmann::json{{"format", kFormat}, {"tokens", tokens}}.dump(2) + "\n";
  // Written beside, then renamed: a crash leaves the old file or the new one, never half.
  const std::string tmp = path_ + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  if (fd < 0) return Status::IoError("cannot write " + tmp + ": " + std::strerror(errno));
  (void)::fchmod(fd, 0600);
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n <= 0) {
      ::close(fd);
      return Status::IoError("cannot write " + tmp + ": " + std::strerror(errno));
    }
    done += static_cast<size_t>(n);
  }
  ::fsync(fd);
  ::close(fd);
  if (std::rename(tmp.c_str(), path_.c_str()) != 0)
    return Status::IoError("cannot replace " + path_ + ": " + std::strerror(errno));
  last_save_ = std::chrono::steady_clock::now();
  return Status::Ok();
}

Result<TokenStore::Made> TokenStore::create(std::string name, Role role) {
  if (name.empty() || name.size() > 100)
    return Status::InvalidArgument("a token's name must have 1 to 100 characters", "/name");
  Made m;
  m.secret = "hri_" + crypto::to_hex(crypto::random_bytes(32));
  m.info.id = crypto::to_hex(crypto::random_bytes(8));
  m.info.name = std::move(name);
  m.info.role = role;
  m.info.hash = hash_hex(m.secret);
  m.info.created_ms = now_ms();
  std::lock_guard lock(mu_);
  tokens_.push_back(m.info);
  if (Status s = save_locked(); !s.ok()) {
    tokens_.pop_back();
    return s;
  }
  return m;
}

Status TokenStore::revoke(std::string_view id) {
  Status saved;
  {
    std::lock_guard lock(mu_);
    auto t = std::find_if(tokens_.begin(), tokens_.end(),
                          [id](const TokenInfo& i) { return i.id == id; });
    if (t == tokens_.end())
      return Status::NotFound("no token with id '" + std::string(id) + "'", "/path/id");
    if (t->revoked_ms == 0) {
      t->revoked_ms = now_ms();
      revocations_.fetch_add(1);
    }
    saved = save_locked();
  }
  // Refused in memory whether or not the file could be written: its streams close too.
  const std::string revoked(id);
  std::lock_guard lock(listeners_mu_);
  for (auto& [handle, fn] : listeners_) fn(revoked);
  return saved;
}

bool TokenStore::valid(std::string_view id) const {
  std::lock_guard lock(mu_);
  return std::any_of(tokens_.begin(), tokens_.end(),
                     [id](const TokenInfo& t) { return t.id == id && t.revoked_ms == 0; });
}

int TokenStore::add_revoke_listener(std::function<void(const std::string& id)> fn) {
  std::lock_guard lock(listeners_mu_);
  listeners_.emplace(++next_listener_, std::move(fn));
  return next_listener_;
}

void TokenStore::remove_revoke_listener(int handle) {
  std::lock_guard lock(listeners_mu_);
  listeners_.erase(handle);
}

std::vector<TokenInfo> TokenStore::list() const {
  std::lock_guard lock(mu_);
  return tokens_;
}

Result<Principal> TokenStore::authenticate(std::string_view secret) {
  if (secret.empty()) return Status::PermissionDenied("no token");
  const std::string h = hash_hex(secret);
  std::lock_guard lock(mu_);
  for (TokenInfo& t : tokens_) {
    if (!same(t.hash, h)) continue;
    if (t.revoked_ms != 0) return Status::PermissionDenied("the token was revoked");
    t.last_used_ms = now_ms();
    // Last use is persisted lazily: one rewrite a minute at most.
    if (std::chrono::steady_clock::now() - last_save_ > kLastUseSaveEvery) (void)save_locked();
    return Principal{t.id, t.name, t.role};
  }
  return Status::PermissionDenied("unknown token");
}

bool TokenStore::has_admin() const {
  std::lock_guard lock(mu_);
  return std::any_of(tokens_.begin(), tokens_.end(),
                     [](const TokenInfo& t) { return t.role == Role::kAdmin && !t.revoked_ms; });
}

// ---------------------------------------------------------------------------------------------

namespace {
std::string_view address_of(std::string_view peer) {
  const size_t colon = peer.rfind(':');
  return colon == std::string_view::npos ? peer : peer.substr(0, colon);
}
}  // namespace

bool FailureLimiter::blocked(std::string_view peer) {
  std::lock_guard lock(mu_);
  auto it = entries_.find(address_of(peer));
  if (it == entries_.end()) return false;
  if (std::chrono::steady_clock::now() - it->second.start > window_) {
    entries_.erase(it);
    return false;
  }
  return it->second.count >= max_;
}

void FailureLimiter::failed(std::string_view peer) {
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mu_);
  if (entries_.size() > 10000) entries_.clear();  // bounded memory under a spray of addresses
  auto [it, fresh] = entries_.try_emplace(std::string(address_of(peer)), Entry{now, 0});
  if (!fresh && now - it->second.start > window_) it->second = Entry{now, 0};
  ++it->second.count;
}

}  // namespace hri::api
