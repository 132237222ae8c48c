// Image files and bytes: PNG (libpng), JPEG (libjpeg-turbo) and binary PNM (P5, P6) read into
// cv::Mat, PNG written. OpenCV's own imgcodecs module does the same, but linking it loads ~110
// more shared libraries (GDAL, GDCM, Poppler, OpenEXR, x265, …) whose pages cost `hri serve`
// ~30 MB of resident memory for formats it never reads.
//
// Pixels are as cv::imread gives them for these files (tests/perception/vision/image_io_test
// compares every image of the shared datasets): colour is BGR; JPEG colour conversion is
// libjpeg's own (both use it); a JPEG's EXIF orientation is applied (a phone's photo comes out
// upright) except in kUnchanged mode. Thread: any (no shared state).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace hri::vision {

enum class ImageMode {
  kColour,     // CV_8UC3 BGR: grey expanded, alpha dropped, 16-bit samples scaled to 8
  kGrey,       // CV_8UC1: colour converted (JPEG: libjpeg's, as OpenCV; PNG and PPM:
               // cv::COLOR_BGR2GRAY, at most one level from what cv::imread gives)
  kUnchanged,  // as stored: CV_8UC1, CV_8UC3 (BGR), CV_8UC4 (BGRA) or their 16-bit forms
};

// Larger images are refused before anything is allocated: a JPEG or PNG header can declare
// 65535 x 65535 pixels (12 GB) in a few hundred bytes. 2^26 is 67 megapixels, past any camera.
constexpr long kMaxImagePixels = 1L << 26;

// An empty Mat when `bytes` are not a PNG, JPEG or binary PNM image, do not decode, or have
// more than kMaxImagePixels pixels.
cv::Mat decode_image(std::string_view bytes, ImageMode mode);
// An empty Mat when the file cannot be read or decoded.
cv::Mat read_image(const std::string& path, ImageMode mode);

// PNG of a CV_8UC1, CV_8UC3 (BGR), CV_8UC4 (BGRA), CV_16UC1 or CV_16UC3 image; zlib level
// `compression` 0..9 (1, as cv::imencode: fast). False (and `out` empty) for another type or a
// libpng failure.
bool encode_png(const cv::Mat& image, std::vector<std::uint8_t>& out, int compression = 1);
// encode_png, then the file written whole; false when either fails.
bool write_png(const std::string& path, const cv::Mat& image, int compression = 1);

}  // namespace hri::vision
