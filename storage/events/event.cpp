#include "storage/events/event.h"

#include <array>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>
#include <random>
#include <type_traits>

namespace hri {
namespace {

constexpr char kHex[] = "0123456789abcdef";

std::string hex(const unsigned char* p, size_t n) {
  std::string out(n * 2, '0');
  for (size_t i = 0; i < n; ++i) {
    out[2 * i] = kHex[p[i] >> 4];
    out[2 * i + 1] = kHex[p[i] & 15];
  }
  return out;
}

std::string format_uuid(const std::array<unsigned char, 16>& b) {
  std::string h = hex(b.data(), b.size());
  return h.substr(0, 8) + "-" + h.substr(8, 4) + "-" + h.substr(12, 4) + "-" + h.substr(16, 4) +
         "-" + h.substr(20);
}

// FNV-1a based 128-bit mix; name_uuid needs stability, not cryptographic strength.
std::array<unsigned char, 16> mix128(std::string_view s) {
  uint64_t h1 = 1469598103934665603ULL, h2 = 0x9e3779b97f4a7c15ULL;
  for (unsigned char c : s) {
    h1 = (h1 ^ c) * 1099511628211ULL;
    h2 = (h2 ^ c) * 0x100000001b3ULL + (h1 >> 29);
  }
  // final avalanche (splitmix64)
  auto fin = [](uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  h1 = fin(h1 ^ h2);
  h2 = fin(h2 + h1);
  std::array<unsigned char, 16> b{};
  for (int i = 0; i < 8; ++i) {
    b[i] = static_cast<unsigned char>(h1 >> (56 - 8 * i));
    b[8 + i] = static_cast<unsigned char>(h2 >> (56 - 8 * i));
  }
  return b;
}

template <typename T>
Status need(const nlohmann::json& j, const char* key, T* out, bool required = true) {
  auto it = j.find(key);
  if (it == j.end() || it->is_null()) {
    if (required)
      return Status::InvalidArgument(std::string("missing required field '") + key + "'",
                                     std::string("/") + key);
    return Status::Ok();
  }
  const auto wrong = [&] {
    return Status::InvalidArgument(std::string("field '") + key + "' has the wrong type",
                                   std::string("/") + key);
  };
  if constexpr (std::is_integral_v<T>) {
    if (!it->is_number()) return wrong();
    auto v = json_int(*it);
    if (!v || *v < std::numeric_limits<T>::min() || *v > std::numeric_limits<T>::max())
      return Status::InvalidArgument(std::string("field '") + key + "' must be an integer in range",
                                     std::string("/") + key);
    *out = static_cast<T>(*v);
  } else if constexpr (std::is_same_v<T, std::vector<std::int64_t>>) {
    if (!it->is_array()) return wrong();
    out->clear();
    for (const auto& x : *it) {
      auto v = json_int(x);
      if (!v) return wrong();
      out->push_back(*v);
    }
  } else {
    try {
      *out = it->get<T>();
    } catch (const nlohmann::json::exception&) {
      return wrong();
    }
  }
  return Status::Ok();
}

Status parse_common(const nlohmann::json& j, Event* e, bool stored) {
  if (!j.is_object()) return Status::InvalidArgument("an event must be a JSON object", "");
  Status s;
  if (!(s = need(j, "type", &e->type)).ok()) return s;
  if (e->type.empty()) return Status::InvalidArgument("field 'type' is empty", "/type");
  if (!(s = need(j, "id", &e->id, stored)).ok()) return s;
  if (!e->id.empty()) {
    auto b = uuid_to_bytes(e->id);
    if (!b.ok()) return b.status();
    e->id = uuid_from_bytes(*b);  // normalise to lower case
  }
  std::string mode = "live";
  if (!(s = need(j, "mode", &mode, stored)).ok()) return s;
  auto m = parse_mode(mode);
  if (!m) return Status::InvalidArgument("field 'mode' must be live, simulated or replay", "/mode");
  e->mode = *m;
  if (!(s = need(j, "schema_version", &e->schema_version, stored)).ok()) return s;
  if (e->schema_version < 1)
    return Status::InvalidArgument("field 'schema_version' must be >= 1", "/schema_version");
  if (!(s = need(j, "source", &e->source, stored)).ok()) return s;
  if (!(s = need(j, "session", &e->session, stored)).ok()) return s;
  std::string user;
  if (!(s = need(j, "user_id", &user, false)).ok()) return s;
  if (!user.empty()) e->user_id = user;
  if (!(s = need(j, "occurred_at", &e->occurred_at)).ok()) return s;
  if (e->occurred_at < 0)
    return Status::InvalidArgument("field 'occurred_at' must be >= 0 (µs since the epoch)",
                                   "/occurred_at");
  if (!(s = need(j, "caused_by", &e->caused_by, false)).ok()) return s;
  auto p = j.find("payload");
  if (p == j.end()) {
    if (stored) return Status::InvalidArgument("missing required field 'payload'", "/payload");
    e->payload = nlohmann::json::object();
  } else {
    if (!p->is_object())
      return Status::InvalidArgument("field 'payload' must be an object", "/payload");
    e->payload = *p;
  }
  if (stored) {
    if (!(s = need(j, "seq", &e->seq)).ok()) return s;
    if (!(s = need(j, "recorded_at", &e->recorded_at)).ok()) return s;
    if (!(s = need(j, "hash", &e->hash)).ok()) return s;
  }
  return Status::Ok();
}

}  // namespace

namespace {

// Word-at-a-time tests over 8 bytes (payload text is mostly plain ASCII).
inline std::uint64_t load8(const char* p) {
  std::uint64_t x;
  std::memcpy(&x, p, 8);
  return x;
}
constexpr std::uint64_t kOnes = 0x0101010101010101ULL, kHighs = 0x8080808080808080ULL;
inline std::uint64_t has_byte(std::uint64_t x, unsigned char b) {
  std::uint64_t y = x ^ (kOnes * b);
  return (y - kOnes) & ~y & kHighs;
}

bool valid_utf8(std::string_view s) {
  size_t i = 0;
  while (i < s.size()) {
    if (i + 8 <= s.size() && (load8(s.data() + i) & kHighs) == 0) {
      i += 8;
      continue;
    }
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      ++i;
      continue;
    }
    size_t len;
    std::uint32_t cp;
    if ((c & 0xe0) == 0xc0) {
      len = 2;
      cp = c & 0x1f;
    } else if ((c & 0xf0) == 0xe0) {
      len = 3;
      cp = c & 0x0f;
    } else if ((c & 0xf8) == 0xf0) {
      len = 4;
      cp = c & 0x07;
    } else {
      return false;
    }
    if (i + len > s.size()) return false;
    for (size_t k = 1; k < len; ++k) {
      const auto d = static_cast<unsigned char>(s[i + k]);
      if ((d & 0xc0) != 0x80) return false;
      cp = cp << 6 | (d & 0x3f);
    }
    const bool overlong =
        (len == 2 && cp < 0x80) || (len == 3 && cp < 0x800) || (len == 4 && cp < 0x10000);
    if (overlong || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return false;
    i += len;
  }
  return true;
}

}  // namespace

Status validate_envelope_text(const Event& e) {
  const std::pair<const std::string*, const char*> fields[] = {
      {&e.type, "/type"}, {&e.source, "/source"}, {&e.session, "/session"}, {&e.id, "/id"}};
  for (const auto& [v, field] : fields)
    if (!valid_utf8(*v)) return Status::InvalidArgument("not valid UTF-8", field);
  if (e.user_id && !valid_utf8(*e.user_id))
    return Status::InvalidArgument("not valid UTF-8", "/user_id");
  if (!e.id.empty()) {
    auto b = uuid_to_bytes(e.id);
    if (!b.ok()) return b.status();
  }
  return Status::Ok();
}

std::optional<std::int64_t> json_int(const nlohmann::json& v) {
  if (v.is_number_integer()) {
    if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX))
      return std::nullopt;
    return v.get<std::int64_t>();
  }
  if (v.is_number_float()) {
    const double d = v.get<double>();
    // [-2^63, 2^63): the doubles that convert to int64 without undefined behaviour.
    if (std::floor(d) != d || d < -9223372036854775808.0 || d >= 9223372036854775808.0)
      return std::nullopt;
    return static_cast<std::int64_t>(d);
  }
  return std::nullopt;
}

std::string_view to_string(Mode m) {
  switch (m) {
    case Mode::kLive:
      return "live";
    case Mode::kSimulated:
      return "simulated";
    case Mode::kReplay:
      return "replay";
  }
  return "live";
}

std::optional<Mode> parse_mode(std::string_view s) {
  if (s == "live") return Mode::kLive;
  if (s == "simulated") return Mode::kSimulated;
  if (s == "replay") return Mode::kReplay;
  return std::nullopt;
}

nlohmann::json to_json(const Event& e) {
  nlohmann::json j = {{"seq", e.seq},
                      {"id", e.id},
                      {"mode", to_string(e.mode)},
                      {"type", e.type},
                      {"schema_version", e.schema_version},
                      {"source", e.source},
                      {"session", e.session},
                      {"occurred_at", e.occurred_at},
                      {"recorded_at", e.recorded_at},
                      {"caused_by", e.caused_by},
                      {"payload", e.payload},
                      {"hash", e.hash}};
  if (e.user_id) j["user_id"] = *e.user_id;
  return j;
}

Result<Event> event_from_json(const nlohmann::json& j) {
  Event e;
  Status s = parse_common(j, &e, false);
  if (!s.ok()) return s;
  return e;
}

Result<Event> stored_event_from_json(const nlohmann::json& j) {
  Event e;
  Status s = parse_common(j, &e, true);
  if (!s.ok()) return s;
  return e;
}

namespace {

// Appends `v` as a JSON string, byte for byte as nlohmann's dump() writes it (ensure_ascii off:
// only '"', '\\' and control characters are escaped, \u00xx in lower-case hex). The chain hash
// covers these bytes, so this must never drift from what dump() produced for older records.
void append_json_string(std::string* out, std::string_view v) {
  out->push_back('"');
  size_t run = 0;  // start of the bytes not yet copied
  for (size_t i = 0; i < v.size(); ++i) {
    // Skip 8 plain bytes at a time (no control character, quote or backslash among them).
    while (i + 8 <= v.size()) {
      const std::uint64_t x = load8(v.data() + i);
      if (((x - kOnes * 0x20) & ~x & kHighs) | has_byte(x, '"') | has_byte(x, '\\')) break;
      i += 8;
    }
    if (i >= v.size()) break;
    const auto c = static_cast<unsigned char>(v[i]);
    if (c >= 0x20 && c != '"' && c != '\\') continue;
    out->append(v.data() + run, i - run);
    run = i + 1;
    switch (c) {
      case '"':
        *out += "\\\"";
        break;
      case '\\':
        *out += "\\\\";
        break;
      case '\b':
        *out += "\\b";
        break;
      case '\f':
        *out += "\\f";
        break;
      case '\n':
        *out += "\\n";
        break;
      case '\r':
        *out += "\\r";
        break;
      case '\t':
        *out += "\\t";
        break;
      default: {
        static const char* kHexDigits = "0123456789abcdef";
        *out += "\\u00";
        out->push_back(kHexDigits[c >> 4]);
        out->push_back(kHexDigits[c & 15]);
      }
    }
  }
  out->append(v.data() + run, v.size() - run);
  out->push_back('"');
}

bool append_json(std::string* out, const nlohmann::json& j) {
  using T = nlohmann::json::value_t;
  char buf[64];
  switch (j.type()) {
    case T::object: {
      out->push_back('{');
      bool first = true;
      for (auto it = j.begin(); it != j.end(); ++it) {
        if (!first) out->push_back(',');
        first = false;
        if (!valid_utf8(it.key())) return false;
        append_json_string(out, it.key());
        out->push_back(':');
        if (!append_json(out, it.value())) return false;
      }
      out->push_back('}');
      return true;
    }
    case T::array: {
      out->push_back('[');
      for (size_t i = 0; i < j.size(); ++i) {
        if (i) out->push_back(',');
        if (!append_json(out, j[i])) return false;
      }
      out->push_back(']');
      return true;
    }
    case T::string: {
      const auto& str = j.get_ref<const std::string&>();
      if (!valid_utf8(str)) return false;
      append_json_string(out, str);
      return true;
    }
    case T::boolean:
      *out += j.get<bool>() ? "true" : "false";
      return true;
    case T::number_integer: {
      auto r = std::to_chars(buf, buf + sizeof buf, j.get<std::int64_t>());
      out->append(buf, r.ptr);
      return true;
    }
    case T::number_unsigned: {
      auto r = std::to_chars(buf, buf + sizeof buf, j.get<std::uint64_t>());
      out->append(buf, r.ptr);
      return true;
    }
    case T::number_float: {
      const double d = j.get<double>();
      if (!std::isfinite(d)) {
        *out += "null";  // as nlohmann writes NaN and infinities
        return true;
      }
      // nlohmann's own shortest round-trip formatting (Grisu2 with its exponent rules), so the
      // text is what dump() writes; std::to_chars picks fixed notation in other places.
      char* end = nlohmann::detail::to_chars(buf, buf + sizeof buf, d);
      std::string_view text(buf, static_cast<size_t>(end - buf));
      out->append(text);
      // Keep a float a float when read back: "2" would parse as an integer.
      if (text.find_first_of(".e") == std::string_view::npos) *out += ".0";
      return true;
    }
    case T::null:
    case T::discarded:
      *out += "null";
      return true;
    case T::binary:
      return false;
  }
  return false;
}

}  // namespace

std::optional<std::string> dump_json(const nlohmann::json& j) {
  std::string out;
  out.reserve(128);
  if (!append_json(&out, j)) return std::nullopt;
  return out;
}

std::string canonical_envelope(const Event& e, std::string_view payload_text) {
  // Keys in sorted order; payload spliced in as stored so the hash covers the stored bytes.
  // Written by hand rather than through a nlohmann::json object: building that object (a
  // std::map of eleven nodes) and dumping it was the largest cost of an append.
  std::string out;
  out.reserve(256 + payload_text.size());
  out += "{\"caused_by\":[";
  for (size_t i = 0; i < e.caused_by.size(); ++i) {
    if (i) out += ',';
    out += std::to_string(e.caused_by[i]);
  }
  out += "],\"id\":";
  append_json_string(&out, e.id);
  out += ",\"mode\":";
  append_json_string(&out, to_string(e.mode));
  out += ",\"occurred_at\":";
  out += std::to_string(e.occurred_at);
  out += ",\"recorded_at\":";
  out += std::to_string(e.recorded_at);
  out += ",\"schema_version\":";
  out += std::to_string(e.schema_version);
  out += ",\"seq\":";
  out += std::to_string(e.seq);
  out += ",\"session\":";
  append_json_string(&out, e.session);
  out += ",\"source\":";
  append_json_string(&out, e.source);
  out += ",\"type\":";
  append_json_string(&out, e.type);
  out += ",\"user_id\":";
  if (e.user_id) {
    append_json_string(&out, *e.user_id);
  } else {
    out += "null";
  }
  out += ",\"payload\":";
  out += payload_text;
  out += '}';
  return out;
}

std::string new_uuid_v7() {
  // Monotonic within this process: the random tail is a counter seeded randomly each ms, so ids
  // from one process sort in creation order and the unique index appends at its right edge.
  static std::mutex mu;
  static std::mt19937_64 rng{std::random_device{}()};
  static uint64_t last_ms = 0, counter = 0;
  uint64_t ms, ctr, rnd;
  {
    std::lock_guard<std::mutex> lock(mu);
    ms = static_cast<uint64_t>(now_micros() / 1000);
    if (ms <= last_ms) {
      ms = last_ms;
      ++counter;
    } else {
      last_ms = ms;
      counter = rng() & 0x3ffffffffffULL;  // 42 bits, leaves room to count up
    }
    ctr = counter;
    rnd = rng();
  }
  std::array<unsigned char, 16> b{};
  for (int i = 0; i < 6; ++i) b[i] = static_cast<unsigned char>(ms >> (40 - 8 * i));
  // 12 bits of counter in rand_a, 30 more at the top of rand_b, then 32 random bits.
  b[6] = static_cast<unsigned char>(0x70 | ((ctr >> 38) & 0x0f));
  b[7] = static_cast<unsigned char>(ctr >> 30);
  b[8] = static_cast<unsigned char>(0x80 | ((ctr >> 24) & 0x3f));
  b[9] = static_cast<unsigned char>(ctr >> 16);
  b[10] = static_cast<unsigned char>(ctr >> 8);
  b[11] = static_cast<unsigned char>(ctr);
  for (int i = 0; i < 4; ++i) b[12 + i] = static_cast<unsigned char>(rnd >> (8 * i));
  return format_uuid(b);
}

std::string name_uuid(std::string_view name) {
  auto b = mix128(name);
  b[6] = static_cast<unsigned char>((b[6] & 0x0f) | 0x80);  // version 8
  b[8] = static_cast<unsigned char>((b[8] & 0x3f) | 0x80);  // RFC 4122 variant
  return format_uuid(b);
}

Result<std::string> uuid_to_bytes(std::string_view t) {
  if (t.size() != 36 || t[8] != '-' || t[13] != '-' || t[18] != '-' || t[23] != '-')
    return Status::InvalidArgument("field 'id' must be a UUID (8-4-4-4-12 hex digits)", "/id");
  std::string out;
  out.reserve(16);
  int nib = -1;
  for (size_t i = 0; i < t.size(); ++i) {
    if (i == 8 || i == 13 || i == 18 || i == 23) continue;
    char c = t[i];
    int v;
    if (c >= '0' && c <= '9')
      v = c - '0';
    else if (c >= 'a' && c <= 'f')
      v = c - 'a' + 10;
    else if (c >= 'A' && c <= 'F')
      v = c - 'A' + 10;
    else
      return Status::InvalidArgument("field 'id' must be a UUID (8-4-4-4-12 hex digits)", "/id");
    if (nib < 0)
      nib = v;
    else {
      out.push_back(static_cast<char>(nib << 4 | v));
      nib = -1;
    }
  }
  return out;
}

std::string uuid_from_bytes(std::string_view bytes16) {
  std::array<unsigned char, 16> b{};
  for (size_t i = 0; i < 16 && i < bytes16.size(); ++i)
    b[i] = static_cast<unsigned char>(bytes16[i]);
  return format_uuid(b);
}

Micros now_micros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string json_pointer_token(std::string_view key) {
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

}  // namespace hri
