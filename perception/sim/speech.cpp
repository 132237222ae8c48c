#include "perception/sim/speech.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

#include "perception/speech/espeak.h"

namespace hri::sim {
namespace {

// Windowed-sinc resampling (Hann window, 16 zero crossings each side, cut-off at 0.95 of the
// output Nyquist frequency).
std::vector<double> resample(const std::vector<std::int16_t>& in, double from_hz, double to_hz) {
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
  auto audio = speech::synthesize(text, voice, rate_wpm);
  if (!audio.ok()) {
    // The simulator reports a missing voice as it reports a missing engine: speech it cannot
    // make (the scenario falls back to estimated word times).
    if (audio.status().code() == Status::Code::kInvalidArgument)
      return Status::Unavailable(audio.status().message());
    return audio.status();
  }
  Speech sp;
  std::vector<double> res = resample(audio->samples, audio->sample_rate, kSpeechRate);
  // Peak-normalise to about -8.7 dBFS so that noise at low SNR does not clip.
  double peak = 1;
  for (double v : res) peak = std::max(peak, std::abs(v));
  const double k = 12000.0 / peak;
  sp.samples.resize(res.size());
  for (std::size_t i = 0; i < res.size(); ++i)
    sp.samples[i] = static_cast<std::int16_t>(std::lround(res[i] * k));
  sp.duration_s = static_cast<double>(sp.samples.size()) / kSpeechRate;
  if (audio->words.empty()) {
    sp.words = estimate_words(text, sp.duration_s);
    return sp;
  }
  // espeak.h's word times; the last word ends with the resampled clip (a fraction of a sample
  // shorter than espeak-ng's own).
  for (const auto& w : audio->words)
    sp.words.push_back(
        {w.word, std::min(w.start_s, sp.duration_s), std::min(w.end_s, sp.duration_s)});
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
