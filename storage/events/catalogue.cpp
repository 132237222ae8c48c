#include "storage/events/catalogue.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "storage/events/embedded_file.h"

namespace hri {

// Defined in the generated kEmbeddedSchemas_embedded.cpp.
extern const EmbeddedFile kEmbeddedSchemas[];

namespace {

std::string show(const nlohmann::json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

}  // namespace

// A schema compiled once into plain members, so that validating an event does no map lookups
// and builds no strings unless it fails.
struct SchemaNode {
  enum Type : unsigned {
    kObject = 1,
    kArray = 2,
    kString = 4,
    kInteger = 8,
    kNumber = 16,
    kBoolean = 32,
    kNull = 64
  };
  bool reject_all = false;  // the schema `false`
  unsigned types = 0;       // allowed types (0: any)
  std::string type_names;   // "string or null", for messages
  std::optional<nlohmann::json> enum_values, const_value;
  std::optional<double> minimum, maximum, exclusive_minimum, exclusive_maximum;
  std::optional<size_t> min_length, max_length, min_items, max_items;
  std::unique_ptr<SchemaNode> items;
  std::vector<std::pair<std::string, std::unique_ptr<SchemaNode>>> properties;  // sorted by name
  std::vector<std::string> required;
  bool forbid_extra = false;          // additionalProperties: false
  std::unique_ptr<SchemaNode> extra;  // additionalProperties: {schema}
};

namespace {

// The JSON pointer of the value being checked, as a chain of stack frames; rendered only when
// there is something to report.
struct Path {
  const Path* parent = nullptr;
  std::string_view key;  // object member, or
  size_t index = 0;      // array element when key is empty and is_index
  bool is_index = false;
};

std::string render(const Path* p, const std::string& root) {
  std::vector<const Path*> chain;
  for (; p; p = p->parent) chain.push_back(p);
  std::string out = root;
  for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
    out += '/';
    if ((*it)->is_index)
      out += std::to_string((*it)->index);
    else
      out += json_pointer_token(std::string((*it)->key));
  }
  return out.empty() ? "/" : out;
}

Result<std::unique_ptr<SchemaNode>> compile(const nlohmann::json& j) {
  auto n = std::make_unique<SchemaNode>();
  if (j.is_boolean()) {
    n->reject_all = !j.get<bool>();
    return n;
  }
  if (!j.is_object()) return Status::InvalidArgument("a schema must be an object or a boolean");
  try {
    auto type_bit = [](const std::string& t) -> unsigned {
      if (t == "object") return SchemaNode::kObject;
      if (t == "array") return SchemaNode::kArray;
      if (t == "string") return SchemaNode::kString;
      if (t == "integer") return SchemaNode::kInteger;
      if (t == "number") return SchemaNode::kNumber;
      if (t == "boolean") return SchemaNode::kBoolean;
      if (t == "null") return SchemaNode::kNull;
      return 0;
    };
    if (auto t = j.find("type"); t != j.end()) {
      std::vector<std::string> names = t->is_string()
                                           ? std::vector<std::string>{t->get<std::string>()}
                                           : t->get<std::vector<std::string>>();
      for (const auto& name : names) {
        unsigned bit = type_bit(name);
        if (!bit) return Status::InvalidArgument("unknown schema type '" + name + "'");
        n->types |= bit;
        n->type_names += (n->type_names.empty() ? "" : " or ") + name;
      }
    }
    if (auto e = j.find("enum"); e != j.end()) n->enum_values = *e;
    if (auto c = j.find("const"); c != j.end()) n->const_value = *c;
    auto num = [&](const char* key, std::optional<double>* out) {
      if (auto it = j.find(key); it != j.end()) *out = it->get<double>();
    };
    auto count = [&](const char* key, std::optional<size_t>* out) {
      if (auto it = j.find(key); it != j.end()) *out = it->get<size_t>();
    };
    num("minimum", &n->minimum);
    num("maximum", &n->maximum);
    num("exclusiveMinimum", &n->exclusive_minimum);
    num("exclusiveMaximum", &n->exclusive_maximum);
    count("minLength", &n->min_length);
    count("maxLength", &n->max_length);
    count("minItems", &n->min_items);
    count("maxItems", &n->max_items);
    if (auto it = j.find("items"); it != j.end()) {
      auto c = compile(*it);
      if (!c.ok()) return c.status().with_context("items");
      n->items = std::move(c.value());
    }
    if (auto it = j.find("properties"); it != j.end()) {
      for (auto p = it->begin(); p != it->end(); ++p) {
        auto c = compile(p.value());
        if (!c.ok()) return c.status().with_context("property " + p.key());
        n->properties.emplace_back(p.key(), std::move(c.value()));
      }
      std::sort(n->properties.begin(), n->properties.end(),
                [](const auto& a, const auto& b) { return a.first < b.first; });
    }
    if (auto it = j.find("required"); it != j.end())
      n->required = it->get<std::vector<std::string>>();
    if (auto it = j.find("additionalProperties"); it != j.end()) {
      if (it->is_boolean()) {
        n->forbid_extra = !it->get<bool>();
      } else {
        auto c = compile(*it);
        if (!c.ok()) return c.status().with_context("additionalProperties");
        n->extra = std::move(c.value());
      }
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(std::string("malformed schema: ") + e.what());
  }
  return n;
}

bool has_type(const SchemaNode& n, const nlohmann::json& v) {
  if (n.types == 0) return true;
  unsigned t = 0;
  switch (v.type()) {
    case nlohmann::json::value_t::object:
      t = SchemaNode::kObject;
      break;
    case nlohmann::json::value_t::array:
      t = SchemaNode::kArray;
      break;
    case nlohmann::json::value_t::string:
      t = SchemaNode::kString;
      break;
    case nlohmann::json::value_t::boolean:
      t = SchemaNode::kBoolean;
      break;
    case nlohmann::json::value_t::null:
      t = SchemaNode::kNull;
      break;
    case nlohmann::json::value_t::number_integer:
    case nlohmann::json::value_t::number_unsigned:
      t = SchemaNode::kInteger | SchemaNode::kNumber;
      break;
    case nlohmann::json::value_t::number_float: {
      double d = v.get<double>();
      t = SchemaNode::kNumber | (std::floor(d) == d ? SchemaNode::kInteger : 0u);
      break;
    }
    default:
      break;
  }
  return (n.types & t) != 0;
}

Status check(const SchemaNode& n, const nlohmann::json& v, const Path* path,
             const std::string& root) {
  auto fail = [&](const std::string& msg) {
    return Status::InvalidArgument(msg, render(path, root));
  };
  if (n.reject_all) return fail("field is not allowed here");
  if (!has_type(n, v)) return fail("must be " + n.type_names + ", got " + show(v));
  if (n.enum_values &&
      std::find(n.enum_values->begin(), n.enum_values->end(), v) == n.enum_values->end())
    return fail("must be one of " + show(*n.enum_values) + ", got " + show(v));
  if (n.const_value && *n.const_value != v) return fail("must be " + show(*n.const_value));
  if (v.is_number()) {
    const double x = v.get<double>();
    if (n.minimum && x < *n.minimum)
      return fail("must be >= " + show(*n.minimum) + ", got " + show(v));
    if (n.maximum && x > *n.maximum)
      return fail("must be <= " + show(*n.maximum) + ", got " + show(v));
    if (n.exclusive_minimum && x <= *n.exclusive_minimum)
      return fail("must be > " + show(*n.exclusive_minimum) + ", got " + show(v));
    if (n.exclusive_maximum && x >= *n.exclusive_maximum)
      return fail("must be < " + show(*n.exclusive_maximum) + ", got " + show(v));
  } else if (v.is_string()) {
    const size_t len = v.get_ref<const std::string&>().size();
    if (n.min_length && len < *n.min_length)
      return fail("must have at least " + std::to_string(*n.min_length) + " characters");
    if (n.max_length && len > *n.max_length)
      return fail("must have at most " + std::to_string(*n.max_length) + " characters");
  } else if (v.is_array()) {
    if (n.min_items && v.size() < *n.min_items)
      return fail("must have at least " + std::to_string(*n.min_items) + " items");
    if (n.max_items && v.size() > *n.max_items)
      return fail("must have at most " + std::to_string(*n.max_items) + " items");
    if (n.items) {
      for (size_t i = 0; i < v.size(); ++i) {
        Path child{path, {}, i, true};
        Status s = check(*n.items, v[i], &child, root);
        if (!s.ok()) return s;
      }
    }
  } else if (v.is_object()) {
    for (const auto& key : n.required) {
      if (!v.contains(key)) {
        Path child{path, key};
        return Status::InvalidArgument("missing required field '" + key + "'",
                                       render(&child, root));
      }
    }
    for (auto it = v.begin(); it != v.end(); ++it) {
      Path child{path, it.key()};
      auto p =
          std::lower_bound(n.properties.begin(), n.properties.end(), it.key(),
                           [](const auto& prop, const std::string& k) { return prop.first < k; });
      const SchemaNode* sub = nullptr;
      if (p != n.properties.end() && p->first == it.key())
        sub = p->second.get();
      else if (n.forbid_extra)
        return Status::InvalidArgument("unknown field '" + it.key() + "'", render(&child, root));
      else
        sub = n.extra.get();
      if (sub) {
        Status s = check(*sub, it.value(), &child, root);
        if (!s.ok()) return s;
      }
    }
  }
  return Status::Ok();
}

}  // namespace

Status validate_json(const nlohmann::json& schema, const nlohmann::json& v,
                     const std::string& where) {
  auto node = compile(schema);
  if (!node.ok()) return node.status();
  return check(**node, v, nullptr, where);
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
  EventType t;
  if (auto p = schema.find("properties"); p != schema.end()) {
    for (auto it = p->begin(); it != p->end(); ++it) {
      if (!it->is_object()) continue;
      auto xp = it->find("x-personal");
      if (xp == it->end() || (xp->is_boolean() && !xp->get<bool>())) continue;
      if (!xp->is_boolean() && !(xp->is_string() && !xp->get<std::string>().empty() &&
                                 xp->get<std::string>().find('/') == std::string::npos))
        return Status::InvalidArgument("x-personal of " + it.key() +
                                       " must be a boolean or a scope name without '/'");
      t.personal.push_back(it.key());
      t.personal_scope.push_back(xp->is_string() ? xp->get<std::string>() : "");
    }
  }
  auto& versions = types_[std::string(name)];
  if (versions.count(version)) return Status::InvalidArgument("type version already defined");
  auto compiled = compile(schema);
  if (!compiled.ok()) return compiled.status();
  t.compiled = std::shared_ptr<const SchemaNode>(std::move(compiled.value()));
  t.name = name;
  t.version = version;
  t.schema = schema;
  t.derived = schema.value("x-derived", false);
  t.owner = schema.value("x-owner", "");
  t.description = schema.value("description", "");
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
  Status s = check(*t->compiled, e.payload, nullptr, "/payload");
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
