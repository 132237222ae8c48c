// The event vocabulary: every known type and version with its JSON schema, whether only reducers
// may write it, and which payload fields are personal (DESIGN "Personal data").
//
// Schemas live in storage/events/schema/<type>.v<N>.json and are embedded at build time. They use
// a subset of JSON Schema (draft 2020-12): type, properties, required, additionalProperties,
// items, enum, const, minimum, maximum, exclusiveMinimum, exclusiveMaximum, minLength, maxLength,
// minItems, maxItems; plus hri's own annotations at the top level: "x-derived" (bool: written by
// reducers alone), "x-owner" (the issue that owns the type), and on a top-level property
// "x-personal" (true: encrypted with the person's key; a string names a scope: the field is
// sealed with a key of its own per scope and UTC day, "<subject>/<scope>/<YYYY-MM-DD>", so that
// retention can destroy, say, raw face images after N days while the person's other fields stay).
//
// Thread-safety: a Catalogue is built once and then only read; reads are safe from any thread.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/event.h"
#include "storage/events/status.h"

namespace hri {

struct SchemaNode;  // a compiled schema (catalogue.cpp)

struct EventType {
  std::string name;       // dotted type name
  int version = 1;        // schema version
  nlohmann::json schema;  // the payload's JSON schema
  bool derived = false;   // only reducers may write it
  std::string owner;      // issue that owns it ("Foundation")
  std::string description;
  std::vector<std::string> personal;           // top-level payload fields encrypted per person
  std::vector<std::string> personal_scope;     // parallel to `personal`: "" or the field's scope
  std::shared_ptr<const SchemaNode> compiled;  // `schema`, compiled for validation
};

// Converts a payload of version `from` to version `from + 1` of the same type.
using PayloadUpgrade = std::function<Status(nlohmann::json* payload)>;

class Catalogue {
 public:
  // Every type embedded in this build. Built on first use; lives for the process.
  static const Catalogue& builtin();

  // Adds a type from its schema document. Fails if the schema is malformed or the (name,
  // version) exists.
  Status add_schema(std::string_view name, int version, const nlohmann::json& schema);
  // Registers how to upgrade a payload from `from_version` to `from_version + 1`.
  // Adds every <type>.v<N>.json in `dir` (an integrator's own types), in name order.
  Status add_schema_dir(const std::string& dir);
  void add_upgrade(std::string_view name, int from_version, PayloadUpgrade fn);

  const EventType* find(std::string_view name, int version) const;
  const EventType* latest(std::string_view name) const;
  bool known(std::string_view name) const { return latest(name) != nullptr; }
  std::vector<const EventType*> all() const;

  // Checks that the type and version are known and the payload satisfies the schema. The Status
  // names the first offending field as a JSON pointer under "/payload".
  Status validate(const Event& e) const;
  // Brings a stored event's payload to the latest version of its type (STYLE: "upgrade old
  // records on read"). No-op when already latest.
  Status upgrade(Event* e) const;

  // GET /api/v1/schema:
  // {"types":[{"type","version","derived","owner","description","personal","schema"}]}
  nlohmann::json describe() const;

 private:
  std::map<std::string, std::map<int, EventType>, std::less<>> types_;
  std::map<std::string, std::map<int, PayloadUpgrade>, std::less<>> upgrades_;
};

// Validates `value` against a schema of the subset above; `where` is the JSON pointer of value.
Status validate_json(const nlohmann::json& schema, const nlohmann::json& value,
                     const std::string& where);

}  // namespace hri
