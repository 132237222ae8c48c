#include "storage/events/catalogue.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace hri {

// Defined in the generated embedded_schemas.cpp: {file name, contents}, null-terminated.
struct EmbeddedFile {
  const char* name;
  const char* text;
};
extern const EmbeddedFile kEmbeddedSchemas[];

namespace {

bool type_matches(const std::string& t, const nlohmann::json& v) {
  if (t == "object") return v.is_object();
  if (t == "array") return v.is_array();
  if (t == "string") return v.is_string();
  if (t == "integer")
    return v.is_number_integer() ||
           (v.is_number_float() && std::floor(v.get<double>()) == v.get<double>());
  if (t == "number") return v.is_number();
  if (t == "boolean") return v.is_boolean();
  if (t == "null") return v.is_null();
  return false;
}

std::string escape_pointer(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

std::string show(const nlohmann::json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

}  // namespace

Status validate_json(const nlohmann::json& schema, const nlohmann::json& v,
                     const std::string& where) {
  const std::string at = where.empty() ? "/" : where;
  if (schema.is_boolean()) {
    if (schema.get<bool>()) return Status::Ok();
    return Status::InvalidArgument("field is not allowed here", at);
  }
  if (auto t = schema.find("type"); t != schema.end()) {
    bool ok = false;
    std::string names;
    if (t->is_string()) {
      ok = type_matches(t->get<std::string>(), v);
      names = t->get<std::string>();
    } else {
      for (const auto& x : *t) {
        ok = ok || type_matches(x.get<std::string>(), v);
        names += (names.empty() ? "" : " or ") + x.get<std::string>();
      }
    }
    if (!ok) return Status::InvalidArgument("must be " + names + ", got " + show(v), at);
  }
  if (auto e = schema.find("enum"); e != schema.end()) {
    if (std::find(e->begin(), e->end(), v) == e->end())
      return Status::InvalidArgument("must be one of " + show(*e) + ", got " + show(v), at);
  }
  if (auto c = schema.find("const"); c != schema.end() && *c != v)
    return Status::InvalidArgument("must be " + show(*c), at);
  if (v.is_number()) {
    double x = v.get<double>();
    if (auto m = schema.find("minimum"); m != schema.end() && x < m->get<double>())
      return Status::InvalidArgument("must be >= " + show(*m) + ", got " + show(v), at);
    if (auto m = schema.find("maximum"); m != schema.end() && x > m->get<double>())
      return Status::InvalidArgument("must be <= " + show(*m) + ", got " + show(v), at);
    if (auto m = schema.find("exclusiveMinimum"); m != schema.end() && x <= m->get<double>())
      return Status::InvalidArgument("must be > " + show(*m) + ", got " + show(v), at);
    if (auto m = schema.find("exclusiveMaximum"); m != schema.end() && x >= m->get<double>())
      return Status::InvalidArgument("must be < " + show(*m) + ", got " + show(v), at);
  }
  if (v.is_string()) {
    auto n = v.get_ref<const std::string&>().size();
    if (auto m = schema.find("minLength"); m != schema.end() && n < m->get<size_t>())
      return Status::InvalidArgument("must have at least " + show(*m) + " characters", at);
    if (auto m = schema.find("maxLength"); m != schema.end() && n > m->get<size_t>())
      return Status::InvalidArgument("must have at most " + show(*m) + " characters", at);
  }
  if (v.is_array()) {
    if (auto m = schema.find("minItems"); m != schema.end() && v.size() < m->get<size_t>())
      return Status::InvalidArgument("must have at least " + show(*m) + " items", at);
    if (auto m = schema.find("maxItems"); m != schema.end() && v.size() > m->get<size_t>())
      return Status::InvalidArgument("must have at most " + show(*m) + " items", at);
    if (auto items = schema.find("items"); items != schema.end()) {
      for (size_t i = 0; i < v.size(); ++i) {
        Status s = validate_json(*items, v[i], where + "/" + std::to_string(i));
        if (!s.ok()) return s;
      }
    }
  }
  if (v.is_object()) {
    if (auto r = schema.find("required"); r != schema.end()) {
      for (const auto& k : *r) {
        const auto& key = k.get_ref<const std::string&>();
        if (!v.contains(key))
          return Status::InvalidArgument("missing required field '" + key + "'",
                                         where + "/" + escape_pointer(key));
      }
    }
    auto props = schema.find("properties");
    auto extra = schema.find("additionalProperties");
    for (auto it = v.begin(); it != v.end(); ++it) {
      const std::string child = where + "/" + escape_pointer(it.key());
      if (props != schema.end() && props->contains(it.key())) {
        Status s = validate_json((*props)[it.key()], it.value(), child);
        if (!s.ok()) return s;
      } else if (extra != schema.end()) {
        if (extra->is_boolean() && !extra->get<bool>())
          return Status::InvalidArgument("unknown field '" + it.key() + "'", child);
        Status s = validate_json(*extra, it.value(), child);
        if (!s.ok()) return s;
      }
    }
  }
  return Status::Ok();
}

const Catalogue& Catalogue::builtin() {
  static const Catalogue* cat = [] {
    auto* c = new Catalogue();
    for (const EmbeddedFile* f = kEmbeddedSchemas; f->name; ++f) {
      // "<type>.v<N>.json"
      std::string file = f->name;
      auto v = file.rfind(".v");
      auto dot = file.rfind(".json");
      if (v == std::string::npos || dot == std::string::npos || dot <= v + 2)
        throw std::logic_error("schema file name not <type>.v<N>.json: " + file);
      std::string name = file.substr(0, v);
      int version = std::stoi(file.substr(v + 2, dot - v - 2));
      nlohmann::json schema;
      try {
        schema = nlohmann::json::parse(f->text);
      } catch (const nlohmann::json::exception& e) {
        throw std::logic_error("embedded schema " + file + " is not JSON: " + e.what());
      }
      Status s = c->add_schema(name, version, schema);
      if (!s.ok()) throw std::logic_error("embedded schema " + file + ": " + s.to_string());
    }
    return c;
  }();
  return *cat;
}

Status Catalogue::add_schema(std::string_view name, int version, const nlohmann::json& schema) {
  if (!schema.is_object()) return Status::InvalidArgument("schema must be an object");
  if (schema.value("type", "") != "object")
    return Status::InvalidArgument("a payload schema must have \"type\": \"object\"");
  auto& versions = types_[std::string(name)];
  if (versions.count(version)) return Status::InvalidArgument("type version already defined");
  EventType t;
  t.name = name;
  t.version = version;
  t.schema = schema;
  t.derived = schema.value("x-derived", false);
  t.owner = schema.value("x-owner", "");
  t.description = schema.value("description", "");
  if (auto p = schema.find("properties"); p != schema.end()) {
    for (auto it = p->begin(); it != p->end(); ++it)
      if (it->is_object() && it->value("x-personal", false)) t.personal.push_back(it.key());
  }
  versions.emplace(version, std::move(t));
  return Status::Ok();
}

Status Catalogue::add_schema_dir(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return Status::NotFound("schema folder " + dir + " does not exist");
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, ec))
    if (entry.path().extension() == ".json") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  for (const auto& p : files) {
    const std::string file = p.filename().string();
    const auto v = file.rfind(".v");
    int version = 0;
    try {
      if (v == std::string::npos) throw std::invalid_argument(file);
      version = std::stoi(file.substr(v + 2));
    } catch (const std::exception&) {
      return Status::InvalidArgument(p.string() + ": schema files are named <type>.v<N>.json");
    }
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    nlohmann::json schema;
    try {
      schema = nlohmann::json::parse(ss.str());
    } catch (const nlohmann::json::exception& e) {
      return Status::InvalidArgument(p.string() + " is not JSON: " + e.what());
    }
    Status s = add_schema(file.substr(0, v), version, schema);
    if (!s.ok()) return s.with_context(p.string());
  }
  return Status::Ok();
}

void Catalogue::add_upgrade(std::string_view name, int from_version, PayloadUpgrade fn) {
  upgrades_[std::string(name)][from_version] = std::move(fn);
}

const EventType* Catalogue::find(std::string_view name, int version) const {
  auto it = types_.find(name);
  if (it == types_.end()) return nullptr;
  auto v = it->second.find(version);
  return v == it->second.end() ? nullptr : &v->second;
}

const EventType* Catalogue::latest(std::string_view name) const {
  auto it = types_.find(name);
  if (it == types_.end() || it->second.empty()) return nullptr;
  return &it->second.rbegin()->second;
}

std::vector<const EventType*> Catalogue::all() const {
  std::vector<const EventType*> out;
  for (const auto& [name, versions] : types_)
    for (const auto& [v, t] : versions) out.push_back(&t);
  return out;
}

Status Catalogue::validate(const Event& e) const {
  const EventType* latest_t = latest(e.type);
  if (!latest_t) return Status::InvalidArgument("unknown event type '" + e.type + "'", "/type");
  const EventType* t = find(e.type, e.schema_version);
  if (!t) {
    return Status::InvalidArgument("type '" + e.type + "' has no schema version " +
                                       std::to_string(e.schema_version) + " (latest is " +
                                       std::to_string(latest_t->version) + ")",
                                   "/schema_version");
  }
  Status s = validate_json(t->schema, e.payload, "/payload");
  if (!s.ok()) return s.with_context(e.type + " v" + std::to_string(e.schema_version));
  return Status::Ok();
}

Status Catalogue::upgrade(Event* e) const {
  const EventType* t = latest(e->type);
  if (!t) return Status::Corruption("stored event has unknown type '" + e->type + "'", "/type");
  if (e->schema_version > t->version)
    return Status::NotSupported("event of " + e->type + " v" + std::to_string(e->schema_version) +
                                " was written by a newer hri");
  auto ups = upgrades_.find(e->type);
  while (e->schema_version < t->version) {
    if (ups == upgrades_.end() || !ups->second.count(e->schema_version))
      return Status::NotSupported("no upgrade for " + e->type + " from v" +
                                  std::to_string(e->schema_version));
    Status s = ups->second.at(e->schema_version)(&e->payload);
    if (!s.ok()) return s;
    ++e->schema_version;
  }
  return Status::Ok();
}

nlohmann::json Catalogue::describe() const {
  nlohmann::json types = nlohmann::json::array();
  for (const EventType* t : all()) {
    types.push_back({{"type", t->name},
                     {"version", t->version},
                     {"derived", t->derived},
                     {"owner", t->owner},
                     {"description", t->description},
                     {"personal", t->personal},
                     {"schema", t->schema}});
  }
  return {{"types", types}};
}

}  // namespace hri
