// A simulated scene: room, furniture, objects, places, people and their script, parsed from a
// scenario file (format "hri-scenario/1", every field documented in perception/sim/README.md).
// Plain data; parsing is pure (no I/O except load_scenario reading the named file). Any thread.
//
// Units: metres, seconds, degrees in the file (radians nowhere in this header: angles keep their
// file unit and say so in the member name). Colours are BGR 0..255.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "storage/events/status.h"

namespace hri::sim {

struct Bgr {
  double b = 0, g = 0, r = 0;  // 0..255
};

// How a surface returns the Kinect's infrared pattern.
enum class Material { kMatte, kDark, kGlossy, kGlass };

struct SensorConfig {
  // Disparity model, thesis 10.1-10.3: z = b f / ((d_offset - kd) / 8).
  double baseline_m = 0.075;          // b, metres
  double disparity_focal_px = 580.0;  // f of the IR camera, pixels
  double disparity_offset = 1090.0;   // d_offset, raw disparity units (1/8 pixel)
  double disparity_noise_px = 0.07;   // σ of the disparity noise, pixels (before quantising)
  double min_depth_m = 0.5;           // nearer: no reading (0)
  double max_depth_m = 4.5;           // farther: no reading (0)
  double edge_jump_m = 0.10;          // a depth step larger than this is an occlusion edge...
  int edge_band_px = 2;               // ...and this many pixels on its far side read 0
  double dark_luminance = 30.0;       // surfaces darker than this (0..255 luma) are "dark"
  double dark_dropout = 0.5;          // probability a dark pixel reads 0
  double glossy_dropout = 0.3;        // same for glossy surfaces
  double glass_dropout = 0.95;        // same for glass
  double colour_noise_sigma = 3.0;    // Gaussian colour noise per channel, 0..255 levels
  double vignetting = 0.25;           // brightness lost at the image corners (fraction)
  double light_gradient = 0.15;       // brightness difference across the image (fraction)
  double light_gradient_deg = 0.0;    // direction of increasing brightness in the image, 0 = +u
};

struct Imperfection {
  double aim_sigma_deg = 3.0;               // σ of the aiming line's angular error
  double forearm_deviation_min_deg = 5.0;   // eye_hand pointing: forearm vs eye-target line,
  double forearm_deviation_max_deg = 20.0;  //   outstretched draws the lower half, bent the upper
  double hand_behind_fingertip_m = 0.08;    // hand centre behind the pointing fingertip
  double gesture_size_var = 0.30;           // gesture size scaled by 1 ± this (uniform)
  double gesture_speed_var = 0.40;          // gesture speed scaled by 1 ± this (uniform)
  double sway_m = 0.02;                     // body sway amplitude while standing, metres
  double sway_hz = 0.3;                     // body sway frequency
  double reaction_delay_s = 0.8;            // from a robot question to the scripted answer
};

struct Furniture {
  std::string id;
  std::string kind;    // table, chair, shelf, box, sofa, counter
  Vec3 position;       // centre of the footprint on the floor, room metres (z = floor, 0)
  Vec3 size;           // x, y extent and height, metres
  double yaw_deg = 0;  // rotation about +z
  Bgr colour;
  Material material = Material::kMatte;
};

struct SceneObject {
  std::string id;
  std::string type;         // cup, book, bottle, box, ball, ... (free text)
  std::string colour_name;  // the name given in the file, or "" for a BGR value
  Bgr colour;
  Vec3 position;  // centre of the object's base, room metres (z = the surface it is on)
  Vec3 size;      // x, y extent and height, metres (cylinders: x = diameter)
  bool movable = true;
  std::string place;  // place name it belongs to, or ""
  Material material = Material::kMatte;
  std::optional<double> depth_dropout;  // overrides the material's dropout
};

struct Place {
  std::string name;
  double x = 0, y = 0;  // room metres
  double yaw_deg = 0;   // heading the robot should take there
};

enum class Build { kSlim, kAverage, kBroad };
enum class Side { kLeft, kRight };
// Hand postures. The first five are the gesture postures; the rest are the generic static
// postures of thesis 4.4 (perception/hands/postures.h), named as there.
enum class Posture {
  kRelaxed,
  kOpenPalm,
  kFist,
  kPointing,
  kV,
  kOne,
  kTwo,
  kThree,
  kFour,
  kFive,
  kThumbsUp,
  kTurnLeft,
  kTurnRight,
  kStop,
  kVictory,
  kOpenHand
};
std::string to_string(Posture p);

struct PersonSpec {
  std::string id;
  double height_m = 1.75;
  Build build = Build::kAverage;
  Bgr shirt{60, 60, 160}, trousers{70, 50, 40}, skin{110, 140, 190}, hair{30, 35, 45},
      shoes{25, 25, 25};
  std::string skin_name = "medium";  // the named tone, or "" for a BGR/Lab value
  bool long_sleeves = false;
  Material shirt_material = Material::kMatte, trousers_material = Material::kMatte;
  double x = 2.0, y = 0.0;  // start position on the floor, room metres
  double facing_deg = 180;  // start heading (0 = +x); default: facing the default camera
  Imperfection imperfection;
  std::string voice = "en";  // espeak-ng voice name
};

enum class ActionKind {
  kWalkTo,
  kStand,
  kTurnHead,
  kLookAt,
  kPointAt,
  kWave,
  kDrawTriangle,
  kBeckon,
  kPickUp,
  kPutDown,
  kHoldPosture,
  kCrossHands,      // both hands in front of the chest move across each other and back
  kHandBehindBody,  // one hand goes behind the torso (out of view) and comes back
  kSay,
  kLeave,
  kPlayMotion,  // the whole body follows a recorded BVH clip (perception/sim/motion.h), looped
  kWait,        // a wait_for entry: {"on": {"robot_say_matches": RE}, "do": [...], "timeout_s": T}
};
std::string to_string(ActionKind k);

// What an action aims at or looks at.
struct Target {
  enum class Kind { kNone, kObject, kPlace, kFloor, kPoint, kCamera, kPerson };
  Kind kind = Kind::kNone;
  std::string id;  // object id, place name or person id
  Vec3 point;      // room metres: the resolved point (object centre, floor spot, place)
};

enum class PointMethod { kForearm, kEyeHand };
enum class ArmStyle { kOutstretched, kBent };

// One script entry. Entries are kept in one flat list (Scenario::script) in file order; the
// actions of a wait_for's "do" list follow it, with `parent` set.
struct Action {
  ActionKind kind = ActionKind::kStand;
  std::string id;       // given in the file, or "" (then the JSON pointer identifies it)
  std::string pointer;  // JSON pointer of the entry in the file, e.g. "/script/3"
  int person = 0;       // index into Scenario::people
  int parent = -1;      // index of the wait entry whose "do" list holds this, else -1

  // When it starts.
  enum class Start { kSequential, kAt, kAfter, kWith };
  Start start = Start::kSequential;
  double t_s = 0;         // kAt: seconds from the scenario start
  int ref = -1;           // kAfter/kWith: index of the referenced entry
  double delay_s = 0;     // added to the start
  double duration_s = 0;  // 0: the kind's default (README)

  // Parameters (which ones apply depends on kind).
  double x = 0, y = 0;  // walk_to destination, leave exit (has_xy)
  bool has_xy = false;
  double speed_mps = 0.8;             // walk_to, leave
  std::optional<double> face_deg;     // walk_to/stand: heading at the end; unset: face the camera
  bool face_keep = false;             // walk_to/stand: "face": "keep"
  double yaw_deg = 0, pitch_deg = 0;  // turn_head, relative to the body
  Target target;                      // look_at, point_at
  bool look = true;                   // point_at: look at the target while pointing
  PointMethod method = PointMethod::kForearm;
  ArmStyle arm = ArmStyle::kOutstretched;
  Side hand = Side::kRight;
  Posture posture = Posture::kOpenPalm;  // hold_posture
  double size_scale = 1.0;               // gestures: nominal size multiplier (before imperfection)
  int repeats = 0;                       // gestures, cross_hands: cycles (0 = the kind's default)
  std::string text;                      // say
  // say: words of `text` spoken indistinctly (their audio 30 dB down before the noise is mixed),
  // as a person mumbles the verb and a recogniser misses it; lower case, each a word of `text`
  std::vector<std::string> mumble;
  // play_motion: the clip's path relative to the data root (SourceOptions::data_root); in_place
  // drops the clip's path over the floor (a walk walks on the spot); `motion` indexes
  // Scenario::motions once load_motions has read the clip (-1 before).
  std::string clip;
  bool in_place = false;
  int motion = -1;
  // kWait
  std::string pattern;  // ECMAScript regular expression, searched in robot.say text
  double timeout_s = 10;
};

struct MotionClip;

struct Scenario {
  std::string name;    // bundled name or file stem
  std::string origin;  // path of the file, or "bundled:NAME"
  double duration_s = 40;
  std::optional<std::int64_t> start_time_us;
  CameraModel camera;
  // Room: an axis-aligned box, floor at z = 0.
  double room_min_x = -0.5, room_min_y = -2.5, room_max_x = 4.3, room_max_y = 2.5;
  double room_height_m = 2.6;
  Bgr wall{175, 190, 200}, floor{95, 125, 150}, ceiling{225, 230, 230};
  std::vector<Furniture> furniture;
  std::vector<SceneObject> objects;
  std::vector<Place> places;
  std::vector<PersonSpec> people;
  std::vector<Action> script;
  SensorConfig sensor;
  double speech_snr_db = 20;
  std::string speech_noise = "pink";  // "white" or "pink"
  double speech_rate_wpm = 160;       // espeak-ng speaking rate
  // The clips of the play_motion entries, read by load_motions (perception/sim/motion.h) at
  // open: parsing does no I/O.
  std::vector<std::shared_ptr<const MotionClip>> motions;

  int find_object(const std::string& id) const;
  int find_person(const std::string& id) const;
  int find_place(const std::string& name) const;
};

inline constexpr const char* kScenarioFormat = "hri-scenario/1";

// Parses a scenario document. Errors are InvalidArgument with the JSON pointer of the offending
// value in Status::field() and at the start of the message ("/script/3/target: unknown object
// 'cup9'"). `origin` names the document in messages.
Result<Scenario> parse_scenario(const std::string& json_text, const std::string& origin);

// A bundled scenario by name ("demo") or a path to a scenario file. NotFound names both the
// path tried and the bundled names.
Result<Scenario> load_scenario(const std::string& name_or_path);

// Names of the scenarios compiled into the binary (perception/sim/scenarios/*.json, no ".json").
std::vector<std::string> bundled_scenario_names();
// The words of a say's text as `mumble` names them: lower case, punctuation stripped.
std::vector<std::string> lower_words(const std::string& text);

// The text of a bundled scenario, or nullptr.
const char* bundled_scenario_text(const std::string& name);

}  // namespace hri::sim
