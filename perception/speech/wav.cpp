#include "perception/speech/wav.h"

#include <cstring>
#include <fstream>
#include <sstream>

namespace hri::speech {
namespace {

std::uint32_t le32(const char* p) {
  const auto* u = reinterpret_cast<const unsigned char*>(p);
  return u[0] | (u[1] << 8) | (u[2] << 16) | (static_cast<std::uint32_t>(u[3]) << 24);
}
std::uint16_t le16(const char* p) {
  const auto* u = reinterpret_cast<const unsigned char*>(p);
  return static_cast<std::uint16_t>(u[0] | (u[1] << 8));
}
void put32(std::string* s, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void put16(std::string* s, std::uint16_t v) {
  s->push_back(static_cast<char>(v & 0xff));
  s->push_back(static_cast<char>(v >> 8));
}

Status check_length(std::size_t frames, int rate, const WavLimits& limits) {
  if (frames == 0 && !limits.allow_empty) return Status::InvalidArgument("the audio is empty");
  const double seconds = static_cast<double>(frames) / rate;
  if (seconds > limits.max_duration_s) {
    std::ostringstream m;
    m << "the audio lasts " << seconds << " s; at most " << limits.max_duration_s
      << " s is accepted";
    return Status::TooLarge(m.str());
  }
  return Status::Ok();
}

}  // namespace

Result<Pcm> decode_wav(std::string_view bytes, const WavLimits& limits) {
  if (bytes.size() < 12 || std::memcmp(bytes.data(), "RIFF", 4) != 0 ||
      std::memcmp(bytes.data() + 8, "WAVE", 4) != 0) {
    return Status::InvalidArgument("not a WAV file (no RIFF/WAVE header)");
  }
  int channels = 0, rate = 0, bits = 0;
  bool have_fmt = false;
  const char* data = nullptr;
  std::size_t data_size = 0;
  std::size_t pos = 12;
  while (pos + 8 <= bytes.size()) {
    const char* chunk = bytes.data() + pos;
    const std::uint32_t size = le32(chunk + 4);
    const std::size_t body = pos + 8;
    if (size > bytes.size() - body) {
      // A data chunk whose size field is too large (a stream written without seeking back) is
      // common; other chunks that run past the end are a corrupt header.
      if (std::memcmp(chunk, "data", 4) != 0) {
        return Status::Corruption("WAV chunk '" + std::string(chunk, 4) + "' runs past the end");
      }
      data = chunk + 8;
      data_size = bytes.size() - body;
      break;
    }
    if (std::memcmp(chunk, "fmt ", 4) == 0) {
      if (size < 16) return Status::Corruption("WAV fmt chunk is shorter than 16 bytes");
      std::uint16_t format = le16(chunk + 8);
      channels = le16(chunk + 10);
      rate = static_cast<int>(le32(chunk + 12));
      bits = le16(chunk + 22);
      if (format == 0xfffe && size >= 40) format = le16(chunk + 8 + 24);  // EXTENSIBLE subformat
      if (format != 1) {
        return Status::InvalidArgument("WAV encoding " + std::to_string(format) +
                                       " is not supported; send PCM (format 1)");
      }
      have_fmt = true;
    } else if (std::memcmp(chunk, "data", 4) == 0) {
      data = chunk + 8;
      data_size = size;
    }
    pos = body + size + (size & 1);  // chunks are padded to even sizes
  }
  if (!have_fmt) return Status::Corruption("WAV file has no fmt chunk");
  if (data == nullptr) return Status::Corruption("WAV file has no data chunk");
  if (bits != 16) {
    return Status::InvalidArgument("WAV has " + std::to_string(bits) +
                                   "-bit samples; send 16-bit PCM");
  }
  if (channels != 1 && channels != 2) {
    return Status::InvalidArgument("WAV has " + std::to_string(channels) +
                                   " channels; send mono (or stereo)");
  }
  if (rate <= 0) return Status::Corruption("WAV sample rate is 0");
  if (limits.required_rate != 0 && rate != limits.required_rate) {
    return Status::InvalidArgument("WAV sample rate is " + std::to_string(rate) + " Hz; send " +
                                   std::to_string(limits.required_rate) + " Hz mono");
  }
  const std::size_t frames = data_size / (2u * static_cast<unsigned>(channels));
  if (Status s = check_length(frames, rate, limits); !s.ok()) return s;
  Pcm pcm;
  pcm.sample_rate = rate;
  pcm.channels = channels;
  pcm.samples.resize(frames);
  for (std::size_t i = 0; i < frames; ++i) {
    if (channels == 1) {
      pcm.samples[i] = static_cast<std::int16_t>(le16(data + 2 * i));
    } else {
      const int l = static_cast<std::int16_t>(le16(data + 4 * i));
      const int r = static_cast<std::int16_t>(le16(data + 4 * i + 2));
      pcm.samples[i] = static_cast<std::int16_t>((l + r) / 2);
    }
  }
  return pcm;
}

Result<Pcm> decode_raw(std::string_view bytes, int sample_rate, const WavLimits& limits) {
  if (sample_rate <= 0) return Status::InvalidArgument("raw audio needs a sample rate");
  if (limits.required_rate != 0 && sample_rate != limits.required_rate) {
    return Status::InvalidArgument("raw audio at " + std::to_string(sample_rate) +
                                   " Hz; the recogniser takes " +
                                   std::to_string(limits.required_rate) + " Hz");
  }
  const std::size_t frames = bytes.size() / 2;
  if (Status s = check_length(frames, sample_rate, limits); !s.ok()) return s;
  Pcm pcm;
  pcm.sample_rate = sample_rate;
  pcm.channels = 1;
  pcm.samples.resize(frames);
  for (std::size_t i = 0; i < frames; ++i) {
    pcm.samples[i] = static_cast<std::int16_t>(le16(bytes.data() + 2 * i));
  }
  return pcm;
}

Result<Pcm> read_audio_file(const std::string& path, const WavLimits& limits) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound("cannot open audio file " + path);
  std::ostringstream buf;
  buf << in.rdbuf();
  const std::string bytes = buf.str();
  const auto ends_with = [&](std::string_view suffix) {
    return path.size() >= suffix.size() &&
           path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  Result<Pcm> pcm = ends_with(".raw") || ends_with(".pcm")
                        ? decode_raw(bytes, kRecogniserRate, limits)
                        : decode_wav(bytes, limits);
  if (!pcm.ok()) return pcm.status().with_context(path);
  return pcm;
}

std::string encode_wav(const std::vector<std::int16_t>& samples, int sample_rate) {
  const auto data_size = static_cast<std::uint32_t>(samples.size() * 2);
  std::string out;
  out.reserve(44 + data_size);
  out += "RIFF";
  put32(&out, 36 + data_size);
  out += "WAVEfmt ";
  put32(&out, 16);
  put16(&out, 1);  // PCM
  put16(&out, 1);  // mono
  put32(&out, static_cast<std::uint32_t>(sample_rate));
  put32(&out, static_cast<std::uint32_t>(sample_rate * 2));
  put16(&out, 2);
  put16(&out, 16);
  out += "data";
  put32(&out, data_size);
  for (std::int16_t s : samples) put16(&out, static_cast<std::uint16_t>(s));
  return out;
}

}  // namespace hri::speech
