#include "perception/speech/recognizer.h"

#include <pocketsphinx.h>
#include <sphinxbase/err.h>
#include <sphinxbase/logmath.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <unordered_set>

#include "perception/speech/pronounce.h"

namespace hri::speech {
namespace {

constexpr const char* kDomain = "domain";
constexpr const char* kGeneral = "general";
constexpr const char* kPhones = "phones";
constexpr const char* kWord = "word";
constexpr const char* kName = "name";
// What people say before their name. fusion/people.cpp name_from_answer() strips the same.
constexpr const char* kNameLeadIns = "my name is | i am | i'm | it is | it's | call me | this is";
constexpr int kFramesPerSecond = 100;  // pocketsphinx's default -frate
// Acoustic scores in a search are in logmath units shifted right by SENSCR_SHIFT (10 bits).
constexpr double kSenscrScale = 1 << 10;

struct Segment {
  std::string text;
  int sf = 0, ef = 0;  // frames, inclusive
  double ascr = 0;     // nats, acoustic score of the segment
};

bool is_filler(const std::string& w) {
  return w.empty() || w == "(NULL)" || w[0] == '<' || w[0] == '[' || w[0] == '+' || w == "sil" ||
         w == "SIL";
}

// "the(2)" → "the".
std::string base_word(const char* w) {
  std::string s(w ? w : "");
  const auto p = s.find('(');
  if (p != std::string::npos && p > 0 && s.back() == ')') s.resize(p);
  return s;
}

std::vector<Segment> segments(ps_decoder_t* ps) {
  std::vector<Segment> out;
  logmath_t* lmath = ps_get_logmath(ps);
  for (ps_seg_t* seg = ps_seg_iter(ps); seg; seg = ps_seg_next(seg)) {
    Segment s;
    s.text = base_word(ps_seg_word(seg));
    ps_seg_frames(seg, &s.sf, &s.ef);
    int32 ascr = 0, lscr = 0, lback = 0;
    ps_seg_prob(seg, &ascr, &lscr, &lback);
    s.ascr = logmath_log_to_ln(lmath, ascr) * kSenscrScale;
    out.push_back(s);
  }
  return out;
}

// The phone loop's acoustic score over frames [sf, ef], each phone segment counted in
// proportion to its overlap.
double phone_score(const std::vector<Segment>& phones, int sf, int ef) {
  double total = 0;
  for (const auto& p : phones) {
    const int lo = std::max(sf, p.sf), hi = std::min(ef, p.ef);
    if (hi < lo) continue;
    total += p.ascr * (hi - lo + 1) / static_cast<double>(p.ef - p.sf + 1);
  }
  return total;
}

// The clip plus a seeded dither of -1/0/+1 LSB. Synthetic and gated audio has runs of exact
// zeros whose log energy (−∞, floored) throws off batch CMN: clean espeak-ng "pick up the red
// cup" decoded as "open" without it. pocketsphinx's own -dither reseeds only at ps_init, so the
// same clip would decode differently each time; this one starts from the same seed per clip
// (determinism, top of recognizer.h).
std::vector<std::int16_t> dithered(const std::vector<std::int16_t>& pcm) {
  std::vector<std::int16_t> out(pcm);
  std::uint32_t state = 0x9e3779b9u;
  for (auto& s : out) {
    state = state * 1664525u + 1013904223u;  // LCG (Numerical Recipes)
    const int d = static_cast<int>(state >> 30) % 3 - 1;
    s = static_cast<std::int16_t>(std::clamp(s + d, -32768, 32767));
  }
  return out;
}

// The decoder's configuration: `settings` (flag, value pairs) parsed by pocketsphinx.
cmd_ln_t* parse_config(const std::vector<std::pair<std::string, std::string>>& settings) {
  std::vector<std::string> args;
  for (const auto& [k, v] : settings) {
    args.push_back(k);
    args.push_back(v);
  }
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return cmd_ln_parse_r(nullptr, ps_args(), static_cast<int32>(argv.size()), argv.data(), TRUE);
}

}  // namespace

const char* mode_name(RecognitionMode mode) {
  switch (mode) {
    case RecognitionMode::kGeneral:
      return kGeneral;
    case RecognitionMode::kWord:
      return kWord;
    case RecognitionMode::kName:
      return kName;
    case RecognitionMode::kDomain:
      break;
  }
  return kDomain;
}

double ConfidenceModel::confidence(double llr_per_frame, double acoustic_per_frame) const {
  return 1.0 / (1.0 + std::exp(-(llr_weight * llr_per_frame + acoustic_weight * acoustic_per_frame +
                                 offset)));
}

ConfidenceModel ConfidenceModel::word_mode() {
  ConfidenceModel m;
  m.llr_weight = 0.612;
  m.acoustic_weight = 0.806;
  m.offset = 7.034;
  m.threshold = 0.23;
  return m;
}

std::vector<std::string> Recognition::accepted_text() const {
  std::vector<std::string> out;
  for (const auto& w : words) out.push_back(w.text);
  return out;
}

// Two decoders over the same acoustic model. `ps` holds the domain, word, name and phone-loop
// searches with a dictionary of just the words they use: it starts empty (/dev/null) and
// add_from_dictionary() copies each word's pronunciations in from cmudict when a vocabulary
// needs it (the whole of cmudict in memory is ~22 MB). `general`, the n-gram LM with all of
// cmudict (~65 + 22 MB more), is loaded on the first general-mode clip (ensure_general), so a
// server that never hears free speech never pays for it. Its words are scored against the
// phone loop of `ps`: with -compallsen both normalise each frame over all senones of the one
// acoustic model, so the two decoders' scores of the same frames compare.
struct Recognizer::Impl {
  RecognizerOptions options;
  std::vector<std::pair<std::string, std::string>> settings;  // of ps_init, -dict aside
  cmd_ln_t* config = nullptr;
  ps_decoder_t* ps = nullptr;
  cmd_ln_t* general_config = nullptr;
  ps_decoder_t* general = nullptr;  // nullptr until the first general-mode clip
  std::string vocabulary_id;
  std::vector<std::string> missing;
  std::vector<std::string> known;  // the vocabulary's words in the dictionary, sorted
  std::map<std::string, std::string> pronounced;  // words added from espeak-ng → their phones
  std::string word_search_id;  // vocabulary_id the `word` search was built for ("" = none)
  bool has_names = false;      // the `name` search exists

  ~Impl() {
    if (general) ps_free(general);
    if (general_config) cmd_ln_free_r(general_config);
    if (ps) ps_free(ps);
    if (config) cmd_ln_free_r(config);
  }

  // Copies into the decoder's dictionary cmudict's pronunciations (alternates "w(2)" too) of
  // those of `words` it does not hold yet, in one pass over the file.
  Status add_from_dictionary(const std::vector<std::string>& words) {
    std::unordered_set<std::string> wanted;
    for (const auto& w : words)
      if (!in_dictionary(w)) wanted.insert(w);
    if (wanted.empty()) return Status::Ok();
    std::ifstream in(options.dict_path);
    if (!in) return Status::Unavailable("cannot read the dictionary '" + options.dict_path + "'");
    for (std::string line; std::getline(in, line);) {
      const auto space = line.find(' ');
      if (space == std::string::npos || space == 0) continue;
      const std::string entry = line.substr(0, space);
      if (!wanted.count(base_word(entry.c_str())) || in_dictionary(entry)) continue;
      // An alternate before its base word is refused by pocketsphinx, and cmudict is sorted.
      ps_add_word(ps, entry.c_str(), line.c_str() + space + 1, FALSE);
    }
    return Status::Ok();
  }

  // The general decoder (see above), loaded now unless it is.
  // A failure leaves nothing behind, so the next general clip tries again.
  Status ensure_general() {
    if (general) return Status::Ok();
    auto all = settings;
    all.emplace_back("-dict", options.dict_path);
    general_config = parse_config(all);
    if (!general_config) return Status::Unavailable("pocketsphinx: bad configuration");
    general = ps_init(general_config);
    Status failed;
    if (!general)
      failed = Status::Unavailable("pocketsphinx could not load the dictionary '" +
                                   options.dict_path + "' for general mode");
    else if (ps_set_lm_file(general, kGeneral, options.lm_path.c_str()) < 0)
      failed = Status::Unavailable("pocketsphinx could not load the LM '" + options.lm_path + "'");
    if (failed.ok()) return failed;
    if (general) ps_free(general);
    cmd_ln_free_r(general_config);
    general = nullptr;
    general_config = nullptr;
    return failed;
  }

  bool in_dictionary(const std::string& w) {
    char* pron = ps_lookup_word(ps, w.c_str());
    if (!pron) return false;
    ckd_free(pron);
    return true;
  }

  // True when `w` is in the dictionary or could be added with espeak-ng's pronunciation.
  bool ensure_word(const std::string& w) {
    if (in_dictionary(w)) return true;
    // A word cmudict lacks (a name, a new object type): espeak-ng's pronunciation, in CMU phones,
    // added to the decoder's dictionary (pronounce.h). Only when even that fails is it left out.
    auto phones = cmu_pronunciation(w);
    if (!phones.ok() || ps_add_word(ps, w.c_str(), phones->c_str(), FALSE) < 0) return false;
    pronounced[w] = *phones;
    return true;
  }

  // The `name` search over `entries` (phrases allowed); entries with a word that cannot be
  // pronounced are left out. False when none is left (the search is then dropped).
  bool build_name_search(const std::vector<std::string>& entries) {
    std::string alternatives;
    for (const auto& entry : entries) {
      std::istringstream words(entry);
      bool ok = true;
      for (std::string w; ok && words >> w;) ok = ensure_word(w);
      if (ok) alternatives += (alternatives.empty() ? "(" : " | (") + entry + ")";
    }
    has_names = false;
    if (alternatives.empty()) return false;
    const std::string jsgf =
        std::string("#JSGF V1.0;\ngrammar hri_name;\n") +
        "public <utterance> = [<lead_in>] <name>;\n<lead_in> = " + kNameLeadIns +
        ";\n<name> = " + alternatives + ";\n";
    has_names = ps_set_jsgf_string(ps, kName, jsgf.c_str()) >= 0;
    return has_names;
  }

  // The `word` search (one word of `known`, fillers around it), rebuilt when the vocabulary
  // changed since it was last built.
  Status ensure_word_search() {
    if (word_search_id == vocabulary_id && !word_search_id.empty()) return Status::Ok();
    std::string jsgf = "#JSGF V1.0;\ngrammar hri_word;\npublic <utterance> = <word>;\n<word> = ";
    for (size_t i = 0; i < known.size(); ++i) jsgf += (i ? " | " : "") + known[i];
    jsgf += ";\n";
    if (ps_set_jsgf_string(ps, kWord, jsgf.c_str()) < 0)
      return Status::Unavailable("pocketsphinx rejected the one-word grammar");
    word_search_id = vocabulary_id;
    return Status::Ok();
  }

  // Runs one whole utterance through search `name`; the segments of its best path.
  Result<std::vector<Segment>> decode(ps_decoder_t* decoder, const char* name,
                                      const std::vector<std::int16_t>& pcm) {
    if (ps_set_search(decoder, name) < 0)
      return Status::Unavailable(std::string("pocketsphinx has no search '") + name + "'");
    if (ps_start_utt(decoder) < 0) return Status::Unavailable("pocketsphinx: ps_start_utt failed");
    // One call with full_utt: batch CMN over the clip, so the result does not depend on what
    // was decoded before (determinism; the event log is replayed).
    if (ps_process_raw(decoder, pcm.data(), pcm.size(), FALSE, TRUE) < 0) {
      ps_end_utt(decoder);
      return Status::Unavailable("pocketsphinx: ps_process_raw failed");
    }
    if (ps_end_utt(decoder) < 0) return Status::Unavailable("pocketsphinx: ps_end_utt failed");
    return segments(decoder);
  }
};

Recognizer::Recognizer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Recognizer::~Recognizer() = default;

Result<std::unique_ptr<Recognizer>> Recognizer::open(const RecognizerOptions& options,
                                                     const Vocabulary& vocabulary) {
  namespace fs = std::filesystem;
  const auto t0 = std::chrono::steady_clock::now();
  std::error_code ec;
  if (!fs::is_directory(options.hmm_dir, ec))
    return Status::Unavailable("pocketsphinx acoustic model folder '" + options.hmm_dir +
                               "' not found (Debian package pocketsphinx-en-us)");
  for (const std::string* f : {&options.dict_path, &options.phone_lm_path, &options.lm_path})
    if (!f->empty() && !fs::is_regular_file(*f, ec))
      return Status::Unavailable("pocketsphinx model file '" + *f +
                                 "' not found (Debian package pocketsphinx-en-us)");
  if (!options.log) err_set_logfp(nullptr);  // also silences cmd_ln_init's listing
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  // Chosen on the Speech Commands clips (README "Speech recognition"): -allphone_ci yes (a
  // context-independent phone loop: 0.06 s per clip instead of 7 s with triphones); -wip 1e-4,
  // -fillprob 0.3 (fewer words inserted on noise); -remove_noise no.
  // -remove_silence no: every frame is kept, so frame n is n/100 s into the clip.
  // -compallsen yes: all senones scored each frame, so the word search and the phone loop share
  // one per-frame normalisation and their acoustic scores can be compared.
  std::vector<std::pair<std::string, std::string>> settings = {
      {"-hmm", options.hmm_dir},
      {"-remove_silence", "no"},
      {"-dither", "no"},
      {"-compallsen", "yes"},
      {"-allphone_ci", "yes"},
      {"-remove_noise", "no"},
      {"-fillprob", "0.3"},
      {"-wip", "1e-4"},
      {"-logfn", options.log ? "/dev/stderr" : "/dev/null"}};
  for (const auto& [k, v] : options.extra_args) {
    if (k == "-dict") continue;  // options.dict_path
    auto it = std::find_if(settings.begin(), settings.end(),
                           [&k](const auto& kv) { return kv.first == k; });
    if (it != settings.end())
      it->second = v;
    else
      settings.emplace_back(k, v);
  }
  impl->settings = settings;
  // The domain decoder's dictionary starts empty (pocketsphinx needs a file; Impl above).
  settings.emplace_back("-dict", "/dev/null");
  impl->config = parse_config(settings);
  if (!impl->config) return Status::Unavailable("pocketsphinx: bad configuration");
  impl->ps = ps_init(impl->config);
  if (!impl->ps)
    return Status::Unavailable("pocketsphinx could not load the model in '" + options.hmm_dir +
                               "'");
  if (ps_set_allphone_file(impl->ps, kPhones, options.phone_lm_path.c_str()) < 0)
    return Status::Unavailable("pocketsphinx could not load the phone LM '" +
                               options.phone_lm_path + "'");
  std::unique_ptr<Recognizer> r(new Recognizer(std::move(impl)));
  if (Status s = r->set_vocabulary(vocabulary); !s.ok()) return s;
  r->load_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

Status Recognizer::set_vocabulary(const Vocabulary& vocabulary) {
  std::lock_guard lock(mutex_);
  // Every word the grammars below may use: the vocabulary's, its names' and the lead-ins'.
  std::vector<std::string> used = vocabulary.words();
  for (const auto& entry : vocabulary.name_entries()) {
    std::istringstream words(entry);
    for (std::string w; words >> w;) used.push_back(w);
  }
  {
    std::istringstream lead_ins(kNameLeadIns);
    for (std::string w; lead_ins >> w;)
      if (w != "|") used.push_back(w);
  }
  if (Status s = impl_->add_from_dictionary(used); !s.ok()) return s;
  std::vector<std::string> known, missing;
  for (const auto& w : vocabulary.words()) (impl_->ensure_word(w) ? known : missing).push_back(w);
  std::sort(known.begin(), known.end());
  if (known.empty())
    return Status::InvalidArgument("no word of the vocabulary is in the dictionary '" +
                                   impl_->options.dict_path + "'");
  // The command grammar (vocabulary.h), words missing from the dictionary left out.
  auto jsgf = vocabulary.grammar_jsgf(
      [&known](const std::string& w) { return std::binary_search(known.begin(), known.end(), w); });
  if (!jsgf.ok()) return jsgf.status();
  // The domain search reads its settings from the config when it is created (5prealpha
  // fsg_search_init and jsgf_build_fsg): the grammar's own decoder settings are set just for
  // that, then the previous values come back (the other searches keep the one-word settings).
  // The name search, a sentence grammar too, is built with them (`hri eval speech --data
  // names` on the list of 132 names it then had: 0.576 of them against 0.523 with the one-word
  // settings; 0.557 on the 131 of now).
  std::vector<std::pair<std::string, double>> saved;
  for (const auto& [k, v] : vocabulary.grammar.decoder) {
    saved.emplace_back(k, cmd_ln_float_r(impl_->config, k.c_str()));
    cmd_ln_set_float_r(impl_->config, k.c_str(), std::strtod(v.c_str(), nullptr));
  }
  const int rc = ps_set_jsgf_string(impl_->ps, kDomain, jsgf->c_str());
  if (rc >= 0) impl_->build_name_search(vocabulary.name_entries());
  for (auto it = saved.rbegin(); it != saved.rend(); ++it)
    cmd_ln_set_float_r(impl_->config, it->first.c_str(), it->second);
  if (rc < 0)
    return Status::InvalidArgument("pocketsphinx rejected the generated grammar (vocabulary " +
                                   vocabulary.id() + ")");
  impl_->vocabulary_id = vocabulary.id();
  impl_->missing = std::move(missing);
  impl_->known = std::move(known);  // for the `word` search (ensure_word_search)
  return Status::Ok();
}

std::vector<std::string> Recognizer::missing_words() const {
  std::lock_guard lock(mutex_);
  return impl_->missing;
}

std::map<std::string, std::string> Recognizer::pronounced_words() const {
  std::lock_guard lock(mutex_);
  return impl_->pronounced;
}

std::string Recognizer::vocabulary_id() const {
  std::lock_guard lock(mutex_);
  return impl_->vocabulary_id;
}

void Recognizer::set_confidence(const ConfidenceModel& model) {
  std::lock_guard lock(mutex_);
  impl_->options.confidence = model;
}

ConfidenceModel Recognizer::confidence_model() const {
  std::lock_guard lock(mutex_);
  return impl_->options.confidence;
}

void Recognizer::set_word_confidence(const ConfidenceModel& model) {
  std::lock_guard lock(mutex_);
  impl_->options.word_confidence = model;
}

ConfidenceModel Recognizer::word_confidence_model() const {
  std::lock_guard lock(mutex_);
  return impl_->options.word_confidence;
}

Result<Recognition> Recognizer::recognise(const std::vector<std::int16_t>& samples,
                                          RecognitionMode mode) {
  if (samples.empty()) return Status::InvalidArgument("empty audio: no samples to recognise");
  if (samples.size() < 1600)
    return Status::InvalidArgument("audio of " + std::to_string(samples.size()) +
                                   " samples is shorter than 0.1 s");
  std::lock_guard lock(mutex_);
  if (mode == RecognitionMode::kGeneral && impl_->options.lm_path.empty())
    return Status::NotSupported("general mode needs an LM (RecognizerOptions::lm_path)");
  if (mode == RecognitionMode::kName && !impl_->has_names)
    return Status::NotSupported("name mode needs names in the vocabulary (class 'names')");
  if (mode == RecognitionMode::kWord)
    if (Status s = impl_->ensure_word_search(); !s.ok()) return s;
  ps_decoder_t* decoder = impl_->ps;
  if (mode == RecognitionMode::kGeneral) {
    if (Status s = impl_->ensure_general(); !s.ok()) return s;
    general_loaded_ = true;
    decoder = impl_->general;
  }
  const auto pcm = dithered(samples);
  auto words = impl_->decode(decoder, mode_name(mode), pcm);
  if (!words.ok()) return words.status();
  auto phones = impl_->decode(impl_->ps, kPhones, pcm);
  if (!phones.ok()) return phones.status();
  Recognition r;
  r.mode = mode;
  r.vocabulary_id = mode == RecognitionMode::kGeneral ? "" : impl_->vocabulary_id;
  r.duration_s = static_cast<double>(samples.size()) / 16000.0;
  const ConfidenceModel& cm =
      mode == RecognitionMode::kWord ? impl_->options.word_confidence : impl_->options.confidence;
  for (const auto& s : *words) {
    if (is_filler(s.text)) continue;
    RecognisedWord w;
    w.text = s.text;
    w.start_s = static_cast<double>(s.sf) / kFramesPerSecond;
    w.end_s = static_cast<double>(s.ef + 1) / kFramesPerSecond;
    w.frames = s.ef - s.sf + 1;
    w.llr_per_frame = (s.ascr - phone_score(*phones, s.sf, s.ef)) / std::max(1, w.frames);
    w.acoustic_per_frame = s.ascr / std::max(1, w.frames);
    w.confidence = cm.confidence(w.llr_per_frame, w.acoustic_per_frame);
    (w.confidence >= cm.threshold ? r.words : r.rejected).push_back(w);
  }
  return r;
}

}  // namespace hri::speech
