// Typed payloads of the Foundation's own event types (DESIGN "Events and who owns them"):
// server.started, server.stopped, log.checkpoint, clock.tick. Schemas: schema/<type>.v1.json.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/event.h"

namespace hri {

inline constexpr char kServerStarted[] = "server.started";
inline constexpr char kServerStopped[] = "server.stopped";
inline constexpr char kLogCheckpoint[] = "log.checkpoint";
inline constexpr char kClockTick[] = "clock.tick";

struct ServerStarted {
  std::string version;      // hri version
  std::string build;        // compiler and build type
  std::string config_hash;  // hex SHA-256 of the canonical effective configuration
  nlohmann::json config;    // the effective configuration
  std::int64_t pid = 0;
  std::string signing_key_id;  // which key signs this run's checkpoints
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(ServerStarted, version, build, config_hash, config, pid,
                                   signing_key_id)

struct ServerStopped {
  std::string reason;          // "SIGTERM", "SIGINT", "shutdown"
  std::int64_t uptime_us = 0;  // µs since server.started
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(ServerStopped, reason, uptime_us)

struct LogCheckpoint {
  std::int64_t head_seq = 0;  // last event the signature covers
  std::string head_hash;      // its chain hash (hex)
  std::string signature;      // hex Ed25519 over checkpoint_message(head_seq, head_hash)
  std::string key_id;         // first 16 hex digits of SHA-256(public key)
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(LogCheckpoint, head_seq, head_hash, signature, key_id)

struct ClockTick {
  Micros at = 0;                     // event time reached; equals occurred_at
  std::vector<std::string> waiting;  // reducers that asked for it
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(ClockTick, at, waiting)

// What a checkpoint signature covers.
inline std::string checkpoint_message(std::int64_t head_seq, const std::string& head_hash) {
  return "hri-checkpoint-v1\n" + std::to_string(head_seq) + "\n" + head_hash;
}

}  // namespace hri
