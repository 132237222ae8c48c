// Writes small fakenect dumps for the source tests and the imaging benchmark, in the layout
// fakenect-record writes and Debian's fakenect library reads (see perception/sources/README.md):
// INDEX.txt plus d-<seconds>-<stamp>.pgm, r-<seconds>-<stamp>.ppm and a-<seconds>-<stamp>.dump.
#pragma once

#include <libfreenect.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace hri::test {

constexpr int kDumpW = 640, kDumpH = 480;

struct DumpFrame {
  double time_s = 0;               // the recording's clock, seconds
  std::vector<std::uint16_t> raw;  // 640x480 raw 11-bit disparity
  std::vector<std::uint8_t> rgb;   // 640x480x3, R G B
};

struct DumpOptions {
  bool big_endian = false;    // PGM samples big-endian (netpbm) instead of host order
  bool accelerometer = true;  // an a-*.dump line after each pair, as fakenect-record does
};

// Disparity stripes: column band b = u / 160 has raw value base + 100·b; rows 0..19 have no
// reading (2047).
inline std::vector<std::uint16_t> stripe_disparity(int base) {
  std::vector<std::uint16_t> d(static_cast<std::size_t>(kDumpW) * kDumpH);
  for (int v = 0; v < kDumpH; ++v)
    for (int u = 0; u < kDumpW; ++u)
      d[static_cast<std::size_t>(v) * kDumpW + u] =
          v < 20 ? 2047 : static_cast<std::uint16_t>(base + 100 * (u / 160));
  return d;
}

// A colour pattern: R = u mod 256, G = v mod 256, B = tag.
inline std::vector<std::uint8_t> pattern_rgb(int tag) {
  std::vector<std::uint8_t> c(static_cast<std::size_t>(kDumpW) * kDumpH * 3);
  for (int v = 0; v < kDumpH; ++v)
    for (int u = 0; u < kDumpW; ++u) {
      std::uint8_t* p = &c[(static_cast<std::size_t>(v) * kDumpW + u) * 3];
      p[0] = static_cast<std::uint8_t>(u % 256);
      p[1] = static_cast<std::uint8_t>(v % 256);
      p[2] = static_cast<std::uint8_t>(tag);
    }
  return c;
}

inline void write_dump(const std::string& dir, const std::vector<DumpFrame>& frames,
                       const DumpOptions& opt = {}) {
  namespace fs = std::filesystem;
  fs::create_directories(dir);
  std::ofstream index(fs::path(dir) / "INDEX.txt");
  unsigned stamp = 1000;
  auto name = [&](char type, double t, const char* ext) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%c-%f-%u.%s", type, t, stamp++, ext);
    return std::string(buf);
  };
  for (const DumpFrame& f : frames) {
    const std::string d = name('d', f.time_s, "pgm");
    {
      std::ofstream out(fs::path(dir) / d, std::ios::binary);
      out << "P5 640 480 65535\n";
      for (std::uint16_t s : f.raw) {
        const char b[2] = {static_cast<char>(opt.big_endian ? s >> 8 : s & 0xff),
                           static_cast<char>(opt.big_endian ? s & 0xff : s >> 8)};
        out.write(b, 2);
      }
    }
    const std::string r = name('r', f.time_s + 0.001, "ppm");
    {
      std::ofstream out(fs::path(dir) / r, std::ios::binary);
      out << "P6 640 480 255\n";
      out.write(reinterpret_cast<const char*>(f.rgb.data()),
                static_cast<std::streamsize>(f.rgb.size()));
    }
    index << d << "\n" << r << "\n";
    if (opt.accelerometer) {
      const std::string a = name('a', f.time_s + 0.002, "dump");
      freenect_raw_tilt_state st{};
      st.accelerometer_z = 819;
      std::ofstream out(fs::path(dir) / a, std::ios::binary);
      out.write(reinterpret_cast<const char*>(&st), sizeof st);
      index << a << "\n";
    }
  }
  if (!index) throw std::runtime_error("cannot write dump " + dir);
}

}  // namespace hri::test
