#include "server/multimodal_eval.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include "fusion/command_table.h"
#include "fusion/word_map.h"
#include "perception/hands/hands_stage.h"
#include "perception/pointing/attention.h"
#include "perception/pointing/pointing_stage.h"
#include "perception/presence.h"
#include "perception/sim/body.h"
#include "perception/sim/scenario.h"
#include "perception/sim/script.h"
#include "perception/sim/sim_source.h"
#include "perception/sim/speech.h"
#include "perception/speech/recognizer.h"
#include "perception/speech/vocabulary.h"
#include "perception/vision/face_tracker.h"
#include "server/reducers.h"
#include "server/speech_input.h"
#include "storage/event_log.h"
#include "storage/events/dialogue_events.h"
#include "storage/events/foundation_events.h"
#include "storage/events/hands_events.h"
#include "storage/events/pointing_events.h"
#include "storage/events/speech_events.h"
#include "storage/reducer_host.h"

namespace hri {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr char kDefaultData[] = "tests/data/multimodal";
constexpr std::int64_t kStartUs = 1'700'000'000'000'000;  // scenario time 0 of every trial
constexpr double kFps = 30.0;
constexpr double kPi = 3.14159265358979323846;

// ---- The --fast recogniser models (server/README.md "hri eval multimodal") --------------------

// Confidences, uniform in [lo, hi].
constexpr double kRightConf[2] = {0.45, 0.98}, kReplacedConf[2] = {0.30, 0.80},
                 kRejectedConf[2] = {0.05, 0.35}, kFunctionConf[2] = {0.30, 0.90};
// Keywords that sound like other keywords (the ASR's consistent confusions the word map cannot
// undo are replaced by these).
const std::map<std::string, std::vector<std::string>>& confusable() {
  static const std::map<std::string, std::vector<std::string>> k = {
      {"cup", {"can"}},     {"can", {"cup"}},    {"bowl", {"ball"}},   {"ball", {"bowl"}},
      {"box", {"book"}},    {"book", {"box"}},   {"plate", {"place"}}, {"white", {"right"}},
      {"right", {"white"}}, {"give", {"five"}},  {"go", {"no"}},       {"floor", {"door", "four"}},
      {"door", {"floor"}},  {"here", {"there"}}, {"there", {"here"}},  {"black", {"back"}},
      {"brown", {"down"}},  {"pick", {"pink"}},  {"blue", {"two"}},    {"red", {"bed"}},
      {"that", {"this"}},   {"this", {"that"}},  {"take", {"table"}},  {"left", {"lift"}},
  };
  return k;
}

// Pointing: the error is a 2-D Gaussian about the true line, so its mean is σ·sqrt(π/2).
constexpr double kMaxDurationS = 2.0;      // MAX_D of 5.5
constexpr double kMinVarianceRad2 = 3e-4;  // MIN_v of 5.5 (about (1°)²)
constexpr double kGazeStableS = 1.0;  // an attention vector once a look has been stable this long
constexpr double kFaceGapS = 0.1;     // face.tracked at 10 Hz (PresenceOptions::face_rate_hz)

double sigma_from_mean_deg(double mean_deg) { return mean_deg / std::sqrt(kPi / 2) * kPi / 180; }

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

std::uint64_t fnv1a(const std::string& s, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

Point3 to_point(Vec3 v) { return {v.x, v.y, v.z}; }
Vec3 unit(Vec3 v) {
  const double n = norm(v);
  return n > 0 ? (1.0 / n) * v : Vec3{1, 0, 0};
}

Status bad(const std::string& path, const std::string& pointer, const std::string& msg) {
  return Status::InvalidArgument(pointer + ": " + msg + " (in " + path + ")");
}

}  // namespace

FastErrorModel FastErrorModel::perfect() {
  FastErrorModel m;
  m.keyword_right = 1;
  m.wrong_replaced = m.dropped_rejected = 0;
  m.function_kept = 1;
  m.eye_hand_error_deg = m.forearm_error_deg = m.gaze_error_deg = 0;
  m.eye_hand_missed = m.forearm_missed = m.gaze_missed = 0;
  m.posture_recognised = 1;
  m.face_error_m = 0;
  return m;
}

// ---- Trial files --------------------------------------------------------------------------------

Result<TrialSet> parse_trial_set(const std::string& json_text, const std::string& path) {
  json doc;
  try {
    doc = json::parse(json_text);
  } catch (const json::exception& e) {
    return Status::InvalidArgument(path + ": not JSON: " + e.what());
  }
  if (!doc.is_object()) return bad(path, "", "expected an object");
  if (doc.value("format", "") != kMultimodalTrialsFormat)
    return bad(path, "/format", std::string("expected \"") + kMultimodalTrialsFormat + "\"");
  TrialSet set;
  set.path = path;
  set.condition = doc.value("condition", "");
  if (set.condition != "speech" && set.condition != "natural" && set.condition != "deliberate")
    return bad(path, "/condition", "expected speech, natural or deliberate");
  if (!doc.contains("scenes") || !doc["scenes"].is_object())
    return bad(path, "/scenes", "expected an object of scenes by id");
  if (!doc.contains("trials") || !doc["trials"].is_array())
    return bad(path, "/trials", "expected an array");
  set.scenes = doc["scenes"];
  set.trials = doc["trials"];
  std::set<std::string> ids;
  for (size_t i = 0; i < set.trials.size(); ++i) {
    const json& t = set.trials[i];
    const std::string at = "/trials/" + std::to_string(i);
    if (!t.is_object()) return bad(path, at, "expected an object");
    for (const char* k : {"id", "scene", "kind"})
      if (!t.contains(k) || !t[k].is_string()) return bad(path, at + "/" + k, "expected a string");
    if (!ids.insert(t["id"].get<std::string>()).second)
      return bad(path, at + "/id", "duplicate trial id");
    if (!set.scenes.contains(t["scene"].get<std::string>()))
      return bad(path, at + "/scene", "unknown scene '" + t["scene"].get<std::string>() + "'");
    if (t.value("condition", set.condition) != set.condition)
      return bad(path, at + "/condition", "differs from the file's condition");
    if (t["kind"] != "object" && t["kind"] != "navigation")
      return bad(path, at + "/kind", "expected object or navigation");
    if (!t.contains("script") || !t["script"].is_array())
      return bad(path, at + "/script", "expected an array");
    const json* ex = t.contains("expect") ? &t["expect"] : nullptr;
    if (!ex || !ex->is_object() || !ex->contains("action") || !(*ex)["action"].is_string())
      return bad(path, at + "/expect", "expected {action, targets | spot}");
    if (ex->contains("spot")) {
      const json& s = (*ex)["spot"];
      if (!s.is_object() || !s.contains("x") || !s.contains("y") || !s.contains("tolerance_m"))
        return bad(path, at + "/expect/spot", "expected {x, y, tolerance_m}");
    } else if (!ex->contains("targets") || !(*ex)["targets"].is_array()) {
      return bad(path, at + "/expect/targets", "expected an array of {kind, id}");
    }
  }
  return set;
}

Result<std::vector<TrialSet>> load_trial_sets(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return Status::NotFound(dir + ": not a folder of " + kMultimodalTrialsFormat + " files");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<TrialSet> out;
  for (const auto& f : files) {
    std::ifstream in(f);
    std::stringstream ss;
    ss << in.rdbuf();
    auto set = parse_trial_set(ss.str(), f.string());
    if (!set.ok()) return set.status();
    out.push_back(std::move(*set));
  }
  if (out.empty())
    return Status::NotFound(dir + ": no " + std::string(kMultimodalTrialsFormat) + " files");
  return out;
}

json assemble_scenario(const TrialSet& set, size_t index) {
  const json& t = set.trials.at(index);
  json s = set.scenes.at(t["scene"].get<std::string>());
  s["format"] = sim::kScenarioFormat;
  s["name"] = t["id"];
  s["duration_s"] = t.value("duration_s", 40.0);
  s["start_time_us"] = kStartUs;
  s["script"] = t["script"];
  return s;
}

json TrialOutcome::to_json() const {
  return {{"id", id},
          {"condition", condition},
          {"kind", kind},
          {"first_cycle", first_cycle},
          {"succeeded", succeeded},
          {"extra_turns", succeeded ? json(extra_turns) : json("never")},
          {"keywords", keywords},
          {"keywords_right", keywords_right},
          {"issued", issued},
          {"robot_said", robot_said},
          {"decisions", decisions},
          {"heard", heard}};
}

// ---- One trial ----------------------------------------------------------------------------------

namespace {

// An event a recogniser reports at `report_s` (scenario seconds).
struct Scheduled {
  double report_s;
  std::uint64_t order;
  Event e;
};

using SteadyClock = std::chrono::steady_clock;
double ms_since(SteadyClock::time_point t0) {
  return std::chrono::duration<double, std::milli>(SteadyClock::now() - t0).count();
}

bool lone_answer(const std::vector<std::string>& words) {
  return words.size() == 1 && (words[0] == "yes" || words[0] == "no");
}

// The world model of a scene, as an operator registers it before the session (payloads only).
std::vector<std::pair<const char*, json>> world_payloads(const sim::Scenario& sc) {
  std::vector<std::pair<const char*, json>> out;
  for (const auto& o : sc.objects) {
    ObjectRegistered r;
    r.object_id = o.id;
    r.type = o.type;
    r.colour = o.colour_name;
    r.position = to_point(o.position);
    r.size = to_point(o.size);
    r.movable = o.movable;
    r.place = o.place;
    out.emplace_back(kObjectRegistered, r);
  }
  for (const auto& p : sc.places)
    out.emplace_back(kPlaceDefined, PlaceDefined{p.name, p.x, p.y, p.yaw_deg});
  return out;
}

// The recogniser's domain vocabulary for a scene: what serve's SpeechInput gives it once the
// world model is in the log (the bundled vocabulary, the objects' types and colours, the places).
Status set_scene_vocabulary(speech::Recognizer& rec, const sim::Scenario& sc) {
  static const Result<speech::Vocabulary> base = speech::Vocabulary::builtin();
  if (!base.ok()) return base.status();
  VocabularyFold fold;
  for (auto& [type, payload] : world_payloads(sc)) {
    Event e;
    e.type = type;
    e.payload = std::move(payload);
    fold.apply(e);
  }
  const speech::Vocabulary v = fold.compose(*base);
  return v.id() == rec.vocabulary_id() ? Status::Ok() : rec.set_vocabulary(v);
}

// The keywords the runner counts: the dialogue's default keywords, the command table's words,
// the scene's types (and plurals), colours and places.
std::set<std::string> scene_keywords(const sim::Scenario& sc) {
  std::set<std::string> k = default_keywords();
  const auto t = CommandTable::builtin().words();
  k.insert(t.begin(), t.end());
  for (const auto& o : sc.objects) {
    k.insert(o.type);
    k.insert(o.type + "s");
    if (!o.colour_name.empty()) k.insert(o.colour_name);
  }
  for (const auto& p : sc.places) k.insert(p.name);
  return k;
}

// Keywords of `said` right in what was heard, after the generic word map (as the dialogue
// interprets an unknown speaker's words).
int mapped_keywords_right(const std::vector<std::string>& said,
                          const std::vector<SpokenWordEvent>& heard,
                          const std::set<std::string>& keywords) {
  const Interpretation in = apply_word_maps(heard, nullptr, builtin_generic_word_map(), keywords);
  return keywords_right(said, interpreted_texts(in), keywords);
}

// The full mode's recognisers for one trial: the simulator as an unpaced source and the
// perception stages, each fresh; the recogniser is shared by the run.
struct FullPipeline {
  std::unique_ptr<sim::SimSource> source;
  std::unique_ptr<FaceTracker> faces;
  std::unique_ptr<PresenceTracker> presence;
  std::unique_ptr<HandsStage> hands;
  std::unique_ptr<PointingStage> pointing;
  std::unique_ptr<AttentionStage> attention;
  speech::Recognizer* recogniser = nullptr;

  static Result<std::unique_ptr<FullPipeline>> create(sim::Scenario sc, const std::string& id,
                                                      std::uint64_t seed,
                                                      speech::Recognizer* recogniser) {
    auto f = std::make_unique<FullPipeline>();
    SourceOptions so;
    so.realtime = false;
    so.fast_speech = false;
    so.seed = seed;
    f->source = std::make_unique<sim::SimSource>(std::move(sc), so, "sim:" + id);
    auto faces = FaceTracker::create();
    if (!faces.ok()) return faces.status().with_context("face tracker");
    f->faces = std::move(*faces);
    PresenceOptions po;
    po.id_seed = seed | 1;
    f->presence = std::make_unique<PresenceTracker>(po);
    HandsOptions ho;
    ho.seed = seed;
    auto hands = HandsStage::create(ho);
    if (!hands.ok()) return hands.status().with_context("hands");
    f->hands = std::move(*hands);
    auto pointing = PointingStage::create();
    if (!pointing.ok()) return pointing.status().with_context("pointing");
    f->pointing = std::move(*pointing);
    auto attention = AttentionStage::create();
    if (!attention.ok()) return attention.status().with_context("attention");
    f->attention = std::move(*attention);
    f->recogniser = recogniser;
    return f;
  }
};

class TrialRunner {
 public:
  TrialRunner(const TrialSet& set, size_t index, const sim::Scenario& sc, EventLog& log,
              ReducerHost& host, std::vector<const Reducer*> reducers, std::uint64_t seed,
              const FastErrorModel& errors, FullPipeline* full = nullptr,
              bool drop_postures = false)
      : e_(errors),
        full_(full),
        drop_postures_(drop_postures),
        set_(set),
        trial_(set.trials.at(index)),
        sc_(sc),
        log_(log),
        host_(host),
        reducers_(std::move(reducers)),
        rng_(seed),
        face_rng_(seed ^ 0x9e3779b97f4a7c15ULL),
        player_(sc, seed),
        keywords_(scene_keywords(sc)) {}

  Result<TrialOutcome> run() {
    TrialOutcome out;
    out.id = trial_["id"];
    out.condition = set_.condition;
    out.kind = trial_["kind"];
    // The world model, as an operator registered it before the session.
    std::vector<Event> world;
    for (auto& [type, payload] : world_payloads(sc_)) world.push_back(make(type, payload, 0));
    if (Status s = append(std::move(world)); !s.ok()) return s;
    if (full_) {
      if (Status s = set_scene_vocabulary(*full_->recogniser, sc_); !s.ok())
        return s.with_context("recogniser vocabulary");
    }

    const int frames = static_cast<int>(std::ceil(sc_.duration_s * kFps));
    bool issued = false, ended = false;
    int prompts = 0, confirms_before = 0;
    for (int i = 0; !issued && !ended && (full_ || i < frames); ++i) {
      double t = i / kFps;
      if (full_) {
        // Frames until the simulator has played the scenario through.
        if (Status s = perceive(&t, &ended); !s.ok()) return s;
      } else {
        player_.step(t);
        observe(t);
      }
      // Deliver what is due, with ticks where a reducer's wake time comes first.
      for (;;) {
        std::optional<Micros> wake;
        for (const Reducer* r : reducers_)
          if (auto w = r->wake_at(); w && (!wake || *w < *wake)) wake = w;
        const Micros now = at(t);
        const bool due_event = !queue_.empty() && queue_.front().report_s <= t;
        const Micros next_event =
            due_event ? at(queue_.front().report_s) : std::numeric_limits<Micros>::max();
        if (wake && *wake <= now && *wake > last_tick_ && *wake <= next_event) {
          last_tick_ = *wake;
          Event tick = make(kClockTick, ClockTick{*wake, {"dialogue"}}, 0);
          tick.occurred_at = *wake;
          if (Status s = append({tick}); !s.ok()) return s;
        } else if (due_event) {
          Event e = std::move(queue_.front().e);
          queue_.erase(queue_.begin());
          if (Status s = append({std::move(e)}); !s.ok()) return s;
        } else {
          break;
        }
        // What the reducers said back.
        for (const Event& d : take_derived()) {
          if (d.type == kRobotSay) {
            const std::string text = d.payload.value("text", "");
            out.robot_said.push_back(text);
            if (full_)
              full_->source->observe(d);
            else
              player_.robot_said(text);
          } else if (d.type == kFusionResult) {
            out.decisions.push_back(d.payload.value("outcome", "") + ": " +
                                    d.payload.value("summary", ""));
          } else if (d.type == kDialoguePrompt) {
            ++prompts;
            if (d.payload.value("kind", "") == "confirm") ++confirms_before;
            last_prompt_kind_ = d.payload.value("kind", "");
          } else if (d.type == kCommandIssued) {
            const auto c = d.payload.get<CommandIssued>();
            out.issued = describe(c);
            const bool right = matches(c);
            // Questions before it; its own confirmation (the last prompt, answered yes) is not
            // an extra turn.
            const int extra = prompts - (c.confirmed && last_prompt_kind_ == "confirm" ? 1 : 0);
            out.succeeded = right;
            out.extra_turns = extra;
            out.first_cycle = right && extra == 0;
            issued = true;
            break;
          }
        }
        if (issued) break;
      }
    }
    (void)confirms_before;
    out.heard = heard_;
    out.keywords = keywords_spoken_;
    out.keywords_right = keywords_right_;
    out.answers = answers_;
    out.answers_right = answers_right_;
    out.frames = frames_;
    out.render_ms = render_ms_;
    out.perception_ms = perception_ms_;
    out.speech_ms = speech_ms_;
    return out;
  }

 private:
  Micros at(double s) const { return kStartUs + Micros(std::llround(s * 1e6)); }

  template <typename Payload>
  Event make(const char* type, const Payload& p, double t) {
    Event e;
    e.type = type;
    e.mode = Mode::kSimulated;
    e.session = "eval-" + trial_["id"].get<std::string>();
    e.source = "eval:multimodal";
    e.occurred_at = at(t);
    e.payload = p;
    return e;
  }

  void schedule(double report_s, Event e) {
    Scheduled s{report_s, order_++, std::move(e)};
    auto it = std::upper_bound(queue_.begin(), queue_.end(), s, [](const auto& a, const auto& b) {
      return a.report_s < b.report_s || (a.report_s == b.report_s && a.order < b.order);
    });
    queue_.insert(it, std::move(s));
  }

  Status append(std::vector<Event> batch) {
    auto r = log_.append(std::move(batch));
    if (!r.ok()) return r.status();
    return host_.run_until(log_.last_seq());
  }

  std::vector<Event> take_derived() {
    Query q;
    q.after = read_seq_;
    q.limit = 100000;
    auto page = log_.read(q);
    std::vector<Event> out;
    if (!page.ok()) return out;
    for (auto& e : *page) {
      read_seq_ = std::max(read_seq_, e.seq);
      if (e.source.rfind("reducer:", 0) == 0) out.push_back(std::move(e));
    }
    return out;
  }

  double uniform(const double (&r)[2]) {
    return std::uniform_real_distribution<double>(r[0], r[1])(rng_);
  }
  bool chance(double p) { return std::uniform_real_distribution<double>(0, 1)(rng_) < p; }
  // One axis of an angular error whose 2-D mean is `mean_deg`, radians.
  double gauss(double mean_deg) {
    if (mean_deg <= 0) return 0;
    return std::normal_distribution<double>(0, sigma_from_mean_deg(mean_deg))(rng_);
  }

  // --- The full mode: rendered frames and synthesised speech through the real recognisers ---

  // One frame through the stages in Perception::run's order, its events due at the frame's
  // time; the clips that ended by then recognised. At the end of the scenario: the stages'
  // flush and presence's leave_all at the last frame's time (as Perception does), `ended` set.
  Status perceive(double* t, bool* ended) {
    FullPipeline& f = *full_;
    auto t0 = SteadyClock::now();
    auto frame = f.source->next(std::chrono::milliseconds(10000));
    render_ms_ += ms_since(t0);
    t0 = SteadyClock::now();
    std::vector<Event> events;
    if (!frame.ok()) {
      if (frame.status().code() != Status::Code::kNotFound) return frame.status();
      *ended = true;
      *t = static_cast<double>(last_frame_us_ - kStartUs) / 1e6;
      events = f.hands->flush(last_frame_us_);
      for (Event& e : f.pointing->flush(last_frame_us_)) events.push_back(std::move(e));
      for (Event& e : f.attention->flush(last_frame_us_)) events.push_back(std::move(e));
      for (Event& e : f.presence->leave_all(last_frame_us_, "source_ended"))
        events.push_back(std::move(e));
    } else {
      const Frame& fr = **frame;
      ++frames_;
      last_frame_us_ = fr.time_us;
      *t = static_cast<double>(fr.time_us - kStartUs) / 1e6;
      auto faces = f.faces->process(fr);
      if (!faces.ok()) return faces.status().with_context("frame " + std::to_string(fr.index));
      events = f.presence->update(fr, *faces);
      const auto people = f.presence->people();
      for (Event& e : f.hands->process(*frame, people)) events.push_back(std::move(e));
      for (Event& e : f.pointing->process(fr, people, f.hands->latest_hands()))
        events.push_back(std::move(e));
      for (Event& e : f.attention->process(fr, people)) events.push_back(std::move(e));
    }
    perception_ms_ += ms_since(t0);
    for (Event& e : events) {
      if (drop_postures_ && e.type == kGesturePosture) {
        heard_.push_back("posture " + e.payload.value("name", "") + " " +
                         e.payload.value("hand", "") + " (dropped: --no-postures)");
        continue;
      }
      e.source = "perception";
      e.session = "eval-" + trial_["id"].get<std::string>();
      e.mode = Mode::kSimulated;
      note_perceived(e);
      schedule(*t, std::move(e));
    }
    for (AudioClip& clip : f.source->take_audio()) hear(clip);
    return Status::Ok();
  }

  // What perception reported, for `heard` (person ids are presence's, not the scenario's).
  void note_perceived(const Event& e) {
    char b[160];
    if (e.type == kPointingVector) {
      const auto v = e.payload.get<PointingVector>();
      std::snprintf(b, sizeof b, "pointing %s %s hand, %.1f s, quality %.2f, dir (%.2f,%.2f,%.2f)",
                    v.method.c_str(), v.hand.c_str(), v.duration_s, v.quality, v.direction.x,
                    v.direction.y, v.direction.z);
      heard_.push_back(b);
    } else if (e.type == kGesturePosture || e.type == kGestureMotion) {
      heard_.push_back(std::string(e.type == kGesturePosture ? "posture " : "motion ") +
                       e.payload.value("name", "") + " " + e.payload.value("hand", ""));
    } else if (e.type == kAttentionVector) {
      const auto a = e.payload.get<AttentionVector>();
      std::snprintf(b, sizeof b, "attention %s %.1f s, quality %.2f", a.source.c_str(),
                    a.duration_s, a.quality);
      heard_.push_back(b);
    }
  }

  // A clip through pocketsphinx (domain mode), reported when it ends.
  void hear(const AudioClip& clip) {
    const std::vector<std::string> said = split_words(clip.text);
    const bool answer = lone_answer(said);
    int spoken = 0;
    for (const auto& w : said) spoken += !answer && keywords_.count(w);
    keywords_spoken_ += spoken;
    answers_ += answer;
    std::string h = "speech '" + clip.text + "'";
    if (clip.samples.empty()) {
      heard_.push_back(h + ": not synthesised (espeak-ng), heard nothing");
      return;
    }
    const auto t0 = SteadyClock::now();
    auto r = full_->recogniser->recognise(clip.samples, speech::RecognitionMode::kDomain);
    speech_ms_ += ms_since(t0);
    if (!r.ok()) {
      heard_.push_back(h + ": " + r.status().to_string());
      return;
    }
    SpeechUtterance su = to_utterance(*r, clip.start_us, "simulator");
    if (answer) {
      answers_right_ += su.words.size() == 1 && su.words[0].text == said[0];
    } else {
      keywords_right_ += mapped_keywords_right(said, su.words, keywords_);
    }
    char snr[48];
    std::snprintf(snr, sizeof snr, " at %.1f dB:", clip.snr_db);
    h += snr;
    for (const auto& w : su.words) h += " " + w.text + "(" + fmt(w.confidence) + ")";
    for (const auto& w : su.rejected) h += " ~" + w.text + "(" + fmt(w.confidence) + ")";
    heard_.push_back(h);
    const double start_s = static_cast<double>(clip.start_us - kStartUs) / 1e6;
    const double end_s = start_s + static_cast<double>(clip.samples.size()) / clip.sample_rate;
    Event e = make(kSpeechUtterance, su, start_s);
    e.occurred_at = su.start;
    e.source = "speech";
    schedule(end_s, std::move(e));
  }

  // --- Recognisers at the event level ---

  void observe(double t) {
    for (const auto& u : player_.take_started_utterances()) utterance(u);
    for (size_t p = 0; p < player_.people().size(); ++p) {
      const sim::PersonState& ps = player_.people()[p];
      face(p, ps, t);
      pointing(p, ps, t);
      for (const auto& a : ps.actions) {
        const sim::Action& act = sc_.script[a.entry];
        if (a.kind == sim::ActionKind::kLookAt) look(p, ps, a.entry, act, t);
        if (a.kind == sim::ActionKind::kHoldPosture) posture(p, ps, a, act, t);
      }
      // A look that ended before it was stable long enough is never reported.
      for (auto it = looks_.begin(); it != looks_.end();) {
        bool active = sc_.script[it->first].person != static_cast<int>(p);
        for (const auto& a : ps.actions) active = active || a.entry == it->first;
        it = active ? std::next(it) : looks_.erase(it);
      }
    }
  }

  // A `say` as the recogniser hears it: keywords right with the thesis's rate, others dropped or
  // confused; confirmation answers ("yes" / "no" alone) are heard right.
  void utterance(const sim::UtteranceStart& u) {
    const std::vector<std::string> words = split_words(u.text);
    const bool answer = words.size() == 1 && (words[0] == "yes" || words[0] == "no");
    SpeechUtterance su;
    su.start = at(u.start_s);
    su.end = at(u.planned_end_s);
    su.source = "simulator";
    su.mode = "domain";
    su.recogniser = "eval --fast (event-level error model)";
    su.person_id = sc_.people.at(u.person).id;
    const double span = (u.planned_end_s - u.start_s) / std::max<size_t>(words.size(), 1);
    for (size_t k = 0; k < words.size(); ++k) {
      const std::string& w = words[k];
      SpokenWordEvent sw{w, 0, at(u.start_s + k * span), at(u.start_s + (k + 0.9) * span)};
      if (answer) {
        sw.confidence = uniform(kRightConf);
        su.words.push_back(sw);
        continue;
      }
      if (!keywords_.count(w)) {
        if (chance(e_.function_kept)) {
          sw.confidence = uniform(kFunctionConf);
          su.words.push_back(sw);
        }
        continue;
      }
      ++keywords_spoken_;
      if (chance(e_.keyword_right)) {
        ++keywords_right_;
        sw.confidence = uniform(kRightConf);
        su.words.push_back(sw);
        continue;
      }
      auto c = confusable().find(w);
      if (c != confusable().end() && chance(e_.wrong_replaced)) {
        const auto& alts = c->second;
        sw.text = alts[std::uniform_int_distribution<size_t>(0, alts.size() - 1)(rng_)];
        sw.confidence = uniform(kReplacedConf);
        su.words.push_back(sw);
      } else if (chance(e_.dropped_rejected)) {
        sw.confidence = uniform(kRejectedConf);
        su.rejected.push_back(sw);
      }
    }
    std::string h = "speech '" + u.text + "':";
    for (const auto& w : su.words) h += " " + w.text + "(" + fmt(w.confidence) + ")";
    for (const auto& w : su.rejected) h += " ~" + w.text + "(" + fmt(w.confidence) + ")";
    heard_.push_back(h);
    schedule(u.planned_end_s, make(kSpeechUtterance, su, u.start_s));
  }

  // A point_at's hold: one pointing.vector per method (unless missed), reported at the hold's end.
  void pointing(size_t p, const sim::PersonState& ps, double t) {
    auto& hold = holds_[p];
    const bool holding = ps.pointing && ps.pointing->phase == "hold";
    if (holding && hold.entry != ps.pointing->entry) {
      hold = {ps.pointing->entry, t, *ps.pointing, ps.pose.eye_centre,
              ps.pose.arm[sim::side_index(ps.pointing->hand)].hand.centre};
      return;
    }
    if (holding || hold.entry < 0 || hold.done) return;
    hold.done = true;
    const double d = t - hold.start_s;
    for (const bool eye_hand : {true, false}) {
      if (chance(eye_hand ? e_.eye_hand_missed : e_.forearm_missed)) continue;
      const double mean_error = eye_hand ? e_.eye_hand_error_deg : e_.forearm_error_deg;
      // Both methods' lines are judged from the hand (the selection's hand-object line, 5.8;
      // Table 5-2's errors are of that line), whatever the arm's pose.
      const Vec3 from = hold.hand;
      const Vec3 truth = unit(hold.truth.target_point - from);
      const double a1 = gauss(mean_error), a2 = gauss(mean_error);
      const Vec3 dir = sim::perturb_direction(truth, a1, a2);
      PointingVector v;
      v.person_id = sc_.people.at(p).id;
      v.method = eye_hand ? "eye_hand" : "forearm";
      v.hand = hold.truth.hand == sim::Side::kLeft ? "left" : "right";
      v.origin = to_point(hold.hand);
      v.eye = to_point(hold.eye);
      v.direction = to_point(dir);
      v.duration_s = d;
      v.variance = kMinVarianceRad2 * std::uniform_real_distribution<double>(0.7, 3.0)(rng_);
      v.quality = 0.8 * std::min(d / kMaxDurationS, 1.0) +
                  0.2 * std::min(kMinVarianceRad2 / v.variance, 1.0);
      v.output_at = at(t);
      if (dir.z < 0) {
        const double k = -from.z / dir.z;
        v.floor = FloorSpot{from.x + k * dir.x, from.y + k * dir.y};
      }
      heard_.push_back(std::string("pointing ") + v.method + " " +
                       fmt(std::acos(std::clamp(dot(dir, truth), -1.0, 1.0)) * 180 / kPi) +
                       " deg off");
      schedule(t, make(kPointingVector, v, hold.start_s));
    }
  }

  // Face tracking: a face.tracked of each person every kFaceGapS, at their eyes' centre.
  void face(size_t p, const sim::PersonState& ps, double t) {
    if (face_at_.size() <= p) face_at_.resize(p + 1, -1e9);
    if (t - face_at_[p] < kFaceGapS) return;
    face_at_[p] = t;
    const double e = e_.face_error_m;
    std::normal_distribution<double> n(0.0, e > 0 ? e : 1.0);
    auto noisy = [&](double v) { return e > 0 ? v + n(face_rng_) : v; };
    FaceTracked f;
    f.person_id = sc_.people.at(p).id;
    f.face_id = "face-" + f.person_id;
    f.state = "tracking";
    const Vec3 eye = ps.pose.eye_centre;
    f.position = {noisy(eye.x), noisy(eye.y), noisy(eye.z)};
    f.confidence = 0.9;
    schedule(t, make(kFaceTracked, f, t));
  }

  // A look_at: an attention.vector once the look has been stable for kGazeStableS.
  void look(size_t p, const sim::PersonState& ps, int entry, const sim::Action& act, double t) {
    auto [it, fresh] = looks_.try_emplace(entry, t);
    if (fresh || it->second < 0) return;
    if (t - it->second < kGazeStableS + 0.4) return;  // 0.4 s to turn the head, then stable
    const double start = it->second + 0.4;
    it->second = -1;  // reported
    if (chance(e_.gaze_missed)) return;
    const Vec3 eye = ps.pose.eye_centre;
    const double a1 = gauss(e_.gaze_error_deg), a2 = gauss(e_.gaze_error_deg);
    AttentionVector a;
    a.person_id = sc_.people.at(p).id;
    a.source = "gaze_tracker";
    a.origin = to_point(eye);
    a.direction = to_point(sim::perturb_direction(unit(act.target.point - eye), a1, a2));
    a.duration_s = t - start;
    a.variance = kMinVarianceRad2;
    a.quality = 0.8 * std::min(a.duration_s / kMaxDurationS, 1.0) + 0.2;
    a.output_at = at(t);
    heard_.push_back("attention " + fmt(std::hypot(a1, a2) * 180 / kPi) + " deg off");
    schedule(t, make(kAttentionVector, a, start));
  }

  void posture(size_t p, const sim::PersonState& ps, const sim::ActiveAction& a,
               const sim::Action& act, double t) {
    if (a.phase != "hold" || !postures_.insert(a.entry).second) return;
    if (!chance(e_.posture_recognised)) return;
    GesturePosture g;
    g.person_id = sc_.people.at(p).id;
    g.hand = act.hand == sim::Side::kLeft ? "left" : "right";
    g.name = sim::to_string(act.posture);
    g.stable_frames = 4;
    g.position = to_point(ps.pose.arm[sim::side_index(act.hand)].hand.centre);
    g.scores = {{g.name, "", "", 8.0, 1.0}};
    const double report = t + 4 / kFps;
    heard_.push_back("posture " + g.name);
    schedule(report, make(kGesturePosture, g, t));
  }

  // --- Scoring ---

  static std::string describe(const CommandIssued& c) {
    std::string s = c.action;
    for (const auto& t : c.targets) {
      if (t.kind == "spot") {
        char b[64];
        std::snprintf(b, sizeof b, " spot(%.2f,%.2f)", t.x, t.y);
        s += b;
      } else {
        s += " " + t.id;
      }
    }
    return s;
  }

  bool matches(const CommandIssued& c) const {
    const json& ex = trial_["expect"];
    if (c.action != ex["action"].get<std::string>()) return false;
    if (ex.contains("spot")) {
      const json& s = ex["spot"];
      for (const auto& t : c.targets)
        if (t.kind == "spot")
          return std::hypot(t.x - s["x"].get<double>(), t.y - s["y"].get<double>()) <=
                 s["tolerance_m"].get<double>();
      return false;
    }
    const json& want = ex["targets"];
    if (want.size() != c.targets.size()) return false;
    for (size_t i = 0; i < want.size(); ++i)
      if (want[i].value("kind", "") != c.targets[i].kind ||
          want[i].value("id", "") != c.targets[i].id)
        return false;
    return true;
  }

  struct Hold {
    int entry = -1;
    double start_s = 0;
    sim::PointingState truth;
    Vec3 eye, hand;
    bool done = false;
  };

  const FastErrorModel e_;
  FullPipeline* full_;  // null in --fast
  bool drop_postures_ = false;
  const TrialSet& set_;
  const json& trial_;
  const sim::Scenario& sc_;
  EventLog& log_;
  ReducerHost& host_;
  std::vector<const Reducer*> reducers_;
  std::mt19937_64 rng_;
  std::mt19937_64 face_rng_;  // its own stream: the other recognisers' draws do not depend on it
  sim::ScriptPlayer player_;
  std::set<std::string> keywords_;
  std::vector<Scheduled> queue_;
  std::uint64_t order_ = 0;
  std::int64_t read_seq_ = 0;
  Micros last_tick_ = 0;
  std::string last_prompt_kind_;
  std::map<size_t, Hold> holds_;
  std::map<int, double> looks_;  // look_at entry → first frame seen (−1 once reported)
  std::vector<double> face_at_;  // person → when their last face.tracked was reported
  std::set<int> postures_;
  int keywords_spoken_ = 0, keywords_right_ = 0;
  int answers_ = 0, answers_right_ = 0;
  std::int64_t frames_ = 0;
  Micros last_frame_us_ = kStartUs;
  double render_ms_ = 0, perception_ms_ = 0, speech_ms_ = 0;
  std::vector<std::string> heard_;
};

// A scratch folder removed when the trial ends.
struct ScratchDir {
  fs::path path;
  explicit ScratchDir(const std::string& stem) {
    fs::path base = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
    for (int i = 0;; ++i) {
      path = base / (stem + "-" + std::to_string(::getpid()) + "-" + std::to_string(i));
      std::error_code ec;
      if (fs::create_directory(path, ec)) break;
    }
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

Result<TrialOutcome> run_multimodal_trial(const TrialSet& set, size_t index, const Config& cfg,
                                          const MultimodalOptions& options) {
  const json& t = set.trials.at(index);
  const std::string id = t["id"];
  json doc = assemble_scenario(set, index);
  if (!options.fast) {
    if (options.snr_db)
      doc["speech"]["snr_db"] = *options.snr_db;
    else if (!doc.contains("speech") || !doc["speech"].contains("snr_db"))
      doc["speech"]["snr_db"] = kFullModeSnrDb;
  }
  auto sc = sim::parse_scenario(doc.dump(), set.path + "#" + id);
  if (!sc.ok()) return sc.status();
  const std::uint64_t seed = fnv1a(id, options.seed * 0x9e3779b97f4a7c15ull + 1);
  std::unique_ptr<speech::Recognizer> own_recogniser;
  std::unique_ptr<FullPipeline> full;
  if (!options.fast) {
    speech::Recognizer* rec = options.recogniser;
    if (!rec) {
      auto vocabulary = speech::Vocabulary::builtin();
      if (!vocabulary.ok()) return vocabulary.status();
      auto r = speech::Recognizer::open({}, *vocabulary);
      if (!r.ok()) return r.status().with_context("pocketsphinx");
      own_recogniser = std::move(*r);
      rec = own_recogniser.get();
    }
    auto f = FullPipeline::create(*sc, id, seed, rec);
    if (!f.ok()) return f.status();
    full = std::move(*f);
  }

  ScratchDir dir("hri-multimodal");
  LogOptions lo;
  lo.path = (dir.path / "trial.db").string();
  lo.checkpoint_every = 0;
  auto log = EventLog::open(lo);
  if (!log.ok()) return log.status();
  ReducerHostOptions ho;
  ho.emit_ticks = false;
  ho.resume = false;
  ho.checkpoint_every = 1 << 30;
  std::vector<const Reducer*> reducers;
  Result<TrialOutcome> out = Status::Ok();
  {
    ReducerHost host(**log, ho);
    for (auto& r : make_reducers(cfg)) {
      reducers.push_back(r.get());
      host.add(std::move(r));
    }
    TrialRunner runner(set, index, full ? full->source->scenario() : *sc, **log, host, reducers,
                       seed, options.errors, full.get(), options.drop_postures);
    out = runner.run();
  }
  (*log)->close();
  return out;
}

// ---- The task -----------------------------------------------------------------------------------

namespace {

struct ConditionStats {
  int trials = 0, first = 0;
  int object = 0, object_first = 0, navigation = 0, navigation_first = 0;
  int failures = 0, never = 0, extra_turns = 0;  // failures that succeeded later, their turns
  int keywords = 0, keywords_right = 0, answers = 0, answers_right = 0;
};

// The documented subsets (multimodal_eval.h): `fit` the SNR-fitting trials (even index), else
// the reported ones (full mode: odd index; --fast: all), thinned by --every and cut by --limit.
std::vector<size_t> subset(const TrialSet& set, const EvalArgs& args, bool fit) {
  std::vector<size_t> out;
  const size_t every = static_cast<size_t>(std::max(args.every, 1));
  for (size_t i = 0; i < set.trials.size(); ++i) {
    if (args.limit > 0 && out.size() >= static_cast<size_t>(args.limit)) break;
    bool keep;
    if (fit)
      keep = i % 2 == 0 && (i / 2) % every == 0;
    else if (!args.fast)
      keep = i % 2 == 1 && ((i - 1) / 2) % every == 0;
    else
      keep = i % every == 0;
    if (keep) out.push_back(i);
  }
  return out;
}

std::string subset_name(const EvalArgs& args, bool fit) {
  std::string s = fit         ? "even-index trials (the SNR fit)"
                  : args.fast ? "every trial"
                              : "odd-index trials (the even ones fitted the SNR)";
  if (args.every > 1) s += ", of those 1 in " + std::to_string(args.every);
  if (args.limit > 0) s += ", at most " + std::to_string(args.limit) + " per file";
  return s;
}

Result<std::unique_ptr<speech::Recognizer>> open_recogniser() {
  // espeak-ng first: without it the simulator's speech is silence and nothing can be heard.
  if (auto probe = sim::synthesize_speech("yes", "en", 160); !probe.ok())
    return probe.status().with_context("espeak-ng (the simulator's speech)");
  auto vocabulary = speech::Vocabulary::builtin();
  if (!vocabulary.ok()) return vocabulary.status();
  auto r = speech::Recognizer::open({}, *vocabulary);
  if (!r.ok()) return r.status().with_context("pocketsphinx");
  return std::move(*r);
}

// --fit-snr: the first command of each fitting trial (its top-level `say` entries that are not
// a lone yes/no), synthesised as the simulator does (voice, rate), pink noise at each SNR of the
// grid (seeded by trial and entry), recognised in domain mode with the scene's vocabulary;
// keywords right after the generic word map. The chosen SNR is the grid point nearest 437/594.
Result<EvalOutcome> fit_snr(const std::vector<TrialSet>& sets, const EvalArgs& args,
                            const std::string& dir) {
  auto rec = open_recogniser();
  if (!rec.ok()) return rec.status();
  const std::vector<double> grid = {30, 20, 15, 12, 10, 8, 6, 4};
  std::vector<int> right(grid.size(), 0);
  int keywords = 0, utterances = 0;
  const auto t0 = SteadyClock::now();
  for (const auto& set : sets) {
    const auto idx = subset(set, args, true);
    for (size_t n = 0; n < idx.size(); ++n) {
      const size_t i = idx[n];
      auto sc = sim::parse_scenario(assemble_scenario(set, i).dump(), set.path);
      if (!sc.ok()) return sc.status();
      if (Status s = set_scene_vocabulary(**rec, *sc); !s.ok()) return s;
      const std::set<std::string> kw = scene_keywords(*sc);
      for (size_t k = 0; k < sc->script.size(); ++k) {
        const sim::Action& a = sc->script[k];
        if (a.kind != sim::ActionKind::kSay || a.parent >= 0) continue;
        const std::vector<std::string> said = split_words(a.text);
        if (lone_answer(said)) continue;
        const int person = std::max(a.person, 0);
        auto sp = sim::synthesize_speech(a.text, sc->people.at(person).voice,
                                         static_cast<int>(sc->speech_rate_wpm));
        if (!sp.ok()) return sp.status().with_context("espeak-ng");
        ++utterances;
        for (const auto& w : said) keywords += kw.count(w);
        for (size_t g = 0; g < grid.size(); ++g) {
          double actual = 0;
          const auto noisy =
              sim::mix_noise(sp->samples, grid[g], sc->speech_noise,
                             fnv1a(set.trials[i]["id"].get<std::string>(), k * 97 + g), &actual);
          auto r = (*rec)->recognise(noisy, speech::RecognitionMode::kDomain);
          if (!r.ok()) return r.status();
          right[g] += mapped_keywords_right(said, to_utterance(*r, 0, "simulator").words, kw);
        }
      }
      std::fprintf(stderr, "[fit %s %zu/%zu] %s\n", set.condition.c_str(), n + 1, idx.size(),
                   set.trials[i]["id"].get<std::string>().c_str());
    }
  }
  const double target = 437.0 / 594.0;
  size_t best = 0;
  for (size_t g = 0; g < grid.size(); ++g)
    if (std::fabs(double(right[g]) / std::max(keywords, 1) - target) <
        std::fabs(double(right[best]) / std::max(keywords, 1) - target))
      best = g;
  EvalOutcome out;
  std::ostringstream rep;
  rep << "hri eval multimodal --fit-snr, data " << dir << ", subset " << subset_name(args, true)
      << ": " << utterances << " commands, " << keywords << " keywords, pink noise, espeak-ng "
      << "voice of the scene, pocketsphinx domain mode, generic word map; "
      << std::llround(ms_since(t0) / 1000) << " s\n";
  rep << "snr_db  keywords_right  rate\n";
  json table = json::array();
  for (size_t g = 0; g < grid.size(); ++g) {
    char line[96];
    std::snprintf(line, sizeof line, "%6.1f  %14s  %.3f%s\n", grid[g],
                  (std::to_string(right[g]) + "/" + std::to_string(keywords)).c_str(),
                  double(right[g]) / std::max(keywords, 1), g == best ? "  <- nearest 0.736" : "");
    rep << line;
    table.push_back({{"snr_db", grid[g]}, {"keywords_right", right[g]}, {"keywords", keywords}});
  }
  out.report = rep.str();
  char v[32];
  std::snprintf(v, sizeof v, "%g", grid[best]);
  out.metrics = {{"fit_snr_db", v},
                 {"fit_keywords", std::to_string(right[best]) + "/" + std::to_string(keywords)}};
  out.details = {{"mode", "fit-snr"},
                 {"data", dir},
                 {"subset", subset_name(args, true)},
                 {"table", table},
                 {"chosen_snr_db", grid[best]}};
  return out;
}

}  // namespace

Result<EvalOutcome> eval_multimodal(const EvalArgs& args) {
  MultimodalOptions mo;
  mo.fast = args.fast;
  mo.seed = args.seed;
  mo.progress = true;
  mo.snr_db = args.snr_db;
  mo.drop_postures = args.no_postures;
  if (mo.drop_postures && mo.fast)
    return Status::InvalidArgument("--no-postures is a diagnostic of the full mode, not --fast");
  const std::string dir = args.data.value_or(kDefaultData);
  auto sets = load_trial_sets(dir);
  if (!sets.ok()) return sets.status();
  if (args.fit) return fit_snr(*sets, args, dir);
  std::unique_ptr<speech::Recognizer> recogniser;
  if (!mo.fast) {
    auto r = open_recogniser();
    if (!r.ok()) return r.status();
    recogniser = std::move(*r);
    mo.recogniser = recogniser.get();
  }
  Config cfg;
  std::map<std::string, ConditionStats> stats;
  json trials = json::array();
  int selected = 0, total = 0;
  for (const auto& set : *sets) {
    selected += static_cast<int>(subset(set, args, false).size());
    total += static_cast<int>(set.trials.size());
  }
  double render_ms = 0, perception_ms = 0, speech_ms = 0;
  std::int64_t frames = 0;
  const auto run_start = SteadyClock::now();
  int done = 0;
  for (const auto& set : *sets) {
    const auto idx = subset(set, args, false);
    for (size_t n = 0; n < idx.size(); ++n) {
      const size_t i = idx[n];
      const auto t0 = SteadyClock::now();
      auto r = run_multimodal_trial(set, i, cfg, mo);
      if (!r.ok()) return r.status();
      ++done;
      ConditionStats& c = stats[set.condition];
      ++c.trials;
      c.first += r->first_cycle;
      if (r->kind == "object") {
        ++c.object;
        c.object_first += r->first_cycle;
      } else {
        ++c.navigation;
        c.navigation_first += r->first_cycle;
      }
      if (!r->first_cycle) {
        if (r->succeeded) {
          ++c.failures;
          c.extra_turns += r->extra_turns;
        } else {
          ++c.never;
        }
      }
      c.keywords += r->keywords;
      c.keywords_right += r->keywords_right;
      c.answers += r->answers;
      c.answers_right += r->answers_right;
      frames += r->frames;
      render_ms += r->render_ms;
      perception_ms += r->perception_ms;
      speech_ms += r->speech_ms;
      if (mo.progress) {
        char timing[128] = "";
        if (!mo.fast)
          std::snprintf(timing, sizeof timing, " [%lld frames, %.1f s; run %d/%d, %.0f s]",
                        static_cast<long long>(r->frames), ms_since(t0) / 1000, done, selected,
                        ms_since(run_start) / 1000);
        std::fprintf(stderr, "[%s %zu/%zu] %s %s%s%s\n", set.condition.c_str(), n + 1, idx.size(),
                     r->id.c_str(),
                     r->first_cycle ? "first-cycle"
                     : r->succeeded ? "later"
                                    : "never",
                     r->issued.empty() ? "" : (" (" + r->issued + ")").c_str(), timing);
      }
      trials.push_back(r->to_json());
    }
  }
  EvalOutcome out;
  std::ostringstream rep;
  char snr[160];
  std::snprintf(snr, sizeof snr,
                "full (rendered frames into perception, espeak-ng speech with pink noise at "
                "%g dB into pocketsphinx; attention from the built-in head pose)",
                mo.snr_db.value_or(kFullModeSnrDb));
  rep << "hri eval multimodal " << (mo.fast ? "--fast (event-level error injection)" : snr)
      << (mo.drop_postures ? ", DIAGNOSTIC --no-postures (posture events dropped)" : "")
      << ", data " << dir << ", seed " << args.seed << ", subset " << subset_name(args, false)
      << ": " << selected << " of " << total << " trials\n";
  char line[256];
  std::snprintf(line, sizeof line, "%-11s %6s %12s %14s %14s %9s %11s %6s %9s\n", "condition",
                "trials", "first-cycle", "object", "navigation", "keywords", "later(n)", "turns",
                "never");
  rep << line;
  json cond = json::object();
  for (const char* name : {"speech", "natural", "deliberate"}) {
    auto it = stats.find(name);
    if (it == stats.end()) continue;
    const ConditionStats& c = it->second;
    auto frac = [](int n, int m) { return std::to_string(n) + "/" + std::to_string(m); };
    const double turns = c.failures ? double(c.extra_turns) / c.failures : 0.0;
    char kw[32];
    std::snprintf(kw, sizeof kw, "%.1f%%", c.keywords ? 100.0 * c.keywords_right / c.keywords : 0);
    std::snprintf(line, sizeof line, "%-11s %6d %12s %14s %14s %9s %11d %6.2f %9d\n", name,
                  c.trials, frac(c.first, c.trials).c_str(), frac(c.object_first, c.object).c_str(),
                  frac(c.navigation_first, c.navigation).c_str(), kw, c.failures, turns, c.never);
    rep << line;
    out.metrics.push_back({name, frac(c.first, c.trials)});
    cond[name] = {{"trials", c.trials},
                  {"first_cycle", c.first},
                  {"object", {{"trials", c.object}, {"first_cycle", c.object_first}}},
                  {"navigation", {{"trials", c.navigation}, {"first_cycle", c.navigation_first}}},
                  {"later", c.failures},
                  {"mean_extra_turns_of_later", turns},
                  {"never", c.never},
                  {"keywords", c.keywords},
                  {"keywords_right", c.keywords_right},
                  {"answers", c.answers},
                  {"answers_right", c.answers_right}};
  }
  int kw = 0, kw_right = 0, ans = 0, ans_right = 0;
  for (const auto& [name, c] : stats) {
    kw += c.keywords;
    kw_right += c.keywords_right;
    ans += c.answers;
    ans_right += c.answers_right;
  }
  if (!mo.fast) {
    char line2[256];
    std::snprintf(line2, sizeof line2,
                  "keywords heard right after word mapping (the commands' keywords): %d/%d = "
                  "%.1f%% (thesis 437/594 = 73.6%%); lone yes/no answers heard as said: %d/%d\n",
                  kw_right, kw, kw ? 100.0 * kw_right / kw : 0.0, ans_right, ans);
    rep << line2;
    std::fprintf(stderr,
                 "hri eval multimodal: %lld frames; per frame %.1f ms rendering + %.1f ms "
                 "perception; recognition %.0f s in all; wall %.0f s\n",
                 static_cast<long long>(frames), frames ? render_ms / frames : 0.0,
                 frames ? perception_ms / frames : 0.0, speech_ms / 1000,
                 ms_since(run_start) / 1000);
  }
  rep << "first-cycle: the expected command issued with no question but its confirmation; "
         "later(n): issued after n extra questions (mean in 'turns'); never: not issued.\n"
         "Thesis 6.3: speech 48/100, natural 106/151, deliberate 125/148; goals >= 65%, >= 85%, "
         ">= 95%.\n";
  out.report = rep.str();
  out.details = {{"mode", mo.fast ? "fast" : "full"},
                 {"no_postures", mo.drop_postures},
                 {"subset", subset_name(args, false)},
                 {"selected", selected},
                 {"snr_db", mo.fast ? json() : json(mo.snr_db.value_or(kFullModeSnrDb))},
                 {"keywords", kw},
                 {"keywords_right", kw_right},
                 {"answers", ans},
                 {"answers_right", ans_right},
                 {"speed",
                  {{"frames", frames},
                   {"render_ms_per_frame", frames ? render_ms / frames : 0.0},
                   {"perception_ms_per_frame", frames ? perception_ms / frames : 0.0},
                   {"recognition_s", speech_ms / 1000},
                   {"wall_s", ms_since(run_start) / 1000}}},
                 {"data", dir},
                 {"seed", args.seed},
                 {"conditions", cond},
                 {"trials", trials}};
  return out;
}

}  // namespace hri
