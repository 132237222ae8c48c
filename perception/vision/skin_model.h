// The skin colour model of thesis 3.2.1: a 2-D histogram over the CIE Lab chrominance (a, b)
// of skin samples, normalised to sum 1 and smoothed with a 2-D Gaussian; p(a, b) is the
// probability of a colour under the skin distribution. Lab is OpenCV's 8-bit conversion
// (cv::cvtColor BGR2Lab: a and b in 0..255, 128 = neutral).
//
// The decision (is this pixel skin?) uses a second histogram of non-skin samples built the same
// way: a colour is skin when the likelihood ratio (p_skin(a,b) + eps) / (p_nonskin(a,b) + eps) is
// at least the model's threshold, which fit() chooses on its own samples by maximising F1. The
// skin probability p(a, b) itself (the thesis's model) is what probability_map() returns.
//
// Whole images go through a lookup table over quantised BGR (64 levels per channel, i.e. the
// top 6 bits; each cell holds the value for the cell's centre colour), built once per model, so
// a VGA frame costs one table read per pixel. probability() and is_skin() use the same table.
//
// Model files (JSON, perception/models/skin_lab_ab.json; written by to_json()):
//   {"format": "hri.skin_model.v1", "bins": N, "sigma_bins": s, "epsilon": e,
//    "threshold": t, "skin_histogram": [N*N], "nonskin_histogram": [N*N],   // index a_bin*N+b_bin
//    "attribution": "...", "provenance": {...}}
//
// Thread-safety: a SkinModel is immutable after construction (set_threshold aside); const
// methods may be called from any thread at the same time.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "perception/frame.h"
#include "storage/events/status.h"

namespace hri {

// One labelled colour sample (as in the UCI Skin Segmentation CSV).
struct SkinSample {
  std::uint8_t b = 0, g = 0, r = 0;
  bool skin = false;
};

// Reads a CSV with header `b,g,r,skin` and rows `B,G,R,C` where C is 1 (skin) or 2 (non-skin),
// the format of ../shared/data/skin-segmentation/skin_nonskin.csv. A malformed line gives
// InvalidArgument naming the file and line number; a missing file NotFound.
Result<std::vector<SkinSample>> read_skin_csv(const std::string& path);

// The documented seeded split used by `hri eval skin` and `hri skin-model`, by colour: a sample
// goes to the held-out part B when splitmix64(seed * 0x9E3779B97F4A7C15 + (b << 16 | g << 8 | r))
// % 100 < held_out_percent (default 30), else to the fitting part A. Splitting colours rather
// than rows matters: the UCI file repeats colours (183,793 rows, 43,258 distinct), so a row split
// would put most held-out samples' exact colours in the fitting part too.
bool skin_split_is_held_out(std::uint64_t seed, const SkinSample& s, int held_out_percent = 30);

struct SkinFitOptions {
  int bins = 64;            // histogram bins per axis over 0..255 (must divide 256)
  double sigma_bins = 1.0;  // Gaussian smoothing sigma, in bins
  double epsilon = 1e-6;    // added to both histograms in the likelihood ratio
};

// Confusion counts of a binary skin decision.
struct SkinCounts {
  std::int64_t tp = 0, fp = 0, tn = 0, fn = 0;
  double precision() const { return tp + fp ? static_cast<double>(tp) / (tp + fp) : 0.0; }
  double recall() const { return tp + fn ? static_cast<double>(tp) / (tp + fn) : 0.0; }
  double f1() const {
    const double p = precision(), r = recall();
    return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
  }
};

class SkinModel {
 public:
  // Builds both histograms from the samples and chooses the threshold that maximises F1 on them.
  // InvalidArgument when there are no skin or no non-skin samples, or bins does not divide 256.
  static Result<SkinModel> fit(const std::vector<SkinSample>& samples,
                               const SkinFitOptions& options = {});
  // Parses a model file's text; `name` is used in error messages.
  static Result<SkinModel> from_json(std::string_view text, std::string_view name);
  static Result<SkinModel> load(const std::string& path);
  // The model compiled into the binary (perception/models/skin_lab_ab.json). Parsed once.
  static Result<SkinModel> builtin();

  // The model file's text. `provenance_json` is a JSON object stored as "provenance".
  std::string to_json(const std::string& provenance_json = "{}") const;

  // p(a, b) of the colour under the skin histogram (sums to 1 over all bins).
  double probability(std::uint8_t b, std::uint8_t g, std::uint8_t r) const;
  double likelihood_ratio(std::uint8_t b, std::uint8_t g, std::uint8_t r) const;
  bool is_skin(std::uint8_t b, std::uint8_t g, std::uint8_t r) const;
  // The largest value of p(a, b), for rescaling maps for display.
  double max_probability() const { return max_probability_; }

  double threshold() const { return threshold_; }
  void set_threshold(double likelihood_ratio_threshold);
  int bins() const { return bins_; }
  double sigma_bins() const { return sigma_; }

  // Whole images, row-major BGR with `stride` bytes per row (0: width*3).
  // probability_map writes p(a, b) per pixel; skin_mask writes 255 for skin, 0 otherwise.
  void probability_map(const std::uint8_t* bgr, int width, int height, int stride,
                       float* out) const;
  void skin_mask(const std::uint8_t* bgr, int width, int height, int stride,
                 std::uint8_t* out) const;
  // The same for a whole frame: width*height values, row-major.
  std::vector<float> probability_map(const Frame& frame) const;
  std::vector<std::uint8_t> skin_mask(const Frame& frame) const;

  // Decides every sample with is_skin() and counts.
  SkinCounts evaluate(const std::vector<SkinSample>& samples) const;

 private:
  SkinModel() = default;
  void build_tables();
  static std::size_t lut_index(std::uint8_t b, std::uint8_t g, std::uint8_t r) {
    return (static_cast<std::size_t>(b >> 2) << 12) | (static_cast<std::size_t>(g >> 2) << 6) |
           static_cast<std::size_t>(r >> 2);
  }

  int bins_ = 64;
  double sigma_ = 1.0;
  double epsilon_ = 1e-6;
  double threshold_ = 1.0;
  double max_probability_ = 0;
  std::vector<double> skin_hist_, nonskin_hist_;  // bins_*bins_, each sums to 1
  // 64^3 tables indexed by lut_index(); shared between copies (immutable once built).
  std::shared_ptr<const std::vector<float>> prob_lut_, ratio_lut_;
  std::vector<std::uint8_t> mask_lut_;  // 255 where ratio >= threshold_
};

}  // namespace hri
