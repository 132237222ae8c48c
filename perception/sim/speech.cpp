#include "perception/sim/speech.h"

#include <espeak-ng/speak_lib.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <mutex>
#include <random>
#include <sstream>

namespace hri::sim {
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

// Windowed-sinc resampling (Hann window, 16 zero crossings each side, cut-off at 0.95 of the
// output Nyquist frequency).
std::vector<double> resample(const std::vector<short>& in, double from_hz, double to_hz) {
  const double ratio = from_hz / to_hz;
  const std::size_t n_out = static_cast<std::size_t>(std::floor(in.size() / ratio));
  const double cutoff = 0.95 * std::min(1.0, to_hz / from_hz);
  constexpr int kHalf = 16;
  const double half_width = kHalf / cutoff;
  std::vector<double> out(n_out);
  constexpr double kPi = 3.14159265358979323846;
  for (std::size_t i = 0; i < n_out; ++i) {
    const double t = i * ratio;
    const long lo = static_cast<long>(std::ceil(t - half_width));
    const long hi = static_cast<long>(std::floor(t + half_width));
    double acc = 0;
    for (long k = std::max(0l, lo); k <= std::min<long>(hi, static_cast<long>(in.size()) - 1);
         ++k) {
      const double x = k - t;
      const double s = std::abs(x) < 1e-9 ? 1.0 : std::sin(kPi * cutoff * x) / (kPi * cutoff * x);
      const double w = 0.5 + 0.5 * std::cos(kPi * x / half_width);
      acc += in[k] * cutoff * s * w;
    }
    out[i] = acc;
  }
  return out;
}

}  // namespace

Result<Speech> synthesize_speech(const std::string& text, const std::string& voice, int rate_wpm) {
  std::lock_guard<std::mutex> lock(espeak_mutex());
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
  if (sample_rate < 0)
    return Status::Unavailable("espeak-ng could not start (espeak_Initialize failed)");
  if (espeak_SetVoiceByName(voice.c_str()) != EE_OK)
    return Status::Unavailable("espeak-ng has no voice '" + voice + "'");
  espeak_SetParameter(espeakRATE, rate_wpm, 0);
  SynthContext ctx;
  g_ctx = &ctx;
  const espeak_ERROR err = espeak_Synth(text.c_str(), text.size() + 1, 0, POS_CHARACTER, 0,
                                        espeakCHARS_UTF8, nullptr, nullptr);
  g_ctx = nullptr;
  if (err != EE_OK) return Status::Unavailable("espeak-ng synthesis failed for '" + text + "'");
  Speech sp;
  std::vector<double> res = resample(ctx.samples, sample_rate, kSpeechRate);
  // Peak-normalise to about -8.7 dBFS so that noise at low SNR does not clip.
  double peak = 1;
  for (double v : res) peak = std::max(peak, std::abs(v));
  const double k = 12000.0 / peak;
  sp.samples.resize(res.size());
  for (std::size_t i = 0; i < res.size(); ++i)
    sp.samples[i] = static_cast<std::int16_t>(std::lround(res[i] * k));
  sp.duration_s = static_cast<double>(sp.samples.size()) / kSpeechRate;
  // Word times: espeak-ng's word events give each word's audio position (ms) and character
  // position. It joins some short words to a neighbour ("on the"), so the text's own words are
  // assigned to the event at or before them, and an event shared by several words is split
  // between them in proportion to their length plus one.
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
  for (const auto& m : ctx.words)
    if (m.text_pos > 0 && static_cast<std::size_t>(m.text_pos - 1) < text.size())
      marks.push_back(m);
  if (marks.empty()) {
    sp.words = estimate_words(text, sp.duration_s);
    return sp;
  }
  for (std::size_t e = 0; e < marks.size(); ++e) {
    const std::size_t from = e == 0 ? 0 : static_cast<std::size_t>(marks[e].text_pos - 1);
    const std::size_t to =
        e + 1 < marks.size() ? static_cast<std::size_t>(marks[e + 1].text_pos - 1) : text.size();
    const double t0 = marks[e].audio_ms / 1000.0;
    const double t1 = e + 1 < marks.size() ? marks[e + 1].audio_ms / 1000.0 : sp.duration_s;
    std::vector<const Token*> mine;
    double total = 0;
    for (const Token& tk : tokens)
      if (tk.pos >= from && tk.pos < to) mine.push_back(&tk), total += tk.text.size() + 1;
    double t = t0;
    for (const Token* tk : mine) {
      const double len = (t1 - t0) * (tk->text.size() + 1) / total;
      sp.words.push_back({tk->text, t, std::max(t, t + len)});
      t += len;
    }
  }
  return sp;
}

std::vector<std::int16_t> mix_noise(const std::vector<std::int16_t>& clean, double snr_db,
                                    const std::string& noise, std::uint64_t seed,
                                    double* actual_snr_db) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> nz(clean.size());
  if (noise == "pink") {
    // Paul Kellet's refined pink filter on white noise.
    double b0 = 0, b1 = 0, b2 = 0, b3 = 0, b4 = 0, b5 = 0, b6 = 0;
    for (double& v : nz) {
      const double w = g(rng);
      b0 = 0.99886 * b0 + w * 0.0555179;
      b1 = 0.99332 * b1 + w * 0.0750759;
      b2 = 0.96900 * b2 + w * 0.1538520;
      b3 = 0.86650 * b3 + w * 0.3104856;
      b4 = 0.55000 * b4 + w * 0.5329522;
      b5 = -0.7616 * b5 - w * 0.0168980;
      v = b0 + b1 + b2 + b3 + b4 + b5 + b6 + w * 0.5362;
      b6 = w * 0.115926;
    }
  } else {
    for (double& v : nz) v = g(rng);
  }
  double ps = 0, pn = 0;
  for (std::size_t i = 0; i < clean.size(); ++i) {
    ps += static_cast<double>(clean[i]) * clean[i];
    pn += nz[i] * nz[i];
  }
  const double scale = pn > 0 ? std::sqrt(ps / pn / std::pow(10.0, snr_db / 10.0)) : 0;
  std::vector<std::int16_t> mix(clean.size());
  double pe = 0;
  for (std::size_t i = 0; i < clean.size(); ++i) {
    const double v = std::clamp(std::round(clean[i] + scale * nz[i]), -32768.0, 32767.0);
    mix[i] = static_cast<std::int16_t>(v);
    const double e = v - clean[i];
    pe += e * e;
  }
  if (actual_snr_db) *actual_snr_db = pe > 0 ? 10 * std::log10(ps / pe) : 99.0;
  return mix;
}

std::vector<SpokenWord> estimate_words(const std::string& text, double duration_s) {
  std::istringstream in(text);
  std::vector<std::string> words;
  std::string w;
  double total = 0;
  while (in >> w) {
    words.push_back(w);
    total += w.size() + 1;
  }
  std::vector<SpokenWord> out;
  const double speak = std::max(0.0, duration_s - 0.25);
  double t = 0.1;
  for (const auto& word : words) {
    const double len = speak * (word.size() + 1) / total;
    out.push_back({word, t, t + len});
    t += len;
  }
  return out;
}

}  // namespace hri::sim
