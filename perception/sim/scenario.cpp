#include "perception/sim/scenario.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>

#include "storage/events/embedded_file.h"
#include "storage/events/event.h"

namespace hri {
extern const EmbeddedFile kEmbeddedScenarios[];
}  // namespace hri

namespace hri::sim {
namespace {

using nlohmann::json;

constexpr double kPi = 3.14159265358979323846;

// Thrown inside the parser only; parse_scenario turns it into a Status at its edge.
struct ScenarioError {
  std::string pointer;
  std::string message;
};

[[noreturn]] void fail(const std::string& pointer, const std::string& message) {
  throw ScenarioError{pointer, message};
}

std::string type_name(const json& j) {
  if (j.is_null()) return "null";
  if (j.is_boolean()) return "a boolean";
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_array()) return "an array";
  return "an object";
}

}  // namespace

// The words of `text`, lower case, without the punctuation around them.
std::vector<std::string> lower_words(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string w;
  while (in >> w) {
    std::string k;
    for (char c : w)
      if (std::isalnum(static_cast<unsigned char>(c)) || c == '\'')
        k += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (!k.empty()) out.push_back(k);
  }
  return out;
}

namespace {

// Reads one JSON object, remembering which keys were used so that unknown (misspelt) fields are
// reported instead of ignored.
class ObjectReader {
 public:
  ObjectReader(const json& j, std::string pointer) : j_(j), pointer_(std::move(pointer)) {
    if (!j.is_object())
      fail(pointer_.empty() ? "/" : pointer_, "expected an object, got " + type_name(j));
  }
  const std::string& pointer() const { return pointer_; }
  std::string at(const std::string& key) const { return pointer_ + "/" + json_pointer_token(key); }
  bool has(const std::string& key) const { return j_.contains(key); }
  const json* get(const std::string& key) {
    auto it = j_.find(key);
    if (it == j_.end()) return nullptr;
    used_.insert(key);
    return &*it;
  }
  const json& need(const std::string& key) {
    const json* v = get(key);
    if (!v) fail(pointer_.empty() ? "/" : pointer_, "missing field '" + key + "'");
    return *v;
  }
  double number(const std::string& key, double def, double lo = -1e9, double hi = 1e9) {
    const json* v = get(key);
    if (!v) return def;
    return as_number(*v, at(key), lo, hi);
  }
  double need_number(const std::string& key, double lo = -1e9, double hi = 1e9) {
    return as_number(need(key), at(key), lo, hi);
  }
  std::string string(const std::string& key, const std::string& def) {
    const json* v = get(key);
    if (!v) return def;
    if (!v->is_string()) fail(at(key), "expected a string, got " + type_name(*v));
    return v->get<std::string>();
  }
  std::string need_string(const std::string& key) {
    const json& v = need(key);
    if (!v.is_string()) fail(at(key), "expected a string, got " + type_name(v));
    return v.get<std::string>();
  }
  bool boolean(const std::string& key, bool def) {
    const json* v = get(key);
    if (!v) return def;
    if (!v->is_boolean()) fail(at(key), "expected true or false, got " + type_name(*v));
    return v->get<bool>();
  }
  // Every key must have been read.
  void done() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!used_.count(it.key())) fail(at(it.key()), "unknown field '" + it.key() + "'");
  }

  static double as_number(const json& v, const std::string& pointer, double lo, double hi) {
    if (!v.is_number()) fail(pointer, "expected a number, got " + type_name(v));
    const double d = v.get<double>();
    if (!std::isfinite(d) || d < lo || d > hi) {
      std::ostringstream os;
      os << "value " << v.dump() << " out of range [" << lo << ", " << hi << "]";
      fail(pointer, os.str());
    }
    return d;
  }

 private:
  const json& j_;
  std::string pointer_;
  std::set<std::string> used_;
};

template <typename E>
E enum_value(const json& v, const std::string& pointer,
             const std::vector<std::pair<const char*, E>>& names) {
  if (!v.is_string()) fail(pointer, "expected a string, got " + type_name(v));
  const std::string s = v.get<std::string>();
  std::string all;
  for (const auto& [name, value] : names) {
    if (s == name) return value;
    all += (all.empty() ? "" : ", ") + std::string(name);
  }
  fail(pointer, "unknown value '" + s + "' (expected one of: " + all + ")");
}

Vec3 vec(const json& v, const std::string& pointer, std::size_t n, double lo = -1e6,
         double hi = 1e6) {
  if (!v.is_array() || v.size() != n)
    fail(pointer, "expected an array of " + std::to_string(n) + " numbers, got " + type_name(v));
  double c[3] = {0, 0, 0};
  for (std::size_t i = 0; i < n; ++i)
    c[i] = ObjectReader::as_number(v[i], pointer + "/" + std::to_string(i), lo, hi);
  return {c[0], c[1], c[2]};
}

// CIE L*a*b* (D65) to 8-bit sRGB, returned as BGR.
Bgr lab_to_bgr(double L, double a, double b) {
  const double fy = (L + 16) / 116, fx = fy + a / 500, fz = fy - b / 200;
  auto finv = [](double t) {
    return t > 6.0 / 29 ? t * t * t : 3 * (6.0 / 29) * (6.0 / 29) * (t - 4.0 / 29);
  };
  const double X = 0.95047 * finv(fx), Y = finv(fy), Z = 1.08883 * finv(fz);
  const double rl = 3.2406 * X - 1.5372 * Y - 0.4986 * Z;
  const double gl = -0.9689 * X + 1.8758 * Y + 0.0415 * Z;
  const double bl = 0.0557 * X - 0.2040 * Y + 1.0570 * Z;
  auto gamma = [](double c) {
    c = std::clamp(c, 0.0, 1.0);
    return 255.0 * (c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1 / 2.4) - 0.055);
  };
  return {gamma(bl), gamma(gl), gamma(rl)};
}

const std::map<std::string, Bgr>& colour_names() {
  static const std::map<std::string, Bgr> names = {
      {"red", {40, 40, 190}},      {"green", {60, 150, 60}},   {"blue", {170, 80, 40}},
      {"navy", {90, 40, 30}},      {"white", {235, 235, 235}}, {"black", {18, 18, 18}},
      {"grey", {128, 128, 128}},   {"gray", {128, 128, 128}},  {"yellow", {40, 200, 220}},
      {"orange", {30, 120, 230}},  {"purple", {130, 50, 110}}, {"pink", {180, 150, 230}},
      {"brown", {40, 70, 110}},    {"beige", {160, 195, 215}}, {"cyan", {200, 190, 60}},
      {"dark_grey", {60, 60, 60}}, {"wood", {70, 110, 150}},   {"light_wood", {120, 165, 200}},
  };
  return names;
}

// Named skin tones, light to dark: CIE a* 11..18, b* 18..24, L* 39..74 (inside the usual skin
// chroma range; tests/perception/sim checks it).
const std::map<std::string, Bgr>& skin_tones() {
  static const std::map<std::string, Bgr> tones = {
      {"light", {150, 170, 225}},  {"light_medium", {128, 155, 208}},
      {"medium", {110, 140, 190}}, {"medium_dark", {82, 110, 155}},
      {"dark", {60, 85, 120}},
  };
  return tones;
}

Bgr colour(const json& v, const std::string& pointer, std::string* name_out,
           const std::map<std::string, Bgr>& names) {
  if (v.is_string()) {
    auto it = names.find(v.get<std::string>());
    if (it == names.end()) {
      std::string all;
      for (const auto& [n, c] : names) all += (all.empty() ? "" : ", ") + n;
      fail(pointer, "unknown colour '" + v.get<std::string>() + "' (named: " + all +
                        "; or [b, g, r] or {\"lab\": [L, a, b]})");
    }
    if (name_out) *name_out = it->first;
    return it->second;
  }
  if (name_out) name_out->clear();
  if (v.is_array()) {
    const Vec3 c = vec(v, pointer, 3, 0, 255);
    return {c.x, c.y, c.z};
  }
  if (v.is_object()) {
    ObjectReader r(v, pointer);
    const Vec3 lab = vec(r.need("lab"), r.at("lab"), 3, -128, 128);
    r.done();
    if (lab.x < 0 || lab.x > 100) fail(r.at("lab") + "/0", "L must be in [0, 100]");
    return lab_to_bgr(lab.x, lab.y, lab.z);
  }
  fail(pointer, "expected a colour name, [b, g, r] or {\"lab\": [L, a, b]}, got " + type_name(v));
}

Material material(const json& v, const std::string& pointer) {
  return enum_value<Material>(v, pointer,
                              {{"matte", Material::kMatte},
                               {"dark", Material::kDark},
                               {"glossy", Material::kGlossy},
                               {"glass", Material::kGlass}});
}

void parse_sensor(const json& j, const std::string& p, SensorConfig& s) {
  ObjectReader r(j, p);
  s.baseline_m = r.number("baseline_m", s.baseline_m, 0.01, 1);
  s.disparity_focal_px = r.number("disparity_focal_px", s.disparity_focal_px, 100, 5000);
  s.disparity_offset = r.number("disparity_offset", s.disparity_offset, 100, 5000);
  s.disparity_noise_px = r.number("disparity_noise_px", s.disparity_noise_px, 0, 5);
  s.min_depth_m = r.number("min_depth_m", s.min_depth_m, 0.05, 20);
  s.max_depth_m = r.number("max_depth_m", s.max_depth_m, 0.1, 20);
  s.edge_jump_m = r.number("edge_jump_m", s.edge_jump_m, 0.001, 10);
  s.edge_band_px = static_cast<int>(r.number("edge_band_px", s.edge_band_px, 0, 20));
  s.dark_luminance = r.number("dark_luminance", s.dark_luminance, 0, 255);
  s.dark_dropout = r.number("dark_dropout", s.dark_dropout, 0, 1);
  s.glossy_dropout = r.number("glossy_dropout", s.glossy_dropout, 0, 1);
  s.glass_dropout = r.number("glass_dropout", s.glass_dropout, 0, 1);
  s.colour_noise_sigma = r.number("colour_noise_sigma", s.colour_noise_sigma, 0, 50);
  s.vignetting = r.number("vignetting", s.vignetting, 0, 0.9);
  s.light_gradient = r.number("light_gradient", s.light_gradient, 0, 0.9);
  s.light_gradient_deg = r.number("light_gradient_deg", s.light_gradient_deg, -360, 360);
  r.done();
  if (s.min_depth_m >= s.max_depth_m) fail(p + "/min_depth_m", "must be below max_depth_m");
}

void parse_imperfection(const json& j, const std::string& p, Imperfection& m) {
  ObjectReader r(j, p);
  m.aim_sigma_deg = r.number("aim_sigma_deg", m.aim_sigma_deg, 0, 45);
  m.forearm_deviation_min_deg =
      r.number("forearm_deviation_min_deg", m.forearm_deviation_min_deg, 0, 60);
  m.forearm_deviation_max_deg =
      r.number("forearm_deviation_max_deg", m.forearm_deviation_max_deg, 0, 60);
  m.hand_behind_fingertip_m =
      r.number("hand_behind_fingertip_m", m.hand_behind_fingertip_m, 0.03, 0.2);
  m.gesture_size_var = r.number("gesture_size_var", m.gesture_size_var, 0, 0.9);
  m.gesture_speed_var = r.number("gesture_speed_var", m.gesture_speed_var, 0, 0.9);
  m.sway_m = r.number("sway_m", m.sway_m, 0, 0.3);
  m.sway_hz = r.number("sway_hz", m.sway_hz, 0, 5);
  m.reaction_delay_s = r.number("reaction_delay_s", m.reaction_delay_s, 0, 10);
  r.done();
  if (m.forearm_deviation_min_deg > m.forearm_deviation_max_deg)
    fail(p + "/forearm_deviation_min_deg", "must not exceed forearm_deviation_max_deg");
}

void parse_camera(const json& j, const std::string& p, CameraModel& c) {
  ObjectReader r(j, p);
  c.x = r.number("x", c.x);
  c.y = r.number("y", c.y);
  c.height_m = r.number("height_m", c.height_m, 0.05, 5);
  c.yaw = r.number("yaw_deg", c.yaw * 180 / kPi, -360, 360) * kPi / 180;
  c.tilt = r.number("tilt_deg", c.tilt * 180 / kPi, -60, 60) * kPi / 180;
  if (const json* in = r.get("intrinsics")) {
    ObjectReader ir(*in, r.at("intrinsics"));
    c.fx = ir.number("fx", c.fx, 100, 5000);
    c.fy = ir.number("fy", c.fy, 100, 5000);
    c.cx = ir.number("cx", c.cx, 0, c.width);
    c.cy = ir.number("cy", c.cy, 0, c.height);
    ir.done();
  }
  r.done();
}

void parse_room(const json& j, const std::string& p, Scenario& s) {
  ObjectReader r(j, p);
  if (const json* v = r.get("min")) {
    const Vec3 m = vec(*v, r.at("min"), 2);
    s.room_min_x = m.x;
    s.room_min_y = m.y;
  }
  if (const json* v = r.get("max")) {
    const Vec3 m = vec(*v, r.at("max"), 2);
    s.room_max_x = m.x;
    s.room_max_y = m.y;
  }
  s.room_height_m = r.number("height_m", s.room_height_m, 1.5, 10);
  if (const json* v = r.get("wall_colour"))
    s.wall = colour(*v, r.at("wall_colour"), nullptr, colour_names());
  if (const json* v = r.get("floor_colour"))
    s.floor = colour(*v, r.at("floor_colour"), nullptr, colour_names());
  if (const json* v = r.get("ceiling_colour"))
    s.ceiling = colour(*v, r.at("ceiling_colour"), nullptr, colour_names());
  if (s.room_min_x >= s.room_max_x || s.room_min_y >= s.room_max_y)
    fail(r.at("max"), "room max must exceed min in x and y");
  std::set<std::string> ids;
  if (const json* v = r.get("furniture")) {
    if (!v->is_array()) fail(r.at("furniture"), "expected an array, got " + type_name(*v));
    for (std::size_t i = 0; i < v->size(); ++i) {
      ObjectReader fr((*v)[i], r.at("furniture") + "/" + std::to_string(i));
      Furniture f;
      f.id = fr.need_string("id");
      if (!ids.insert(f.id).second) fail(fr.at("id"), "duplicate furniture id '" + f.id + "'");
      f.kind = enum_value<std::string>(fr.need("kind"), fr.at("kind"),
                                       {{"table", "table"},
                                        {"chair", "chair"},
                                        {"shelf", "shelf"},
                                        {"box", "box"},
                                        {"sofa", "sofa"},
                                        {"counter", "counter"}});
      const Vec3 pos = vec(fr.need("position"), fr.at("position"), 2);
      f.position = {pos.x, pos.y, 0};
      f.size = vec(fr.need("size"), fr.at("size"), 3, 0.01, 20);
      f.yaw_deg = fr.number("yaw_deg", 0, -360, 360);
      f.colour = fr.has("colour")
                     ? colour(*fr.get("colour"), fr.at("colour"), nullptr, colour_names())
                     : Bgr{70, 110, 150};
      if (const json* m = fr.get("material")) f.material = material(*m, fr.at("material"));
      fr.done();
      s.furniture.push_back(f);
    }
  }
  r.done();
}

void parse_objects(const json& v, const std::string& p, Scenario& s) {
  if (!v.is_array()) fail(p, "expected an array, got " + type_name(v));
  for (std::size_t i = 0; i < v.size(); ++i) {
    ObjectReader r(v[i], p + "/" + std::to_string(i));
    SceneObject o;
    o.id = r.need_string("id");
    if (s.find_object(o.id) >= 0) fail(r.at("id"), "duplicate object id '" + o.id + "'");
    o.type = r.need_string("type");
    o.colour = r.has("colour")
                   ? colour(*r.get("colour"), r.at("colour"), &o.colour_name, colour_names())
                   : Bgr{200, 200, 200};
    o.position = vec(r.need("position"), r.at("position"), 3);
    const Vec3 def_size = o.type == "cup"      ? Vec3{0.08, 0.08, 0.10}
                          : o.type == "bottle" ? Vec3{0.07, 0.07, 0.25}
                          : o.type == "book"   ? Vec3{0.15, 0.22, 0.03}
                          : o.type == "ball"   ? Vec3{0.1, 0.1, 0.1}
                                               : Vec3{0.12, 0.12, 0.12};
    o.size = r.has("size") ? vec(*r.get("size"), r.at("size"), 3, 0.005, 5) : def_size;
    o.movable = r.boolean("movable", true);
    o.place = r.string("place", "");
    if (const json* m = r.get("material")) o.material = material(*m, r.at("material"));
    if (const json* d = r.get("depth_dropout"))
      o.depth_dropout = ObjectReader::as_number(*d, r.at("depth_dropout"), 0, 1);
    r.done();
    s.objects.push_back(o);
  }
}

void parse_places(const json& v, const std::string& p, Scenario& s) {
  if (!v.is_object()) fail(p, "expected an object of name → {x, y, yaw_deg}, got " + type_name(v));
  for (auto it = v.begin(); it != v.end(); ++it) {
    ObjectReader r(it.value(), p + "/" + json_pointer_token(it.key()));
    Place pl;
    pl.name = it.key();
    pl.x = r.need_number("x");
    pl.y = r.need_number("y");
    pl.yaw_deg = r.number("yaw_deg", 0, -360, 360);
    r.done();
    s.places.push_back(pl);
  }
}

void parse_people(const json& v, const std::string& p, Scenario& s, const Imperfection& base) {
  if (!v.is_array()) fail(p, "expected an array, got " + type_name(v));
  for (std::size_t i = 0; i < v.size(); ++i) {
    ObjectReader r(v[i], p + "/" + std::to_string(i));
    PersonSpec ps;
    ps.imperfection = base;
    ps.id = r.need_string("id");
    if (s.find_person(ps.id) >= 0) fail(r.at("id"), "duplicate person id '" + ps.id + "'");
    ps.height_m = r.number("height_m", ps.height_m, 1.2, 2.1);
    if (const json* b = r.get("build"))
      ps.build = enum_value<Build>(
          *b, r.at("build"),
          {{"slim", Build::kSlim}, {"average", Build::kAverage}, {"broad", Build::kBroad}});
    if (const json* c = r.get("shirt"))
      ps.shirt = colour(*c, r.at("shirt"), nullptr, colour_names());
    if (const json* c = r.get("trousers"))
      ps.trousers = colour(*c, r.at("trousers"), nullptr, colour_names());
    if (const json* c = r.get("hair")) ps.hair = colour(*c, r.at("hair"), nullptr, colour_names());
    if (const json* c = r.get("shoes"))
      ps.shoes = colour(*c, r.at("shoes"), nullptr, colour_names());
    if (const json* c = r.get("skin"))
      ps.skin = colour(*c, r.at("skin"), &ps.skin_name, skin_tones());
    if (const json* sl = r.get("sleeves"))
      ps.long_sleeves = enum_value<bool>(*sl, r.at("sleeves"), {{"short", false}, {"long", true}});
    if (const json* m = r.get("shirt_material"))
      ps.shirt_material = material(*m, r.at("shirt_material"));
    if (const json* m = r.get("trousers_material"))
      ps.trousers_material = material(*m, r.at("trousers_material"));
    if (const json* st = r.get("start")) {
      ObjectReader sr(*st, r.at("start"));
      ps.x = sr.need_number("x");
      ps.y = sr.need_number("y");
      ps.facing_deg = sr.number("facing_deg", ps.facing_deg, -360, 360);
      sr.done();
    }
    if (const json* im = r.get("imperfection"))
      parse_imperfection(*im, r.at("imperfection"), ps.imperfection);
    ps.voice = r.string("voice", ps.voice);
    r.done();
    s.people.push_back(ps);
  }
}

// Parses a target: an object id, a place name, a person id, "camera", a floor spot {"x","y"} or
// a point [x, y, z].
Target target(const json& v, const std::string& p, const Scenario& s, bool allow_people) {
  Target t;
  if (v.is_string()) {
    const std::string id = v.get<std::string>();
    if (id == "camera" || id == "robot") {
      t.kind = Target::Kind::kCamera;
      t.id = id;
      t.point = s.camera.centre();
      return t;
    }
    if (int o = s.find_object(id); o >= 0) {
      const SceneObject& ob = s.objects[o];
      t.kind = Target::Kind::kObject;
      t.id = id;
      t.point = ob.position + Vec3{0, 0, ob.size.z / 2};
      return t;
    }
    if (int pl = s.find_place(id); pl >= 0) {
      t.kind = Target::Kind::kPlace;
      t.id = id;
      t.point = {s.places[pl].x, s.places[pl].y, 0};
      return t;
    }
    if (allow_people && s.find_person(id) >= 0) {
      t.kind = Target::Kind::kPerson;
      t.id = id;
      return t;
    }
    fail(p, "unknown object '" + id + "' (not an object id, place name" +
                (allow_people ? std::string(", person id") : std::string()) + " or \"camera\")");
  }
  if (v.is_object()) {
    ObjectReader r(v, p);
    t.kind = Target::Kind::kFloor;
    t.point = {r.need_number("x"), r.need_number("y"), 0};
    r.done();
    return t;
  }
  if (v.is_array()) {
    t.kind = Target::Kind::kPoint;
    t.point = vec(v, p, 3);
    return t;
  }
  fail(p, "expected an object id, place, \"camera\", {\"x\", \"y\"} or [x, y, z], got " +
              type_name(v));
}

Posture posture(const json& v, const std::string& p) {
  return enum_value<Posture>(v, p,
                             {{"open_palm", Posture::kOpenPalm},
                              {"stop", Posture::kStop},
                              {"one", Posture::kOne},
                              {"two", Posture::kTwo},
                              {"three", Posture::kThree},
                              {"four", Posture::kFour},
                              {"five", Posture::kFive},
                              {"thumbs_up", Posture::kThumbsUp},
                              {"turn_left", Posture::kTurnLeft},
                              {"turn_right", Posture::kTurnRight},
                              {"victory", Posture::kVictory},
                              {"open_hand", Posture::kOpenHand},
                              {"fist", Posture::kFist},
                              {"pointing", Posture::kPointing},
                              {"pointing_finger", Posture::kPointing},
                              {"v", Posture::kV},
                              {"relaxed", Posture::kRelaxed}});
}

class ScriptParser {
 public:
  ScriptParser(Scenario& s) : s_(s) {}

  void parse(const json& v, const std::string& p) {
    if (!v.is_array()) fail(p, "expected an array, got " + type_name(v));
    for (std::size_t i = 0; i < v.size(); ++i) entry(v[i], p + "/" + std::to_string(i), -1, -1);
  }

 private:
  int entry(const json& v, const std::string& p, int parent, int parent_person) {
    ObjectReader r(v, p);
    Action a;
    a.pointer = p;
    a.parent = parent;
    a.id = r.string("id", "");
    if (!a.id.empty() && ids_.count(a.id)) fail(r.at("id"), "duplicate action id '" + a.id + "'");
    // Person.
    if (const json* pv = r.get("person")) {
      if (!pv->is_string()) fail(r.at("person"), "expected a person id, got " + type_name(*pv));
      a.person = s_.find_person(pv->get<std::string>());
      if (a.person < 0) fail(r.at("person"), "unknown person '" + pv->get<std::string>() + "'");
    } else if (parent_person >= 0) {
      a.person = parent_person;
    } else {
      if (s_.people.size() != 1)
        fail(p, "missing field 'person' (needed when the scenario has " +
                    std::to_string(s_.people.size()) + " people)");
      a.person = 0;
    }
    // Start.
    int n_start = 0;
    if (const json* t = r.get("t")) {
      a.start = Action::Start::kAt;
      a.t_s = ObjectReader::as_number(*t, r.at("t"), 0, 1e6);
      ++n_start;
    }
    for (const char* rel : {"after", "with"}) {
      if (const json* ref = r.get(rel)) {
        a.start = std::string(rel) == "after" ? Action::Start::kAfter : Action::Start::kWith;
        if (!ref->is_string()) fail(r.at(rel), "expected an action id, got " + type_name(*ref));
        auto it = ids_.find(ref->get<std::string>());
        if (it == ids_.end())
          fail(r.at(rel), "unknown action id '" + ref->get<std::string>() +
                              "' (only earlier entries can be referenced)");
        a.ref = it->second;
        ++n_start;
      }
    }
    if (n_start > 1) fail(p, "give at most one of 't', 'after', 'with'");
    a.delay_s = r.number("delay_s", 0, 0, 1e5);
    if (parent >= 0 && a.start == Action::Start::kAt)
      fail(r.at("t"),
           "actions in a wait_for's \"do\" list start from the robot's question; use "
           "delay_s");

    // Kind.
    if (r.has("on")) {
      a.kind = ActionKind::kWait;
      if (parent >= 0) fail(r.at("on"), "wait_for entries cannot be nested");
      if (const json* act = r.get("action")) {
        if (!act->is_string() || act->get<std::string>() != "wait_for")
          fail(r.at("action"),
               "an entry with 'on' is a wait_for; drop 'action' or set it to "
               "\"wait_for\"");
      }
      ObjectReader on(*r.get("on"), r.at("on"));
      a.pattern = on.need_string("robot_say_matches");
      try {
        std::regex re(a.pattern, std::regex::ECMAScript | std::regex::icase);
      } catch (const std::regex_error& e) {
        fail(on.at("robot_say_matches"), std::string("bad regular expression: ") + e.what());
      }
      on.done();
      a.timeout_s = r.number("timeout_s", 10, 0.1, 1e5);
      const json& dov = r.need("do");
      r.done();
      const int index = push(a);
      if (!dov.is_array()) fail(r.at("do"), "expected an array of actions, got " + type_name(dov));
      if (dov.empty()) fail(r.at("do"), "expected at least one action");
      for (std::size_t i = 0; i < dov.size(); ++i)
        entry(dov[i], r.at("do") + "/" + std::to_string(i), index, a.person);
      return index;
    }
    const std::string kind_name = r.need_string("action");
    static const std::vector<std::pair<const char*, ActionKind>> kinds = {
        {"walk_to", ActionKind::kWalkTo},
        {"stand", ActionKind::kStand},
        {"turn_head", ActionKind::kTurnHead},
        {"look_at", ActionKind::kLookAt},
        {"point_at", ActionKind::kPointAt},
        {"wave", ActionKind::kWave},
        {"draw_triangle", ActionKind::kDrawTriangle},
        {"beckon", ActionKind::kBeckon},
        {"come_here", ActionKind::kBeckon},
        {"pick_up", ActionKind::kPickUp},
        {"put_down", ActionKind::kPutDown},
        {"hold_posture", ActionKind::kHoldPosture},
        {"cross_hands", ActionKind::kCrossHands},
        {"hand_behind_body", ActionKind::kHandBehindBody},
        {"say", ActionKind::kSay},
        {"leave", ActionKind::kLeave},
        {"play_motion", ActionKind::kPlayMotion},
        {"wait_for", ActionKind::kWait}};
    a.kind = enum_value<ActionKind>(json(kind_name), r.at("action"), kinds);
    if (a.kind == ActionKind::kWait) fail(r.at("action"), "wait_for needs 'on' and 'do'");
    a.duration_s = r.number("duration_s", 0, 0, 1e5);

    switch (a.kind) {
      case ActionKind::kWalkTo:
        a.x = r.need_number("x");
        a.y = r.need_number("y");
        a.has_xy = true;
        a.speed_mps = r.number("speed_mps", 0.8, 0.05, 3);
        face(r, a);
        break;
      case ActionKind::kStand:
        face(r, a);
        if (!r.has("face") && !a.face_deg) a.face_keep = true;
        break;
      case ActionKind::kLeave:
        if (r.has("x") || r.has("y")) {
          a.x = r.need_number("x");
          a.y = r.need_number("y");
          a.has_xy = true;
        }
        a.speed_mps = r.number("speed_mps", 0.8, 0.05, 3);
        break;
      case ActionKind::kTurnHead:
        a.yaw_deg = r.number("yaw_deg", 0, -90, 90);
        a.pitch_deg = r.number("pitch_deg", 0, -60, 60);
        break;
      case ActionKind::kLookAt:
        a.target = target(r.need("target"), r.at("target"), s_, true);
        break;
      case ActionKind::kPointAt: {
        a.target = target(r.need("target"), r.at("target"), s_, false);
        if (a.target.kind == Target::Kind::kCamera)
          fail(r.at("target"), "cannot point at the camera");
        if (const json* m = r.get("method"))
          a.method = enum_value<PointMethod>(
              *m, r.at("method"),
              {{"forearm", PointMethod::kForearm}, {"eye_hand", PointMethod::kEyeHand}});
        if (const json* m = r.get("arm"))
          a.arm = enum_value<ArmStyle>(
              *m, r.at("arm"),
              {{"outstretched", ArmStyle::kOutstretched}, {"bent", ArmStyle::kBent}});
        hand(r, a);
        a.look = r.boolean("look", true);
        break;
      }
      case ActionKind::kWave:
      case ActionKind::kDrawTriangle:
      case ActionKind::kBeckon:
      case ActionKind::kPickUp:
      case ActionKind::kPutDown:
        hand(r, a);
        a.size_scale = r.number("size_scale", 1, 0.2, 3);
        a.repeats = static_cast<int>(r.number("repeats", 0, 0, 20));
        break;
      case ActionKind::kHoldPosture:
        hand(r, a);
        a.posture = posture(r.need("posture"), r.at("posture"));
        break;
      case ActionKind::kCrossHands:  // both hands: no "hand"; duration_s = the crossing motion
        a.size_scale = r.number("size_scale", 1, 0.2, 3);
        a.repeats = static_cast<int>(r.number("repeats", 0, 0, 20));
        break;
      case ActionKind::kHandBehindBody:  // duration_s = the time the hand stays behind
        hand(r, a);
        break;
      case ActionKind::kSay:
        a.text = r.need_string("text");
        if (a.text.empty()) fail(r.at("text"), "empty text");
        if (const json* m = r.get("mumble")) {
          if (!m->is_array())
            fail(r.at("mumble"), "expected an array of words, got " + type_name(*m));
          const std::vector<std::string> words = lower_words(a.text);
          for (std::size_t i = 0; i < m->size(); ++i) {
            const std::string at = r.at("mumble") + "/" + std::to_string(i);
            if (!(*m)[i].is_string()) fail(at, "expected a word, got " + type_name((*m)[i]));
            std::string w = (*m)[i].get<std::string>();
            for (char& c : w) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
            if (std::find(words.begin(), words.end(), w) == words.end())
              fail(at, "'" + w + "' is not a word of the text");
            a.mumble.push_back(w);
          }
        }
        break;
      case ActionKind::kPlayMotion: {
        // A path under the data root, read at open (load_motions): relative, no "..".
        a.clip = r.need_string("clip");
        const std::filesystem::path cp(a.clip);
        if (a.clip.empty() || cp.is_absolute())
          fail(r.at("clip"), "expected a path relative to the data root, got '" + a.clip + "'");
        for (const auto& part : cp)
          if (part == "..") fail(r.at("clip"), "'..' is not allowed in a clip path");
        if (cp.extension() != ".bvh")
          fail(r.at("clip"), "expected a BVH file (.bvh), got '" + a.clip + "'");
        a.in_place = r.boolean("in_place", false);
        break;
      }
      case ActionKind::kWait:
        break;
    }
    if (r.has("duration_s") && (is_gesture_kind(a.kind) || a.kind == ActionKind::kSay ||
                                a.kind == ActionKind::kWalkTo || a.kind == ActionKind::kLeave))
      fail(r.at("duration_s"),
           "not used by " + kind_name + " (its length follows from its motion, speed or text)");
    r.done();
    return push(a);
  }

  static bool is_gesture_kind(ActionKind k) {
    return k == ActionKind::kWave || k == ActionKind::kDrawTriangle || k == ActionKind::kBeckon ||
           k == ActionKind::kPickUp || k == ActionKind::kPutDown;
  }

  static void face(ObjectReader& r, Action& a) {
    if (const json* f = r.get("face")) {
      if (f->is_string()) {
        const std::string s = f->get<std::string>();
        if (s == "camera") {
        } else if (s == "keep") {
          a.face_keep = true;
        } else {
          fail(r.at("face"), "expected \"camera\", \"keep\" or a heading in degrees");
        }
      } else {
        a.face_deg = ObjectReader::as_number(*f, r.at("face"), -360, 360);
      }
    }
  }
  static void hand(ObjectReader& r, Action& a) {
    if (const json* h = r.get("hand"))
      a.hand = enum_value<Side>(*h, r.at("hand"), {{"left", Side::kLeft}, {"right", Side::kRight}});
  }

  int push(const Action& a) {
    s_.script.push_back(a);
    const int index = static_cast<int>(s_.script.size()) - 1;
    if (!a.id.empty()) ids_[a.id] = index;
    return index;
  }

  Scenario& s_;
  std::map<std::string, int> ids_;
};

Scenario parse(const json& doc, const std::string& origin) {
  ObjectReader r(doc, "");
  const json& fmt = r.need("format");
  if (!fmt.is_string() || fmt.get<std::string>() != kScenarioFormat)
    fail("/format", "unsupported format " + fmt.dump() + " (this build reads \"" +
                        std::string(kScenarioFormat) + "\")");
  Scenario s;
  s.origin = origin;
  s.name = r.string("name", "");
  s.duration_s = r.number("duration_s", s.duration_s, 0.1, 24 * 3600);
  if (const json* st = r.get("start_time_us")) {
    if (!st->is_number_integer() || st->get<std::int64_t>() < 0)
      fail("/start_time_us", "expected a non-negative integer (µs since the epoch)");
    s.start_time_us = st->get<std::int64_t>();
  }
  if (const json* c = r.get("camera")) parse_camera(*c, "/camera", s.camera);
  if (const json* v = r.get("room")) parse_room(*v, "/room", s);
  if (const json* v = r.get("objects")) parse_objects(*v, "/objects", s);
  if (const json* v = r.get("places")) parse_places(*v, "/places", s);
  Imperfection base;
  if (const json* v = r.get("imperfection")) parse_imperfection(*v, "/imperfection", base);
  if (const json* v = r.get("sensor")) parse_sensor(*v, "/sensor", s.sensor);
  if (const json* v = r.get("speech")) {
    ObjectReader sr(*v, "/speech");
    s.speech_snr_db = sr.number("snr_db", s.speech_snr_db, -20, 100);
    s.speech_noise =
        enum_value<std::string>(sr.get("noise") ? *sr.get("noise") : json("pink"), "/speech/noise",
                                {{"white", "white"}, {"pink", "pink"}});
    s.speech_rate_wpm = sr.number("rate_wpm", s.speech_rate_wpm, 80, 450);
    sr.done();
  }
  if (const json* v = r.get("people")) parse_people(*v, "/people", s, base);
  if (const json* v = r.get("script")) {
    if (s.people.empty()) fail("/script", "a script needs at least one person in /people");
    ScriptParser(s).parse(*v, "/script");
  }
  r.done();
  return s;
}

}  // namespace

std::string to_string(Posture p) {
  switch (p) {
    case Posture::kRelaxed:
      return "relaxed";
    case Posture::kOpenPalm:
      return "open_palm";
    case Posture::kFist:
      return "fist";
    case Posture::kPointing:
      return "pointing";
    case Posture::kV:
      return "v";
    case Posture::kOne:
      return "one";
    case Posture::kTwo:
      return "two";
    case Posture::kThree:
      return "three";
    case Posture::kFour:
      return "four";
    case Posture::kFive:
      return "five";
    case Posture::kThumbsUp:
      return "thumbs_up";
    case Posture::kTurnLeft:
      return "turn_left";
    case Posture::kTurnRight:
      return "turn_right";
    case Posture::kStop:
      return "stop";
    case Posture::kVictory:
      return "victory";
    case Posture::kOpenHand:
      return "open_hand";
  }
  return "?";
}

std::string to_string(ActionKind k) {
  switch (k) {
    case ActionKind::kWalkTo:
      return "walk_to";
    case ActionKind::kStand:
      return "stand";
    case ActionKind::kTurnHead:
      return "turn_head";
    case ActionKind::kLookAt:
      return "look_at";
    case ActionKind::kPointAt:
      return "point_at";
    case ActionKind::kWave:
      return "wave";
    case ActionKind::kDrawTriangle:
      return "draw_triangle";
    case ActionKind::kBeckon:
      return "beckon";
    case ActionKind::kPickUp:
      return "pick_up";
    case ActionKind::kPutDown:
      return "put_down";
    case ActionKind::kHoldPosture:
      return "hold_posture";
    case ActionKind::kCrossHands:
      return "cross_hands";
    case ActionKind::kHandBehindBody:
      return "hand_behind_body";
    case ActionKind::kSay:
      return "say";
    case ActionKind::kLeave:
      return "leave";
    case ActionKind::kPlayMotion:
      return "play_motion";
    case ActionKind::kWait:
      return "wait_for";
  }
  return "?";
}

int Scenario::find_object(const std::string& id) const {
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (objects[i].id == id) return static_cast<int>(i);
  return -1;
}
int Scenario::find_person(const std::string& id) const {
  for (std::size_t i = 0; i < people.size(); ++i)
    if (people[i].id == id) return static_cast<int>(i);
  return -1;
}
int Scenario::find_place(const std::string& name) const {
  for (std::size_t i = 0; i < places.size(); ++i)
    if (places[i].name == name) return static_cast<int>(i);
  return -1;
}

Result<Scenario> parse_scenario(const std::string& json_text, const std::string& origin) {
  json doc;
  try {
    doc = json::parse(json_text);
  } catch (const json::parse_error& e) {
    return Status::InvalidArgument(origin + ": not JSON: " + e.what(), "");
  }
  try {
    return parse(doc, origin);
  } catch (const ScenarioError& e) {
    return Status::InvalidArgument(e.pointer + ": " + e.message + " (in " + origin + ")",
                                   e.pointer);
  } catch (const json::exception& e) {
    return Status::InvalidArgument(origin + ": " + e.what(), "");
  }
}

std::vector<std::string> bundled_scenario_names() {
  std::vector<std::string> names;
  for (const EmbeddedFile* f = kEmbeddedScenarios; f->name; ++f) {
    std::string n = f->name;
    if (n.size() > 5 && n.substr(n.size() - 5) == ".json") n.resize(n.size() - 5);
    names.push_back(n);
  }
  return names;
}

const char* bundled_scenario_text(const std::string& name) {
  for (const EmbeddedFile* f = kEmbeddedScenarios; f->name; ++f)
    if (name + ".json" == f->name || name == f->name) return f->text;
  return nullptr;
}

Result<Scenario> load_scenario(const std::string& name_or_path) {
  const bool looks_like_path = name_or_path.find('/') != std::string::npos ||
                               name_or_path.find(".json") != std::string::npos;
  if (!looks_like_path) {
    if (const char* text = bundled_scenario_text(name_or_path)) {
      auto s = parse_scenario(text, "bundled:" + name_or_path);
      if (s.ok() && s->name.empty()) s->name = name_or_path;
      return s;
    }
  }
  std::ifstream in(name_or_path, std::ios::binary);
  if (!in) {
    std::string names;
    for (const auto& n : bundled_scenario_names()) names += (names.empty() ? "" : ", ") + n;
    return Status::NotFound(
        "scenario '" + name_or_path +
        "': no such file and no bundled scenario of that name (bundled: " + names + ")");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  auto s = parse_scenario(ss.str(), name_or_path);
  if (s.ok() && s->name.empty()) {
    std::string stem = name_or_path.substr(name_or_path.find_last_of('/') + 1);
    if (stem.size() > 5 && stem.substr(stem.size() - 5) == ".json") stem.resize(stem.size() - 5);
    s->name = stem;
  }
  return s;
}

}  // namespace hri::sim
