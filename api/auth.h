// Access to the API (issue 11 "Access"): principals with tokens and roles, the permission table
// of every route and of every event type POST /api/v1/events accepts, and the limiter of failed
// attempts. The Router checks a request here once, before it dispatches (routes.cpp), and the
// transport does the same for WebSocket upgrades; README "Access" documents the table.
//
// Tokens: 32 random bytes as 64 hex digits, prefixed "hri_". Only their SHA-256 is kept, in a
// JSON file (mode 0600) beside the log (`<db>.tokens.json` by default), not in the log: the log
// is append-only, exported and replayed, while a token's last use and revocation are mutable
// operational state that must never leave the machine. A revoked token is refused at once (the
// store is in memory; the file is rewritten on every change and, for last use, at most once a
// minute), and the streams it opened are closed at once: the transport listens for revocations
// (add_revoke_listener) and checks valid() before each message it sends.
//
// Thread-safety: TokenStore and FailureLimiter are internally synchronised; the free functions
// are pure.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "storage/events/status.h"

namespace hri::api {

enum class Role { kRobot, kNavigation, kCaregiver, kAuditor, kAdmin };
std::string_view role_name(Role r);
std::optional<Role> role_from_name(std::string_view name);

// Who sent a request (a token that authenticated).
struct Principal {
  std::string token_id;  // 16 hex digits, the public name of the token
  std::string name;      // the label given when the token was made
  Role role = Role::kRobot;
  // What written events carry in `source`: "token:<id>" (then "/<client source>" for POSTed
  // events that named one).
  std::string source() const { return "token:" + token_id; }
};

struct TokenInfo {
  std::string id;
  std::string name;
  Role role = Role::kRobot;
  std::string hash;               // hex SHA-256 of the secret
  std::int64_t created_ms = 0;    // Unix milliseconds
  std::int64_t last_used_ms = 0;  // 0: never used
  std::int64_t revoked_ms = 0;    // 0: valid
};

class TokenStore {
 public:
  // Loads `path` (a missing file is an empty store; it is created, mode 0600, on the first
  // change). Corruption names the file when it is not a token file.
  static Result<std::unique_ptr<TokenStore>> open(std::string path);

  // A new token; the secret is returned here once and never stored.
  struct Made {
    TokenInfo info;
    std::string secret;
  };
  Result<Made> create(std::string name, Role role);
  // NotFound for an unknown id; revoking twice is fine.
  Status revoke(std::string_view id);
  std::vector<TokenInfo> list() const;
  // The principal of a valid secret (and its last use recorded), or PermissionDenied.
  Result<Principal> authenticate(std::string_view secret);
  // True when some valid admin token exists.
  bool has_admin() const;
  const std::string& path() const { return path_; }

  // Whether `id` names a token that is not revoked (false for an unknown id).
  bool valid(std::string_view id) const;
  // Counts revocations: a reader that saw the same count before knows valid() has not changed
  // for any token (a cheap check before each message a stream sends).
  std::uint64_t revocations() const { return revocations_.load(); }
  // `fn(id)` runs after each revocation (also a repeated one), on the revoking thread, outside
  // the store's lock but under the listeners' own: it must be quick and must not add or remove
  // listeners. Returns the handle remove_revoke_listener takes; after that returns, `fn` is not
  // running and never runs again.
  int add_revoke_listener(std::function<void(const std::string& id)> fn);
  void remove_revoke_listener(int handle);

 private:
  explicit TokenStore(std::string path) : path_(std::move(path)) {}
  Status save_locked();  // REQUIRES(mu_)

  const std::string path_;
  mutable std::mutex mu_;
  std::vector<TokenInfo> tokens_;                      // GUARDED_BY(mu_)
  std::chrono::steady_clock::time_point last_save_{};  // GUARDED_BY(mu_)
  std::atomic<std::uint64_t> revocations_{0};          // written under mu_

  std::mutex listeners_mu_;
  std::map<int, std::function<void(const std::string&)>> listeners_;  // GUARDED_BY(listeners_mu_)
  int next_listener_ = 0;                                             // GUARDED_BY(listeners_mu_)
};

// Counts failed attempts per client address (the port stripped): more than `max_failures`
// within `window` and the address is refused (429) until the window has passed.
class FailureLimiter {
 public:
  explicit FailureLimiter(int max_failures = 10,
                          std::chrono::seconds window = std::chrono::seconds(60))
      : max_(max_failures), window_(window) {}
  bool blocked(std::string_view peer);
  void failed(std::string_view peer);

 private:
  struct Entry {
    std::chrono::steady_clock::time_point start;
    int count = 0;
  };
  std::mutex mu_;
  std::map<std::string, Entry, std::less<>> entries_;  // GUARDED_BY(mu_)
  const int max_;
  const std::chrono::seconds window_;
};

// The permission table (README "Access"). `path` is the decoded path; WebSocket upgrades are
// checked as GET. nullopt: the route needs no token (health, the dashboard's static files).
// Otherwise the roles that may use it (an empty list: admin only, for unknown /api routes the
// router answers 404 to anyone authenticated).
struct RouteRule {
  bool open = false;
  std::vector<Role> roles;
};
RouteRule route_rule(std::string_view method, std::string_view path);
// Whether `role` may POST an event of `type` to /api/v1/events (derived types are refused by
// the router whatever the role).
bool may_post_type(Role role, std::string_view type);
bool allowed(const RouteRule& rule, std::optional<Role> role);
// What GET /api/v1/tokens/self tells a token about its rights: every route README "API" names
// ("DELETE /api/v1/users/{id}", a {placeholder} standing for one segment), with whether `role`
// may use it, computed through route_rule() and allowed() (the one table, not a second one).
std::vector<std::pair<std::string_view, bool>> route_permissions(Role role);

// The secret of "Authorization: Bearer <secret>" or "" when absent or another scheme.
std::string bearer_secret(std::string_view authorization);

}  // namespace hri::api
