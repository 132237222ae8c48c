#include "perception/vision/skin_model.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "storage/events/embedded_file.h"

namespace hri {

extern const EmbeddedFile kEmbeddedModels[];

namespace {

constexpr int kLutLevels = 64;  // per BGR channel
constexpr const char* kFormat = "hri.skin_model.v1";
constexpr const char* kBuiltinName = "skin_lab_ab.json";

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Parses a whole non-negative number in [0, 255] from s; false when it is not one.
bool parse_byte(std::string_view s, std::uint8_t* out) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  if (s.empty() || s.size() > 3) return false;
  int v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  if (v > 255) return false;
  *out = static_cast<std::uint8_t>(v);
  return true;
}

// Normalises to sum 1 (no-op on an all-zero histogram).
void normalise(std::vector<double>& h) {
  double sum = 0;
  for (double v : h) sum += v;
  if (sum > 0)
    for (double& v : h) v /= sum;
}

void smooth(std::vector<double>& h, int bins, double sigma) {
  if (sigma <= 0) return;
  cv::Mat m(bins, bins, CV_64F, h.data());
  const int k = 2 * static_cast<int>(std::ceil(3 * sigma)) + 1;
  cv::GaussianBlur(m, m, cv::Size(k, k), sigma, sigma, cv::BORDER_CONSTANT);
  normalise(h);
}

}  // namespace

bool skin_split_is_held_out(std::uint64_t seed, const SkinSample& s, int held_out_percent) {
  const std::uint64_t colour = (std::uint64_t{s.b} << 16) | (std::uint64_t{s.g} << 8) | s.r;
  return static_cast<int>(splitmix64(seed * 0x9E3779B97F4A7C15ull + colour) % 100) <
         held_out_percent;
}

Result<std::vector<SkinSample>> read_skin_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot open skin samples file '" + path + "'");
  std::vector<SkinSample> out;
  std::string line;
  std::int64_t line_no = 0;
  auto bad = [&](const std::string& why) {
    return Status::InvalidArgument(path + ":" + std::to_string(line_no) + ": " + why + " ('" +
                                   line.substr(0, 60) + "')");
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line_no == 1) {
      std::string h;
      for (char c : line)
        if (c != ' ') h += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (h != "b,g,r,skin") return bad("expected the header 'b,g,r,skin'");
      continue;
    }
    if (line.empty()) continue;
    std::string_view s(line);
    std::array<std::string_view, 4> f;
    int n = 0;
    while (n < 4) {
      const auto comma = s.find(',');
      f[n++] = s.substr(0, comma);
      if (comma == std::string_view::npos) {
        s = {};
        break;
      }
      s.remove_prefix(comma + 1);
    }
    if (n != 4 || !s.empty()) return bad("expected 4 comma-separated fields b,g,r,skin");
    SkinSample x;
    std::uint8_t cls = 0;
    if (!parse_byte(f[0], &x.b) || !parse_byte(f[1], &x.g) || !parse_byte(f[2], &x.r))
      return bad("b, g and r must be whole numbers 0..255");
    if (!parse_byte(f[3], &cls) || (cls != 1 && cls != 2))
      return bad("skin must be 1 (skin) or 2 (non-skin)");
    x.skin = cls == 1;
    out.push_back(x);
  }
  if (line_no == 0) return Status::InvalidArgument(path + ": empty file (no header)");
  return out;
}

Result<SkinModel> SkinModel::fit(const std::vector<SkinSample>& samples,
                                 const SkinFitOptions& options) {
  if (options.bins < 2 || options.bins > 256 || 256 % options.bins != 0)
    return Status::InvalidArgument("skin model bins must divide 256, not " +
                                   std::to_string(options.bins));
  SkinModel m;
  m.bins_ = options.bins;
  m.sigma_ = options.sigma_bins;
  m.epsilon_ = options.epsilon;
  const int n = m.bins_, width = 256 / n;
  m.skin_hist_.assign(static_cast<std::size_t>(n) * n, 0.0);
  m.nonskin_hist_.assign(static_cast<std::size_t>(n) * n, 0.0);
  // One Lab conversion for all samples.
  cv::Mat bgr(1, static_cast<int>(samples.size()), CV_8UC3), lab;
  for (std::size_t i = 0; i < samples.size(); ++i)
    bgr.at<cv::Vec3b>(0, static_cast<int>(i)) = {samples[i].b, samples[i].g, samples[i].r};
  std::int64_t n_skin = 0, n_non = 0;
  if (!samples.empty()) cv::cvtColor(bgr, lab, cv::COLOR_BGR2Lab);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const cv::Vec3b p = lab.at<cv::Vec3b>(0, static_cast<int>(i));
    const std::size_t idx = static_cast<std::size_t>(p[1] / width) * n + p[2] / width;
    (samples[i].skin ? m.skin_hist_ : m.nonskin_hist_)[idx] += 1;
    (samples[i].skin ? n_skin : n_non)++;
  }
  if (n_skin == 0 || n_non == 0)
    return Status::InvalidArgument("skin model fit needs both skin and non-skin samples (got " +
                                   std::to_string(n_skin) + " skin, " + std::to_string(n_non) +
                                   " non-skin)");
  normalise(m.skin_hist_);
  normalise(m.nonskin_hist_);
  smooth(m.skin_hist_, n, m.sigma_);
  smooth(m.nonskin_hist_, n, m.sigma_);
  m.build_tables();

  // Threshold: sweep the ratios seen on the samples (through the same table the model uses)
  // and keep the one with the highest F1 on them.
  std::vector<std::pair<float, bool>> scored;
  scored.reserve(samples.size());
  for (const auto& s : samples)
    scored.emplace_back((*m.ratio_lut_)[lut_index(s.b, s.g, s.r)], s.skin);
  std::sort(scored.begin(), scored.end(),
            [](const auto& x, const auto& y) { return x.first > y.first; });
  std::int64_t tp = 0, fp = 0;
  double best_f1 = -1, best_t = 1.0;
  for (std::size_t i = 0; i < scored.size(); ++i) {
    (scored[i].second ? tp : fp)++;
    if (i + 1 < scored.size() && scored[i + 1].first == scored[i].first) continue;
    const double p = static_cast<double>(tp) / (tp + fp), r = static_cast<double>(tp) / n_skin;
    const double f1 = p + r > 0 ? 2 * p * r / (p + r) : 0;
    if (f1 > best_f1) {
      best_f1 = f1;
      // Halfway (geometrically) to the next lower ratio, so the choice does not sit on a value.
      const double next = i + 1 < scored.size() ? scored[i + 1].first : scored[i].first * 0.5;
      best_t = std::sqrt(static_cast<double>(scored[i].first) * std::max(next, 1e-12));
    }
  }
  m.set_threshold(best_t);
  return m;
}

void SkinModel::build_tables() {
  const int n = bins_, width = 256 / n;
  max_probability_ = *std::max_element(skin_hist_.begin(), skin_hist_.end());
  // The Lab colour of every table cell's centre, in one conversion.
  cv::Mat bgr(kLutLevels * kLutLevels, kLutLevels, CV_8UC3), lab;
  for (int b = 0; b < kLutLevels; ++b)
    for (int g = 0; g < kLutLevels; ++g)
      for (int r = 0; r < kLutLevels; ++r)
        bgr.at<cv::Vec3b>(b * kLutLevels + g, r) = {static_cast<std::uint8_t>(b * 4 + 2),
                                                    static_cast<std::uint8_t>(g * 4 + 2),
                                                    static_cast<std::uint8_t>(r * 4 + 2)};
  cv::cvtColor(bgr, lab, cv::COLOR_BGR2Lab);
  auto prob = std::make_shared<std::vector<float>>(lab.total());
  auto ratio = std::make_shared<std::vector<float>>(lab.total());
  const auto* p = lab.ptr<cv::Vec3b>(0);
  for (std::size_t i = 0; i < lab.total(); ++i) {
    const std::size_t idx = static_cast<std::size_t>(p[i][1] / width) * n + p[i][2] / width;
    (*prob)[i] = static_cast<float>(skin_hist_[idx]);
    (*ratio)[i] =
        static_cast<float>((skin_hist_[idx] + epsilon_) / (nonskin_hist_[idx] + epsilon_));
  }
  prob_lut_ = std::move(prob);
  ratio_lut_ = std::move(ratio);
  set_threshold(threshold_);
}

void SkinModel::set_threshold(double t) {
  threshold_ = t;
  if (!ratio_lut_) return;
  mask_lut_.resize(ratio_lut_->size());
  for (std::size_t i = 0; i < mask_lut_.size(); ++i) mask_lut_[i] = (*ratio_lut_)[i] >= t ? 255 : 0;
}

double SkinModel::probability(std::uint8_t b, std::uint8_t g, std::uint8_t r) const {
  return (*prob_lut_)[lut_index(b, g, r)];
}
double SkinModel::likelihood_ratio(std::uint8_t b, std::uint8_t g, std::uint8_t r) const {
  return (*ratio_lut_)[lut_index(b, g, r)];
}
bool SkinModel::is_skin(std::uint8_t b, std::uint8_t g, std::uint8_t r) const {
  return mask_lut_[lut_index(b, g, r)] != 0;
}

void SkinModel::probability_map(const std::uint8_t* bgr, int width, int height, int stride,
                                float* out) const {
  if (stride == 0) stride = width * 3;
  const float* lut = prob_lut_->data();
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* p = bgr + static_cast<std::size_t>(y) * stride;
    float* o = out + static_cast<std::size_t>(y) * width;
    for (int x = 0; x < width; ++x, p += 3) o[x] = lut[lut_index(p[0], p[1], p[2])];
  }
}

void SkinModel::skin_mask(const std::uint8_t* bgr, int width, int height, int stride,
                          std::uint8_t* out) const {
  if (stride == 0) stride = width * 3;
  const std::uint8_t* lut = mask_lut_.data();
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* p = bgr + static_cast<std::size_t>(y) * stride;
    std::uint8_t* o = out + static_cast<std::size_t>(y) * width;
    for (int x = 0; x < width; ++x, p += 3) o[x] = lut[lut_index(p[0], p[1], p[2])];
  }
}

std::vector<float> SkinModel::probability_map(const Frame& frame) const {
  std::vector<float> out(static_cast<std::size_t>(frame.width()) * frame.height());
  if (frame.bgr.size() >= out.size() * 3)
    probability_map(frame.bgr.data(), frame.width(), frame.height(), 0, out.data());
  return out;
}

std::vector<std::uint8_t> SkinModel::skin_mask(const Frame& frame) const {
  std::vector<std::uint8_t> out(static_cast<std::size_t>(frame.width()) * frame.height());
  if (frame.bgr.size() >= out.size() * 3)
    skin_mask(frame.bgr.data(), frame.width(), frame.height(), 0, out.data());
  return out;
}

SkinCounts SkinModel::evaluate(const std::vector<SkinSample>& samples) const {
  SkinCounts c;
  for (const auto& s : samples) {
    const bool said = is_skin(s.b, s.g, s.r);
    if (s.skin)
      (said ? c.tp : c.fn)++;
    else
      (said ? c.fp : c.tn)++;
  }
  return c;
}

std::string SkinModel::to_json(const std::string& provenance_json) const {
  auto hist = [](const std::vector<double>& h) {
    std::string s = "[";
    char buf[32];
    for (std::size_t i = 0; i < h.size(); ++i) {
      // Four significant digits; mass below 1e-9 is dropped (a model file stays ~80 KB).
      if (h[i] < 1e-9)
        std::snprintf(buf, sizeof buf, "0");
      else
        std::snprintf(buf, sizeof buf, "%.4g", h[i]);
      s += (i ? "," : "");
      s += buf;
    }
    return s + "]";
  };
  nlohmann::json prov = nlohmann::json::parse(provenance_json, nullptr, false);
  if (prov.is_discarded()) prov = nlohmann::json::object();
  char head[512];
  std::snprintf(head, sizeof head,
                "{\n  \"format\": \"%s\",\n  \"colour_space\": \"CIE Lab a-b, OpenCV 8-bit "
                "(cv::cvtColor BGR2Lab; a, b in 0..255)\",\n  \"bins\": %d,\n  \"sigma_bins\": "
                "%.6g,\n  \"epsilon\": %.6g,\n  \"threshold\": %.8g,\n",
                kFormat, bins_, sigma_, epsilon_, threshold_);
  std::string s = head;
  s += "  \"decision\": \"skin when (p_skin(a,b) + epsilon) / (p_nonskin(a,b) + epsilon) >= "
       "threshold\",\n";
  s += "  \"attribution\": \"Fitted on the UCI Machine Learning Repository 'Skin Segmentation' "
       "data set by Rajen Bhatt and Abhinav Dhall (2012), CC BY 4.0.\",\n";
  s += "  \"provenance\": " + prov.dump() + ",\n";
  s += "  \"skin_histogram\": " + hist(skin_hist_) + ",\n";
  s += "  \"nonskin_histogram\": " + hist(nonskin_hist_) + "\n}\n";
  return s;
}

Result<SkinModel> SkinModel::from_json(std::string_view text, std::string_view name) {
  const std::string where(name);
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return Status::Corruption("skin model '" + where + "' is not a JSON object");
  try {
    if (j.value("format", std::string()) != kFormat)
      return Status::NotSupported("skin model '" + where + "': format is not " + kFormat);
    SkinModel m;
    m.bins_ = j.at("bins").get<int>();
    m.sigma_ = j.at("sigma_bins").get<double>();
    m.epsilon_ = j.at("epsilon").get<double>();
    m.threshold_ = j.at("threshold").get<double>();
    if (m.bins_ < 2 || m.bins_ > 256 || 256 % m.bins_ != 0)
      return Status::Corruption("skin model '" + where + "': bins must divide 256");
    m.skin_hist_ = j.at("skin_histogram").get<std::vector<double>>();
    m.nonskin_hist_ = j.at("nonskin_histogram").get<std::vector<double>>();
    const std::size_t want = static_cast<std::size_t>(m.bins_) * m.bins_;
    if (m.skin_hist_.size() != want || m.nonskin_hist_.size() != want)
      return Status::Corruption("skin model '" + where + "': histograms must have bins*bins = " +
                                std::to_string(want) + " values");
    for (double v : m.skin_hist_)
      if (!(v >= 0)) return Status::Corruption("skin model '" + where + "': negative bin");
    for (double v : m.nonskin_hist_)
      if (!(v >= 0)) return Status::Corruption("skin model '" + where + "': negative bin");
    normalise(m.skin_hist_);  // undoes the rounding of the file's digits
    normalise(m.nonskin_hist_);
    m.build_tables();
    return m;
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption("skin model '" + where + "': " + e.what());
  }
}

Result<SkinModel> SkinModel::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot open skin model '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return from_json(ss.str(), path);
}

Result<SkinModel> SkinModel::builtin() {
  static std::once_flag once;
  static std::optional<Result<SkinModel>> cached;
  std::call_once(once, [] {
    for (const EmbeddedFile* f = kEmbeddedModels; f->name; ++f)
      if (std::string_view(f->name) == kBuiltinName) {
        cached.emplace(from_json(f->text, std::string("builtin ") + kBuiltinName));
        return;
      }
    cached.emplace(Status::NotFound(std::string("no builtin ") + kBuiltinName +
                                    " in this build (perception/models/)"));
  });
  return *cached;
}

}  // namespace hri
