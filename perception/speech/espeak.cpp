#include "perception/speech/espeak.h"

#include <espeak-ng/speak_lib.h>

#include <algorithm>
#include <cctype>
#include <mutex>

namespace hri::speech {
namespace {

std::mutex& espeak_mutex() {
  static std::mutex m;
  return m;
}

struct SynthContext {
  std::vector<short> samples;
  struct Mark {
    int text_pos;  // 1-based character position
    int length;
    int audio_ms;
  };
  std::vector<Mark> words;
};

// The synthesis in progress; set and cleared under espeak_mutex().
SynthContext* g_ctx = nullptr;

int synth_callback(short* wav, int n, espeak_EVENT* events) {
  if (!g_ctx) return 1;
  if (wav && n > 0) g_ctx->samples.insert(g_ctx->samples.end(), wav, wav + n);
  for (espeak_EVENT* e = events; e && e->type != espeakEVENT_LIST_TERMINATED; ++e)
    if (e->type == espeakEVENT_WORD)
      g_ctx->words.push_back({e->text_position, e->length, e->audio_position});
  return 0;
}

// espeak-ng's output rate, initialising it on first use; -1 when it could not start. Call with
// espeak_mutex() held.
int engine_rate_locked() {
  static int sample_rate = 0;
  if (sample_rate == 0) {
    sample_rate =
        espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, nullptr, espeakINITIALIZE_DONT_EXIT);
    if (sample_rate <= 0) {
      sample_rate = -1;
    } else {
      espeak_SetSynthCallback(synth_callback);
    }
  }
  return sample_rate;
}

Status not_started() {
  return Status::Unavailable("espeak-ng could not start (espeak_Initialize failed)");
}

std::vector<EspeakWord> assign_words(const std::string& text,
                                     const std::vector<SynthContext::Mark>& events,
                                     double duration_s) {
  struct Token {
    std::size_t pos;
    std::string text;
  };
  std::vector<Token> tokens;
  for (std::size_t i = 0; i < text.size();) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    const std::size_t b = i;
    while (i < text.size() && !std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    if (i > b) tokens.push_back({b, text.substr(b, i - b)});
  }
  std::vector<SynthContext::Mark> marks;
  for (const auto& m : events)
    if (m.text_pos > 0 && static_cast<std::size_t>(m.text_pos - 1) < text.size())
      marks.push_back(m);
  std::vector<EspeakWord> out;
  for (std::size_t e = 0; e < marks.size(); ++e) {
    const std::size_t from = e == 0 ? 0 : static_cast<std::size_t>(marks[e].text_pos - 1);
    const std::size_t to =
        e + 1 < marks.size() ? static_cast<std::size_t>(marks[e + 1].text_pos - 1) : text.size();
    const double t0 = marks[e].audio_ms / 1000.0;
    const double t1 = e + 1 < marks.size() ? marks[e + 1].audio_ms / 1000.0 : duration_s;
    std::vector<const Token*> mine;
    double total = 0;
    for (const Token& tk : tokens)
      if (tk.pos >= from && tk.pos < to) mine.push_back(&tk), total += tk.text.size() + 1;
    double t = t0;
    for (const Token* tk : mine) {
      const double len = (t1 - t0) * (tk->text.size() + 1) / total;
      out.push_back({tk->text, t, std::max(t, t + len)});
      t += len;
    }
  }
  return out;
}

}  // namespace

Result<EspeakAudio> synthesize(const std::string& text, const std::string& voice, int rate_wpm) {
  std::lock_guard<std::mutex> lock(espeak_mutex());
  const int rate = engine_rate_locked();
  if (rate < 0) return not_started();
  if (espeak_SetVoiceByName(voice.c_str()) != EE_OK)
    return Status::InvalidArgument("espeak-ng has no voice '" + voice + "'", "/voice");
  espeak_SetParameter(espeakRATE, rate_wpm, 0);
  SynthContext ctx;
  g_ctx = &ctx;
  const espeak_ERROR err = espeak_Synth(text.c_str(), text.size() + 1, 0, POS_CHARACTER, 0,
                                        espeakCHARS_UTF8, nullptr, nullptr);
  g_ctx = nullptr;
  if (err != EE_OK) return Status::Unavailable("espeak-ng synthesis failed for '" + text + "'");
  EspeakAudio audio;
  audio.sample_rate = rate;
  audio.samples.assign(ctx.samples.begin(), ctx.samples.end());
  audio.words = assign_words(text, ctx.words, audio.duration_s());
  return audio;
}

Result<std::vector<EspeakVoice>> voices() {
  std::lock_guard<std::mutex> lock(espeak_mutex());
  if (engine_rate_locked() < 0) return not_started();
  std::vector<EspeakVoice> out;
  const espeak_VOICE** list = espeak_ListVoices(nullptr);
  for (const espeak_VOICE** v = list; v && *v; ++v) {
    EspeakVoice ev;
    if ((*v)->name) ev.name = (*v)->name;
    if ((*v)->identifier) ev.identifier = (*v)->identifier;
    // A priority byte, then a zero-terminated name, repeated; an empty name ends the list.
    for (const char* p = (*v)->languages; p && *p;) {
      const char* name = p + 1;
      if (!*name) break;
      ev.languages.emplace_back(name);
      p = name + ev.languages.back().size() + 1;
    }
    ev.gender = (*v)->gender == 1 ? "male" : (*v)->gender == 2 ? "female" : "";
    out.push_back(std::move(ev));
  }
  return out;
}

bool has_voice(const std::string& voice) {
  std::lock_guard<std::mutex> lock(espeak_mutex());
  if (engine_rate_locked() < 0) return false;
  return espeak_SetVoiceByName(voice.c_str()) == EE_OK;
}

Result<std::string> phonemes(const std::string& text, const std::string& voice) {
  std::lock_guard<std::mutex> lock(espeak_mutex());
  if (engine_rate_locked() < 0) return not_started();
  if (espeak_SetVoiceByName(voice.c_str()) != EE_OK)
    return Status::InvalidArgument("espeak-ng has no voice '" + voice + "'", "/voice");
  std::string out;
  const void* next = text.c_str();
  // Each call translates one clause and advances `next`; null at the end of the text.
  while (next != nullptr) {
    const char* ph = espeak_TextToPhonemes(&next, espeakCHARS_UTF8, 0);
    if (ph == nullptr) break;
    if (*ph) {
      if (!out.empty()) out += ' ';
      out += ph;
    }
  }
  return out;
}

}  // namespace hri::speech
