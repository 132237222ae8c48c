#include "server/speech_training.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include "perception/speech/wav.h"
#include "server/config.h"
#include "storage/event_log.h"
#include "storage/events/catalogue.h"

namespace hri {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::string audio_path(const std::string& dir, const std::string& name) {
  namespace fs = std::filesystem;
  if (fs::path(name).has_extension()) return (fs::path(dir) / name).string();
  for (const char* ext : {".wav", ".raw"}) {
    fs::path p = fs::path(dir) / (name + ext);
    if (fs::exists(p)) return p.string();
  }
  return (fs::path(dir) / (name + ".wav")).string();
}

}  // namespace

Result<std::vector<PromptRecording>> read_prompt_recordings(const std::string& prompts_file,
                                                            const std::string& audio_dir) {
  std::ifstream in(prompts_file);
  if (!in) return Status::NotFound("cannot open prompts file " + prompts_file);
  std::vector<PromptRecording> out;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    line = trim(line);
    if (line.empty() || line[0] == '#') continue;
    PromptRecording r;
    if (const auto tab = line.find('\t'); tab != std::string::npos) {
      r.name = trim(line.substr(0, tab));
      r.prompt = trim(line.substr(tab + 1));
    } else if (line.back() == ')' && line.rfind('(') != std::string::npos) {
      const auto open = line.rfind('(');
      r.name = trim(line.substr(open + 1, line.size() - open - 2));
      r.prompt = trim(line.substr(0, open));
    }
    if (r.name.empty() || r.prompt.empty()) {
      return Status::InvalidArgument(prompts_file + ":" + std::to_string(line_no) +
                                     ": expected 'NAME<TAB>PROMPT' or 'PROMPT (NAME)'");
    }
    auto pcm = speech::read_audio_file(audio_path(audio_dir, r.name));
    if (!pcm.ok()) return pcm.status();
    r.samples = std::move(pcm->samples);
    out.push_back(std::move(r));
  }
  if (out.empty()) return Status::InvalidArgument(prompts_file + " names no recording");
  return out;
}

std::set<std::string> vocabulary_keywords(const speech::Vocabulary& vocabulary) {
  std::set<std::string> out;
  for (const std::string& entry : vocabulary.keywords())
    for (const std::string& w : split_words(entry)) out.insert(w);
  return out;
}

Result<SpeechTraining> train_word_map(speech::Recognizer& recogniser,
                                      const std::vector<PromptRecording>& recordings,
                                      const std::set<std::string>& keywords,
                                      const WordMapLearnOptions& options) {
  std::vector<TrainingPair> pairs;
  nlohmann::json heard_report = nlohmann::json::array();
  for (const PromptRecording& r : recordings) {
    auto rec = recogniser.recognise(r.samples, speech::RecognitionMode::kDomain);
    if (!rec.ok()) return rec.status().with_context("recording " + r.name);
    TrainingPair pair;
    pair.prompt = split_words(r.prompt);
    nlohmann::json heard = nlohmann::json::array();
    for (const speech::RecognisedWord& w : rec->words) {
      SpokenWordEvent e;
      e.text = w.text;
      e.confidence = w.confidence;
      e.start = static_cast<Micros>(w.start_s * 1e6);
      e.end = static_cast<Micros>(w.end_s * 1e6);
      pair.heard.push_back(e);
      heard.push_back({{"text", w.text}, {"confidence", w.confidence}});
    }
    heard_report.push_back({{"name", r.name}, {"prompt", r.prompt}, {"heard", heard}});
    pairs.push_back(std::move(pair));
  }
  auto learning = learn_word_map(pairs, keywords, options);
  if (!learning.ok()) return learning.status();
  SpeechTraining t;
  t.learning = std::move(*learning);
  t.report = t.learning.to_json();
  t.report["recordings"] = std::move(heard_report);
  return t;
}

int speech_command(const std::vector<std::string>& args) {
  const char* usage =
      "usage: hri speech train --user U --prompts FILE --audio DIR [--db PATH] [--replace] "
      "[--dry-run]\n";
  if (args.empty() || args[0] != "train") {
    std::fputs(usage, stderr);
    return 2;
  }
  std::map<std::string, std::string> v;
  bool replace = false, dry_run = false;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--replace") {
      replace = true;
    } else if (a == "--dry-run") {
      dry_run = true;
    } else if ((a == "--user" || a == "--prompts" || a == "--audio" || a == "--db") &&
               i + 1 < args.size()) {
      v[a] = args[++i];
    } else {
      std::fprintf(stderr, "hri speech train: unknown or incomplete option '%s'\n%s", a.c_str(),
                   usage);
      return 2;
    }
  }
  for (const char* need : {"--user", "--prompts", "--audio"}) {
    if (!v.count(need)) {
      std::fprintf(stderr, "hri speech train: %s is required\n%s", need, usage);
      return 2;
    }
  }
  auto fail = [](const Status& s) {
    std::fprintf(stderr, "hri speech train: %s\n", s.to_string().c_str());
    return 1;
  };
  auto recordings = read_prompt_recordings(v["--prompts"], v["--audio"]);
  if (!recordings.ok()) return fail(recordings.status());
  auto vocabulary = speech::Vocabulary::builtin();
  if (!vocabulary.ok()) return fail(vocabulary.status());
  std::fprintf(stderr, "speech train: loading the recogniser\n");
  auto recogniser = speech::Recognizer::open({}, *vocabulary);
  if (!recogniser.ok()) return fail(recogniser.status());
  WordMapLearnOptions lo;
  lo.clear_first = replace;
  lo.trained_from = "prompts";
  std::fprintf(stderr, "speech train: decoding %zu recordings\n", recordings->size());
  auto trained = train_word_map(**recogniser, *recordings, vocabulary_keywords(*vocabulary), lo);
  if (!trained.ok()) return fail(trained.status());
  const WordMapLearning& l = trained->learning;
  for (const TrainingPairReport& p : l.pairs) {
    std::string prompt, heard;
    for (const auto& w : p.prompt) prompt += (prompt.empty() ? "" : " ") + w;
    for (const auto& w : p.heard) heard += (heard.empty() ? "" : " ") + w;
    std::printf("  \"%s\" heard \"%s\"\n", prompt.c_str(), heard.c_str());
  }
  for (const ProfileWordMap& e : l.entries) {
    if (e.op == "set")
      std::printf("map %s -> %s (%d of %d)\n", e.heard.c_str(), e.intended.c_str(), e.count, e.of);
  }
  std::printf("speech train: keywords=%d right_raw=%d right_mapped=%d entries=%zu\n", l.keywords,
              l.right_raw, l.right_mapped, l.entries.size());
  if (dry_run) return 0;

  LogOptions lo_log;
  lo_log.path = v.count("--db") ? v["--db"] : Config{}.db;
  auto log = EventLog::open(lo_log, Catalogue::builtin());
  if (!log.ok()) return fail(log.status());
  std::vector<Event> events;
  for (const ProfileWordMap& e : l.entries) {
    Event ev;
    ev.type = kProfileWordMap;
    ev.source = "hri speech train";
    ev.session = "speech-train";
    ev.user_id = v["--user"];
    ev.occurred_at = now_micros();
    ev.payload = e;
    events.push_back(std::move(ev));
  }
  if (!events.empty()) {
    auto r = (*log)->append(std::move(events));
    if (!r.ok()) return fail(r.status());
  }
  (*log)->close();
  std::printf("speech train: %zu profile.word_map events appended for %s to %s\n", l.entries.size(),
              v["--user"].c_str(), lo_log.path.c_str());
  return 0;
}

}  // namespace hri
