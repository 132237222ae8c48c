// The speech routes (api/speech.h; request and reply forms in api/README.md "Speech"):
//
//   GET  /api/v1/utterances/{seq}.wav            the robot.say at seq, spoken → audio/wav
//   POST /api/v1/audio?mode=&user=&person=&append=   a WAV utterance → speech.utterance
//   POST /api/v1/users/{id}/word_map/training    read prompts → profile.word_map events
//
// Rendering, decoding and recognition run on the blocking-work thread, never on an I/O thread.
#include <algorithm>
#include <charconv>
#include <cstring>
#include <memory>

#include "api/routes.h"
#include "api/speech.h"
#include "storage/crypto.h"
#include "storage/events/speech_events.h"

namespace hri::api {
namespace {

constexpr std::string_view kAudio = "/api/v1/audio";
constexpr std::string_view kUtterances = "/api/v1/utterances/";
constexpr std::string_view kUsers = "/api/v1/users/";
constexpr std::string_view kWordMap = "/word_map";
constexpr size_t kMaxRecordings = 500;  // prompts in one training request

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

// The user segment of /api/v1/users/{id}/word_map...; empty when the path is not one.
std::string_view word_map_user(std::string_view path) {
  if (!starts_with(path, kUsers)) return {};
  std::string_view rest = path.substr(kUsers.size());
  const size_t slash = rest.find('/');
  if (slash == rest.npos) return {};
  std::string_view after = rest.substr(slash);
  if (after != kWordMap && !starts_with(after, std::string(kWordMap) + "/")) return {};
  return rest.substr(0, slash);
}

// A user id is a path segment and a log field: printable, no slash, bounded.
Status check_user(std::string_view v, std::string_view field) {
  if (v.empty()) return Status::InvalidArgument("the user id is empty", field);
  if (v.size() > 64)
    return Status::InvalidArgument("the user id is longer than 64 characters", field);
  for (unsigned char c : v)
    if (c < 0x20 || c == 0x7f || c == '/')
      return Status::InvalidArgument("the user id may not hold control characters or '/'", field);
  return Status::Ok();
}

Status no_service() {
  return Status::Unavailable("speech is not available: this server runs without a speech service");
}

// A Corruption from decoding the client's own bytes (a WAV chunk that runs past the end) is bad
// input, not a fault of the server: 400 with the same message.
Status as_client_error(const Status& s) {
  if (s.code() != Status::Code::kCorruption) return s;
  return Status::InvalidArgument(s.message(), s.field());
}

Status bad_query(std::string_view name, std::string_view what) {
  return Status::InvalidArgument("query parameter '" + std::string(name) + "' " + std::string(what),
                                 "/query/" + std::string(name));
}

}  // namespace

bool Router::is_speech_path(std::string_view path) {
  return path == kAudio || starts_with(path, kUtterances) || !word_map_user(path).empty();
}

void Router::speech(Request request, const Target& t, Respond respond) const {
  const std::string& path = t.path;
  if (path == kAudio) {
    if (request.method != "POST") return respond(method_not_allowed(request, path, "POST"));
    return post_audio(std::move(request), t, std::move(respond));
  }
  if (starts_with(path, kUtterances)) {
    if (request.method != "GET") return respond(method_not_allowed(request, path, "GET"));
    return utterance_wav(request, t, std::move(respond));
  }
  const std::string_view rest = std::string_view(path).substr(kUsers.size());
  if (!ends_with(rest, "/word_map/training"))
    return respond(error_reply(Status::NotFound("no route for " + path +
                                                " (a person's word map is trained at "
                                                "/api/v1/users/{id}/word_map/training)")));
  if (request.method != "POST") return respond(method_not_allowed(request, path, "POST"));
  return word_map_training(std::move(request), t, std::move(respond));
}

void Router::utterance_wav(const Request&, const Target& t, Respond respond) const {
  std::string_view name = std::string_view(t.path).substr(kUtterances.size());
  if (!ends_with(name, ".wav"))
    return respond(error_reply(Status::NotFound(
        "no route for " + t.path + " (a robot.say's audio is /api/v1/utterances/{seq}.wav)")));
  name.remove_suffix(4);
  std::int64_t seq = 0;
  auto [end, ec] = std::from_chars(name.data(), name.data() + name.size(), seq);
  if (name.empty() || ec != std::errc() || end != name.data() + name.size() || seq < 1)
    return respond(error_reply(Status::InvalidArgument(
        "an utterance's seq must be a positive integer, got '" + std::string(name) + "'",
        "/path/seq")));
  if (!t.query.empty())
    return respond(error_reply(bad_query(t.query.front().first, "is unknown (there are none)")));
  auto e = log_.get(seq);
  if (!e.ok()) {
    if (e.status().code() == Status::Code::kNotFound)
      return respond(error_reply(Status::NotFound("no event at seq " + std::to_string(seq))));
    return respond(error_reply(e.status()));
  }
  if (e->type != kRobotSay)
    return respond(error_reply(
        Status::InvalidArgument("event " + std::to_string(seq) + " is a " + e->type +
                                    ", not a robot.say: only what the " + "robot says has audio",
                                "/path/seq")));
  if (const auto text = e->payload.find("text");
      text != e->payload.end() && text->is_object() && text->contains("$erased"))
    return respond(error_reply(
        Status::NotFound("the robot.say at seq " + std::to_string(seq) +
                         " was erased with the person it named: its sentence and audio are gone")));
  RobotSay say;
  try {
    say = e->payload.get<RobotSay>();
  } catch (const nlohmann::json::exception& ex) {
    return respond(error_reply(Status::Corruption("the robot.say at seq " + std::to_string(seq) +
                                                  " does not decode: " + ex.what())));
  }
  if (!options_.speech) return respond(error_reply(no_service()));
  run_blocking_([this, seq, say = std::move(say), respond = std::move(respond)] {
    auto wav = options_.speech->render(say);
    if (!wav.ok())
      return respond(error_reply(wav.status().with_context("robot.say " + std::to_string(seq))));
    Reply r;
    r.content_type = "audio/wav";
    r.body = std::move(*wav);
    // An event never changes, so neither does its audio.
    r.headers.emplace_back("Cache-Control", "private, max-age=86400");
    r.headers.emplace_back("Content-Disposition",
                           "inline; filename=\"utterance-" + std::to_string(seq) + ".wav\"");
    respond(std::move(r));
  });
}

void Router::post_audio(Request request, const Target& t, Respond respond) const {
  RecogniseRequest rr;
  rr.source = "upload";
  std::optional<std::string> user;
  std::string person;  // the tracked person speaking, when the client knows it
  bool append = true;
  for (const auto& [name, value] : t.query) {
    if (name == "mode") {
      if (value != "domain" && value != "general" && value != "word" && value != "name")
        return respond(error_reply(
            bad_query(name, "must be domain, general, word or name, got '" + value + "'")));
      rr.mode = value;
    } else if (name == "user") {
      if (Status s = check_user(value, "/query/user"); !s.ok()) return respond(error_reply(s));
      user = value;
    } else if (name == "person") {
      if (value.empty() || value.size() > 64)
        return respond(error_reply(bad_query(name, "must be a tracked person's id")));
      person = value;
    } else if (name == "append") {
      if (value != "true" && value != "false")
        return respond(error_reply(bad_query(name, "must be true or false, got '" + value + "'")));
      append = value == "true";
    } else {
      return respond(
          error_reply(bad_query(name, "is unknown (known: mode, user, person, append)")));
    }
  }
  if (!options_.speech) return respond(error_reply(no_service()));
  run_blocking_([this, rr = std::move(rr), user = std::move(user), person = std::move(person),
                 append, source = source_of(request, "upload"), body = std::move(request.body),
                 respond = std::move(respond)]() mutable {
    auto heard = options_.speech->recognise_wav(body, rr);
    if (!heard.ok()) return respond(error_reply(as_client_error(heard.status())));
    if (heard->source.empty()) heard->source = rr.source;
    if (heard->person_id.empty()) heard->person_id = person;
    nlohmann::json utterance = *heard;
    if (!append) return respond(json_reply(200, {{"utterance", utterance}}));
    Event e;
    e.type = kSpeechUtterance;
    e.source = source;
    e.session = "upload";
    e.user_id = user;
    e.occurred_at = heard->start;
    e.payload = utterance;
    if (Status s = log_.catalogue().validate(e); !s.ok()) return respond(error_reply(s));
    Status s = log_.append_async(
        {std::move(e)}, [respond, utterance = std::move(utterance)](Result<AppendResult> r) {
          if (!r.ok()) return respond(error_reply(r.status()));
          respond(json_reply(200, {{"utterance", utterance}, {"seq", r->seqs.at(0)}}));
        });
    if (!s.ok()) respond(error_reply(s));
  });
}

void Router::word_map_training(Request request, const Target& t, Respond respond) const {
  const std::string user(word_map_user(t.path));
  if (Status s = check_user(user, "/path/user"); !s.ok()) return respond(error_reply(s));
  auto parsed_body = parse_object_body(request);
  if (!parsed_body.ok()) return respond(error_reply(parsed_body.status()));
  nlohmann::json body = std::move(*parsed_body);
  for (auto it = body.begin(); it != body.end(); ++it)
    if (it.key() != "recordings" && it.key() != "replace")
      return respond(error_reply(
          Status::InvalidArgument("unknown field '" + it.key() + "' (known: recordings, replace)",
                                  "/" + json_pointer_token(it.key()))));
  bool replace = false;
  if (body.contains("replace")) {
    if (!body["replace"].is_boolean())
      return respond(
          error_reply(Status::InvalidArgument("replace must be true or false", "/replace")));
    replace = body["replace"].get<bool>();
  }
  const auto rec = body.find("recordings");
  if (rec == body.end() || !rec->is_array() || rec->empty())
    return respond(error_reply(Status::InvalidArgument(
        "recordings must be a non-empty array of {prompt, wav_base64}", "/recordings")));
  if (rec->size() > kMaxRecordings)
    return respond(error_reply(
        Status::TooLarge("a training request holds at most " + std::to_string(kMaxRecordings) +
                         " recordings, got " + std::to_string(rec->size()))));
  std::vector<TrainingRecording> recordings;
  recordings.reserve(rec->size());
  for (size_t i = 0; i < rec->size(); ++i) {
    const nlohmann::json& r = (*rec)[i];
    const std::string at = "/recordings/" + std::to_string(i);
    if (!r.is_object())
      return respond(error_reply(
          Status::InvalidArgument("each recording must be an object {prompt, wav_base64}", at)));
    for (auto it = r.begin(); it != r.end(); ++it)
      if (it.key() != "prompt" && it.key() != "wav_base64")
        return respond(error_reply(
            Status::InvalidArgument("unknown field '" + it.key() + "' (known: prompt, wav_base64)",
                                    at + "/" + json_pointer_token(it.key()))));
    const auto prompt = r.find("prompt");
    if (prompt == r.end() || !prompt->is_string() || prompt->get_ref<const std::string&>().empty())
      return respond(error_reply(Status::InvalidArgument(
          "prompt must be the non-empty text that was read", at + "/prompt")));
    const auto wav = r.find("wav_base64");
    if (wav == r.end() || !wav->is_string())
      return respond(error_reply(Status::InvalidArgument(
          "wav_base64 must be the recording as base64 WAV bytes", at + "/wav_base64")));
    auto bytes = crypto::from_base64(wav->get_ref<const std::string&>());
    if (!bytes.ok())
      return respond(error_reply(Status::InvalidArgument(
          "wav_base64 is not base64: " + bytes.status().message(), at + "/wav_base64")));
    recordings.push_back({prompt->get<std::string>(), std::move(*bytes)});
  }
  if (!options_.speech) return respond(error_reply(no_service()));
  run_blocking_([this, user, replace, recordings = std::move(recordings),
                 respond = std::move(respond), source = source_of(request, "api")] {
    auto learned = options_.speech->train_word_map(user, recordings);
    if (!learned.ok()) return respond(error_reply(as_client_error(learned.status())));
    // The service's answer: {"entries": [profile.word_map payloads], "report": {...}}.
    std::vector<Event> batch;
    auto event = [&user, &source](nlohmann::json payload) {
      Event e;
      e.type = kProfileWordMap;
      e.source = source;
      e.session = "word_map_training";
      e.user_id = user;
      e.occurred_at = now_micros();
      e.payload = std::move(payload);
      return e;
    };
    if (replace) batch.push_back(event({{"op", "clear"}, {"trained_from", "prompts"}}));
    const nlohmann::json entries = learned->value("entries", nlohmann::json::array());
    if (!entries.is_array())
      return respond(error_reply(
          Status::Corruption("the speech service's word map entries are not an array")));
    for (const auto& entry : entries) batch.push_back(event(entry));
    for (size_t i = 0; i < batch.size(); ++i)
      if (Status s = log_.catalogue().validate(batch[i]); !s.ok())
        return respond(error_reply(s.with_context("learned entry " + std::to_string(i))));
    nlohmann::json reply = {{"user_id", user},
                            {"replace", replace},
                            {"entries", entries},
                            {"report", learned->value("report", nlohmann::json::object())}};
    if (batch.empty()) {
      reply["seqs"] = nlohmann::json::array();
      return respond(json_reply(201, reply));
    }
    Status s = log_.append_async(std::move(batch), [respond, reply](Result<AppendResult> r) {
      if (!r.ok()) return respond(error_reply(r.status()));
      nlohmann::json out = reply;
      out["seqs"] = r->seqs;
      respond(json_reply(201, out));
    });
    if (!s.ok()) respond(error_reply(s));
  });
}

}  // namespace hri::api
