// The event envelope: what every record in the log carries, whatever its type.
//
// Wire and storage form (JSON object, keys sorted in the canonical form that the hash covers):
//   seq            int    gap-free position in the log, assigned by the log (0 before append)
//   id             string UUID; given by the producer or generated time-ordered (UUIDv7-style);
//                         appending an id again is idempotent and returns the original seq
//   mode           string "live" | "simulated" | "replay"
//   type           string dotted name from the catalogue, e.g. "speech.utterance"
//   schema_version int    version of the payload's schema
//   source         string producer label ("kinect0", "api", "reducer:event_counts")
//   session        string interaction session the event belongs to
//   user_id        string person the event is about; absent when unknown
//   occurred_at    int    µs since the Unix epoch, when it happened in the world (DESIGN "Time")
//   recorded_at    int    µs since the Unix epoch, when the log appended it
//   caused_by      [int]  seqs a derived event was computed from (provenance)
//   payload        object the type's payload, valid against its schema
//   hash           string hex SHA-256 over the previous event's hash and this canonical envelope
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/status.h"

namespace hri {

using Micros = std::int64_t;  // µs since the Unix epoch

enum class Mode { kLive, kSimulated, kReplay };
std::string_view to_string(Mode m);
std::optional<Mode> parse_mode(std::string_view s);

struct Event {
  std::int64_t seq = 0;  // assigned by the log
  std::string id;        // UUID text, lower case; empty: the log generates one
  Mode mode = Mode::kLive;
  std::string type;                     // dotted type name
  int schema_version = 1;               // payload schema version
  std::string source;                   // producer label
  std::string session;                  // interaction session
  std::optional<std::string> user_id;   // person the event is about
  Micros occurred_at = 0;               // µs, world time of the happening
  Micros recorded_at = 0;               // µs, set by the log at append
  std::vector<std::int64_t> caused_by;  // provenance: seqs this was derived from
  nlohmann::json payload = nlohmann::json::object();
  std::string hash;  // hex SHA-256 chain hash, set by the log
};

using EventPtr = std::shared_ptr<const Event>;

// Full envelope as JSON (the wire form served by the API).
nlohmann::json to_json(const Event& e);

// Parses an event posted by a producer. Fields the log assigns (seq, recorded_at, hash) are
// ignored if present. Missing `mode` means live, missing `schema_version` means 1, missing
// `occurred_at` is an error (producers must say when things happened). The Status names the
// offending field as a JSON pointer.
Result<Event> event_from_json(const nlohmann::json& j);

// Parses a stored event (every field present, including seq, recorded_at and hash).
Result<Event> stored_event_from_json(const nlohmann::json& j);

// Checks that the envelope's strings (id, type, source, session, user_id) are valid UTF-8 and
// the id, when given, is a UUID: what the log needs to serialise and hash the envelope.
Status validate_envelope_text(const Event& e);

// An integer from JSON without undefined behaviour: integers that fit in int64, and floats with
// an integral value in range (1e3); nullopt for anything else (1e300, 2.5, "7").
std::optional<std::int64_t> json_int(const nlohmann::json& v);

// `key` as one reference token of a JSON pointer (RFC 6901: '~' → "~0", '/' → "~1"), for the
// `field` of a Status that names where in a document the problem is.
std::string json_pointer_token(std::string_view key);

// Compact JSON of `j`, as nlohmann's dump() writes it (keys sorted, nothing escaped but '"',
// '\\' and control characters), only faster; nullopt when a string is not valid UTF-8.
std::optional<std::string> dump_json(const nlohmann::json& j);

// The canonical bytes the chain hash covers: the envelope without `hash`, as compact JSON with
// sorted keys. `payload_text` is the payload exactly as stored.
std::string canonical_envelope(const Event& e, std::string_view payload_text);

// A new time-ordered UUID (version 7: 48-bit ms timestamp, then random bits). Any thread.
std::string new_uuid_v7();
// A deterministic UUID (version 8) from a name, for derived events: the same inputs give the same
// id, so re-deriving after a restart is idempotent.
std::string name_uuid(std::string_view name);
// Checks the 8-4-4-4-12 hex form; returns the 16 bytes.
Result<std::string> uuid_to_bytes(std::string_view text);
std::string uuid_from_bytes(std::string_view bytes16);

// Wall clock in µs since the epoch. Only producers and the log call it; reducers never do.
Micros now_micros();

}  // namespace hri
