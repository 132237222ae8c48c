#include "perception/vision/image_io.h"

// clang-format off
#include <cstdio>  // before jpeglib.h, which uses FILE
#include <csetjmp>
#include <jpeglib.h>
#include <png.h>
// clang-format on

#include <algorithm>
#include <cctype>
#include <cstring>
#include <fstream>
#include <iterator>
#include <opencv2/imgproc.hpp>

namespace hri::vision {
namespace {

// ---- JPEG ----
// libjpeg reports a fatal error by calling error_exit, which must not return: it jumps back to
// decode_jpeg's setjmp. Between the two only libjpeg's C frames run, and decode_jpeg's own
// objects are declared before the setjmp, so the jump skips no destructor.
struct JpegError {
  jpeg_error_mgr mgr;
  std::jmp_buf jump;
};

void jpeg_fail(j_common_ptr info) {
  std::longjmp(reinterpret_cast<JpegError*>(info->err)->jump, 1);
}
void jpeg_quiet(j_common_ptr, int) {}  // warnings (a corrupt but decodable stream) are not shown

// The orientation tag (0x0112) of an APP1 Exif block, 1 (as stored) when there is none.
int exif_orientation(const unsigned char* p, std::size_t n) {
  if (n < 14 || std::memcmp(p, "Exif\0\0", 6)) return 1;
  p += 6, n -= 6;  // the TIFF header
  const bool little = p[0] == 'I';
  auto u16 = [&](std::size_t at) -> unsigned {
    return at + 2 > n ? 0 : little ? p[at] | p[at + 1] << 8 : p[at] << 8 | p[at + 1];
  };
  auto u32 = [&](std::size_t at) -> std::size_t {
    return at + 4 > n ? n
           : little   ? (std::size_t{u16(at + 2)} << 16 | u16(at))
                      : (std::size_t{u16(at)} << 16 | u16(at + 2));
  };
  const std::size_t ifd = u32(4);
  const unsigned entries = u16(ifd);
  for (unsigned k = 0; k < entries; ++k) {
    const std::size_t e = ifd + 2 + 12 * std::size_t{k};
    if (e + 12 > n) break;
    if (u16(e) == 0x0112) return static_cast<int>(u16(e + 8));
  }
  return 1;
}

// Turns an image stored with EXIF orientation `o` upright, as OpenCV's imread does.
void apply_orientation(cv::Mat& m, int o) {
  if (o >= 5 && o <= 8) cv::transpose(m, m);
  switch (o) {
    case 2:
    case 6:
      cv::flip(m, m, 1);
      break;  // horizontally
    case 3:
    case 7:
      cv::flip(m, m, -1);
      break;  // both
    case 4:
    case 8:
      cv::flip(m, m, 0);
      break;  // vertically
    default:
      break;
  }
}

cv::Mat decode_jpeg(std::string_view bytes, ImageMode mode) {
  cv::Mat out;
  jpeg_decompress_struct info;
  JpegError err;
  info.err = jpeg_std_error(&err.mgr);
  err.mgr.error_exit = jpeg_fail;
  err.mgr.emit_message = jpeg_quiet;
  if (setjmp(err.jump)) {
    jpeg_destroy_decompress(&info);
    out.release();
    return out;
  }
  jpeg_create_decompress(&info);
  jpeg_mem_src(&info, reinterpret_cast<const unsigned char*>(bytes.data()),
               static_cast<unsigned long>(bytes.size()));
  jpeg_save_markers(&info, JPEG_APP0 + 1, 0xffff);  // Exif (its orientation)
  jpeg_read_header(&info, TRUE);
  if (info.num_components == 4 ||  // CMYK (Adobe): not read
      static_cast<long>(info.image_width) * static_cast<long>(info.image_height) >
          kMaxImagePixels) {
    jpeg_destroy_decompress(&info);
    return out;
  }
  // As OpenCV's JPEG decoder: libjpeg converts to BGR or to grey itself.
  const bool grey = mode == ImageMode::kGrey ||
                    (mode == ImageMode::kUnchanged && info.jpeg_color_space == JCS_GRAYSCALE);
  info.out_color_space = grey ? JCS_GRAYSCALE : JCS_EXT_BGR;
  jpeg_start_decompress(&info);
  out.create(static_cast<int>(info.output_height), static_cast<int>(info.output_width),
             grey ? CV_8UC1 : CV_8UC3);
  while (info.output_scanline < info.output_height) {
    JSAMPROW row = out.ptr<unsigned char>(static_cast<int>(info.output_scanline));
    jpeg_read_scanlines(&info, &row, 1);
  }
  int orientation = 1;
  for (jpeg_saved_marker_ptr m = info.marker_list; m; m = m->next)
    if (m->marker == JPEG_APP0 + 1) orientation = exif_orientation(m->data, m->data_length);
  jpeg_finish_decompress(&info);
  jpeg_destroy_decompress(&info);
  if (mode != ImageMode::kUnchanged) apply_orientation(out, orientation);  // as cv::imread
  return out;
}

// ---- PNG ----
struct PngReader {
  std::string_view bytes;
  std::size_t at = 0;
};

void png_read_bytes(png_structp png, png_bytep data, png_size_t n) {
  auto* r = static_cast<PngReader*>(png_get_io_ptr(png));
  if (r->bytes.size() - r->at < n) png_error(png, "truncated");
  std::memcpy(data, r->bytes.data() + r->at, n);
  r->at += n;
}

// libpng's errors jump back to the caller's setjmp (png_jmpbuf), warnings are not shown.
[[noreturn]] void png_fail(png_structp png, png_const_charp) { png_longjmp(png, 1); }
void png_quiet(png_structp, png_const_charp) {}

cv::Mat decode_png(std::string_view bytes, ImageMode mode) {
  // Everything with a destructor is declared before the setjmp (see JpegError).
  cv::Mat raw;
  std::vector<png_bytep> rows;
  PngReader reader{bytes, 0};
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, png_fail, png_quiet);
  if (!png) return raw;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    return raw;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return cv::Mat();
  }
  png_set_read_fn(png, &reader, png_read_bytes);
  png_read_info(png, info);
  if (static_cast<long>(png_get_image_width(png, info)) *
          static_cast<long>(png_get_image_height(png, info)) >
      kMaxImagePixels)
    png_error(png, "too large");
  const int bit_depth = png_get_bit_depth(png, info);
  const int type = png_get_color_type(png, info);
  // Samples of 1, 2 or 4 bits and palettes become 8-bit grey or RGB; transparency an alpha.
  if (type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (type == PNG_COLOR_TYPE_GRAY && bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  const bool keep16 = bit_depth == 16 && mode == ImageMode::kUnchanged;
  if (bit_depth == 16) {
    if (keep16)
      png_set_swap(png);  // PNG is big-endian
    else
      png_set_strip_16(png);
  }
  if (mode != ImageMode::kUnchanged) png_set_strip_alpha(png);
  png_set_bgr(png);
  png_read_update_info(png, info);
  const int channels = png_get_channels(png, info);
  if (channels < 1 || channels > 4) png_error(png, "channels");
  // Grey with alpha, the one layout cv::Mat has no BGR order for: the alpha goes, as OpenCV.
  const int depth = keep16 ? CV_16U : CV_8U;
  raw.create(static_cast<int>(png_get_image_height(png, info)),
             static_cast<int>(png_get_image_width(png, info)), CV_MAKETYPE(depth, channels));
  rows.resize(static_cast<std::size_t>(raw.rows));
  for (int y = 0; y < raw.rows; ++y) rows[static_cast<std::size_t>(y)] = raw.ptr(y);
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  if (channels == 2) cv::extractChannel(raw, raw, 0);
  if (mode == ImageMode::kColour && raw.channels() == 1) cv::cvtColor(raw, raw, cv::COLOR_GRAY2BGR);
  if (mode == ImageMode::kGrey && raw.channels() == 3) cv::cvtColor(raw, raw, cv::COLOR_BGR2GRAY);
  return raw;
}

struct PngWriter {
  std::vector<std::uint8_t>* out;
};

void png_write_bytes(png_structp png, png_bytep data, png_size_t n) {
  auto* w = static_cast<PngWriter*>(png_get_io_ptr(png));
  w->out->insert(w->out->end(), data, data + n);
}

void png_flush_nothing(png_structp) {}

// ---- PNM (binary P5 grey, P6 RGB; maxval up to 65535) ----
cv::Mat decode_pnm(std::string_view bytes, ImageMode mode) {
  std::size_t at = 2;
  auto number = [&]() -> long {
    for (;;) {  // whitespace and comments
      while (at < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[at]))) ++at;
      if (at < bytes.size() && bytes[at] == '#') {
        while (at < bytes.size() && bytes[at] != '\n') ++at;
        continue;
      }
      break;
    }
    long v = -1;
    while (at < bytes.size() && std::isdigit(static_cast<unsigned char>(bytes[at])) && v < 1 << 20)
      v = (v < 0 ? 0 : v * 10) + (bytes[at++] - '0');
    return v;
  };
  const int channels = bytes[1] == '5' ? 1 : 3;
  const long w = number(), h = number(), maxval = number();
  if (w <= 0 || h <= 0 || maxval <= 0 || maxval > 65535 || w > 1 << 16 || h > 1 << 16 ||
      w * h > kMaxImagePixels)
    return {};
  ++at;  // the one whitespace character after maxval
  const int sample = maxval > 255 ? 2 : 1;
  const std::size_t need = static_cast<std::size_t>(w) * static_cast<std::size_t>(h) *
                           static_cast<std::size_t>(channels * sample);
  if (at > bytes.size() || bytes.size() - at < need) return {};
  cv::Mat raw(static_cast<int>(h), static_cast<int>(w),
              CV_MAKETYPE(sample == 2 ? CV_16U : CV_8U, channels));
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data() + at);
  if (sample == 1) {
    std::memcpy(raw.data, p, need);
  } else {
    auto* q = reinterpret_cast<std::uint16_t*>(raw.data);
    for (std::size_t i = 0; i < need / 2; ++i)
      q[i] = static_cast<std::uint16_t>(p[2 * i] << 8 | p[2 * i + 1]);  // big-endian
  }
  if (channels == 3) cv::cvtColor(raw, raw, cv::COLOR_RGB2BGR);
  if (sample == 2 && mode != ImageMode::kUnchanged) raw.convertTo(raw, CV_8U, 255.0 / maxval);
  if (mode == ImageMode::kColour && channels == 1) cv::cvtColor(raw, raw, cv::COLOR_GRAY2BGR);
  if (mode == ImageMode::kGrey && channels == 3) cv::cvtColor(raw, raw, cv::COLOR_BGR2GRAY);
  return raw;
}

}  // namespace

cv::Mat decode_image(std::string_view bytes, ImageMode mode) {
  if (bytes.size() >= 8 && !std::memcmp(bytes.data(), "\x89PNG\r\n\x1a\n", 8))
    return decode_png(bytes, mode);
  if (bytes.size() >= 3 && !std::memcmp(bytes.data(), "\xff\xd8\xff", 3))
    return decode_jpeg(bytes, mode);
  if (bytes.size() >= 3 && bytes[0] == 'P' && (bytes[1] == '5' || bytes[1] == '6') &&
      std::isspace(static_cast<unsigned char>(bytes[2])))
    return decode_pnm(bytes, mode);
  return {};
}

cv::Mat read_image(const std::string& path, ImageMode mode) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return {};
  return decode_image(bytes, mode);
}

bool encode_png(const cv::Mat& image, std::vector<std::uint8_t>& out, int compression) {
  out.clear();
  if (image.channels() != 1 && image.channels() != 3 && image.channels() != 4) return false;
  if ((image.depth() != CV_8U && image.depth() != CV_16U) || image.empty()) return false;
  PngWriter writer{&out};
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, png_fail, png_quiet);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    out.clear();
    return false;
  }
  png_set_write_fn(png, &writer, png_write_bytes, png_flush_nothing);
  png_set_compression_level(png, std::clamp(compression, 0, 9));
  const int colour = image.channels() == 1   ? PNG_COLOR_TYPE_GRAY
                     : image.channels() == 3 ? PNG_COLOR_TYPE_RGB
                                             : PNG_COLOR_TYPE_RGB_ALPHA;
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.cols),
               static_cast<png_uint_32>(image.rows), image.depth() == CV_16U ? 16 : 8, colour,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (image.channels() >= 3) png_set_bgr(png);
  if (image.depth() == CV_16U) png_set_swap(png);
  for (int y = 0; y < image.rows; ++y)
    png_write_row(png, const_cast<png_bytep>(image.ptr(y)));  // libpng only reads the row
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

bool write_png(const std::string& path, const cv::Mat& image, int compression) {
  std::vector<std::uint8_t> bytes;
  if (!encode_png(image, bytes, compression)) return false;
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  f.close();
  return f.good();
}

}  // namespace hri::vision
