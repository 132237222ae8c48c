#include "perception/emotion/classifier.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/ml.hpp>
#include <random>
#include <sstream>

#include "perception/emotion/nelder_mead.h"

namespace hri::emotion {

// Standardisation, LDA projection and the SVM.
struct Classifier::Impl {
  std::vector<std::string> classes;
  int input_count = 0;
  TrainVariant variant;         // features: the used indices, always filled
  Eigen::VectorXd mean, scale;  // x' = (x[features] - mean) / scale
  Eigen::MatrixXd lda;          // dims x features
  double c = 1, sigma = 1, cv_error = -1;
  TrainOptions options;
  cv::Ptr<cv::ml::SVM> svm;

  Eigen::VectorXd project(const std::vector<double>& x) const {
    Eigen::VectorXd v(static_cast<Eigen::Index>(variant.features.size()));
    for (std::size_t k = 0; k < variant.features.size(); ++k)
      v[static_cast<Eigen::Index>(k)] = x[static_cast<std::size_t>(variant.features[k])];
    return lda * (v - mean).cwiseQuotient(scale);
  }
};

namespace {

// The linear part (standardisation + LDA) fitted on a subset.
struct Linear {
  Eigen::VectorXd mean, scale;
  Eigen::MatrixXd lda;
};

Linear fit_linear(const std::vector<Sample>& s, const std::vector<int>& idx, int classes,
                  const TrainOptions& o) {
  const int d = static_cast<int>(s[idx[0]].x.size());
  const int n = static_cast<int>(idx.size());
  Eigen::MatrixXd x(n, d);
  for (int r = 0; r < n; ++r)
    x.row(r) = Eigen::Map<const Eigen::VectorXd>(s[idx[r]].x.data(), d).transpose();
  Linear lin;
  lin.mean = x.colwise().mean().transpose();
  x.rowwise() -= lin.mean.transpose();
  lin.scale = (x.array().square().colwise().sum() / std::max(1, n - 1)).sqrt().transpose();
  for (int j = 0; j < d; ++j)
    if (lin.scale[j] < 1e-12) lin.scale[j] = 1;
  for (int r = 0; r < n; ++r) x.row(r) = x.row(r).cwiseQuotient(lin.scale.transpose());
  // Scatter matrices (7.2.1.3): the discriminant directions are the top eigenvectors of W^-1 B.
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(d, d), b = Eigen::MatrixXd::Zero(d, d);
  int present = 0;
  for (int c = 0; c < classes; ++c) {
    std::vector<int> rows;
    for (int r = 0; r < n; ++r)
      if (s[idx[r]].label == c) rows.push_back(r);
    if (rows.empty()) continue;
    ++present;
    Eigen::VectorXd mu = Eigen::VectorXd::Zero(d);
    for (int r : rows) mu += x.row(r).transpose();
    mu /= static_cast<double>(rows.size());
    for (int r : rows) {
      const Eigen::VectorXd e = x.row(r).transpose() - mu;
      w += e * e.transpose();
    }
    b += static_cast<double>(rows.size()) * mu * mu.transpose();  // overall mean is 0
  }
  w /= std::max(1, n - present);  // within-class covariance: projected classes have unit spread
  w += o.lda_ridge * std::max(1e-12, w.trace() / d) * Eigen::MatrixXd::Identity(d, d);
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(b, w);
  const int dims = std::max(1, std::min({o.lda_dims, present - 1, d}));
  lin.lda.resize(dims, d);
  for (int k = 0; k < dims; ++k) lin.lda.row(k) = es.eigenvectors().col(d - 1 - k).transpose();
  return lin;
}

cv::Mat project_rows(const Linear& lin, const std::vector<Sample>& s, const std::vector<int>& idx) {
  const int d = static_cast<int>(lin.mean.size());
  cv::Mat m(static_cast<int>(idx.size()), static_cast<int>(lin.lda.rows()), CV_32F);
  for (int r = 0; r < static_cast<int>(idx.size()); ++r) {
    const Eigen::VectorXd p =
        lin.lda * (Eigen::Map<const Eigen::VectorXd>(s[idx[r]].x.data(), d) - lin.mean)
                      .cwiseQuotient(lin.scale);
    for (int k = 0; k < p.size(); ++k) m.at<float>(r, k) = static_cast<float>(p[k]);
  }
  return m;
}

cv::Mat labels_of(const std::vector<Sample>& s, const std::vector<int>& idx) {
  cv::Mat m(static_cast<int>(idx.size()), 1, CV_32S);
  for (int r = 0; r < static_cast<int>(idx.size()); ++r) m.at<int>(r) = s[idx[r]].label;
  return m;
}

cv::Ptr<cv::ml::SVM> train_svm(const cv::Mat& x, const cv::Mat& y, double c, double sigma,
                               bool balanced) {
  auto svm = cv::ml::SVM::create();
  svm->setType(cv::ml::SVM::C_SVC);
  svm->setKernel(cv::ml::SVM::RBF);
  svm->setC(c);
  if (balanced) {
    // Weights in the order of the sorted labels present, as OpenCV applies them.
    std::map<int, int> count;
    for (int r = 0; r < y.rows; ++r) ++count[y.at<int>(r)];
    cv::Mat w(static_cast<int>(count.size()), 1, CV_64F);
    int k = 0;
    for (const auto& [label, n] : count)
      w.at<double>(k++) = static_cast<double>(y.rows) / (static_cast<double>(count.size()) * n);
    svm->setClassWeights(w);
  }
  svm->setGamma(1.0 / (2.0 * sigma * sigma));  // (7.5)
  svm->setTermCriteria(
      cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 10000, 1e-6));
  svm->train(cv::ml::TrainData::create(x, cv::ml::ROW_SAMPLE, y));
  return svm;
}

Status check(const std::vector<Sample>& samples, const std::vector<std::string>& classes) {
  if (samples.empty()) return Status::InvalidArgument("emotion training: no samples");
  if (classes.size() < 2) return Status::InvalidArgument("emotion training: fewer than 2 classes");
  std::vector<int> count(classes.size(), 0);
  for (const auto& s : samples) {
    if (s.x.size() != samples[0].x.size() || s.x.empty())
      return Status::InvalidArgument("emotion training: feature vectors of different sizes");
    if (s.label < 0 || s.label >= static_cast<int>(classes.size()))
      return Status::InvalidArgument("emotion training: a label outside the classes");
    for (double v : s.x)
      if (!std::isfinite(v)) return Status::InvalidArgument("emotion training: non-finite feature");
    ++count[s.label];
  }
  for (std::size_t c = 0; c < classes.size(); ++c)
    if (count[c] == 0)
      return Status::InvalidArgument("emotion training: no samples of class '" + classes[c] + "'");
  return Status::Ok();
}

// The samples with only the variant's features (which it fills in when empty).
std::vector<Sample> select_features(const std::vector<Sample>& samples, TrainVariant* v) {
  const int d = static_cast<int>(samples[0].x.size());
  if (v->features.empty()) {
    v->features.resize(static_cast<std::size_t>(d));
    std::iota(v->features.begin(), v->features.end(), 0);
  }
  std::vector<Sample> out = samples;
  for (Sample& s : out) {
    std::vector<double> x;
    for (int i : v->features) x.push_back(s.x[static_cast<std::size_t>(i)]);
    s.x = std::move(x);
  }
  return out;
}

Status check_variant(const TrainVariant& v, int d) {
  for (std::size_t k = 0; k < v.features.size(); ++k)
    if (v.features[k] < 0 || v.features[k] >= d || (k && v.features[k] <= v.features[k - 1]))
      return Status::InvalidArgument("emotion training: variant '" + v.name +
                                     "' names features outside the input or out of order");
  return Status::Ok();
}

// `samples` hold the variant's features only.
Classifier::Impl make_impl(const std::vector<Sample>& samples,
                           const std::vector<std::string>& classes, double c, double sigma,
                           const TrainOptions& o, const TrainVariant& variant, int input_count) {
  std::vector<int> all(samples.size());
  std::iota(all.begin(), all.end(), 0);
  const Linear lin = fit_linear(samples, all, static_cast<int>(classes.size()), o);
  Classifier::Impl impl;
  impl.classes = classes;
  impl.variant = variant;
  impl.input_count = input_count;
  impl.mean = lin.mean;
  impl.scale = lin.scale;
  impl.lda = lin.lda;
  impl.c = c;
  impl.sigma = sigma;
  impl.options = o;
  impl.svm = train_svm(project_rows(lin, samples, all), labels_of(samples, all), c, sigma,
                       variant.balanced);
  return impl;
}

template <typename M>
std::vector<double> to_vec(const M& m) {
  return std::vector<double>(m.data(), m.data() + m.size());
}

}  // namespace

std::vector<int> group_folds(const std::vector<int>& groups, int k, std::uint64_t seed) {
  std::map<int, int> size;
  for (int g : groups) ++size[g];
  std::vector<std::pair<int, int>> order(size.begin(), size.end());  // (group, size)
  std::mt19937_64 rng(seed);
  std::shuffle(order.begin(), order.end(), rng);
  std::stable_sort(order.begin(), order.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  const int folds = std::max(1, std::min(k, static_cast<int>(order.size())));
  std::vector<int> load(folds, 0);
  std::map<int, int> fold_of;
  for (const auto& [g, n] : order) {
    const int f = static_cast<int>(std::min_element(load.begin(), load.end()) - load.begin());
    fold_of[g] = f;
    load[f] += n;
  }
  std::vector<int> out(groups.size());
  for (std::size_t i = 0; i < groups.size(); ++i) out[i] = fold_of[groups[i]];
  return out;
}

Result<Classifier> Classifier::fit(const std::vector<Sample>& samples,
                                   const std::vector<std::string>& classes, double c, double sigma,
                                   const TrainOptions& options) {
  if (Status st = check(samples, classes); !st.ok()) return st;
  if (!(c > 0) || !(sigma > 0))
    return Status::InvalidArgument("emotion training: C and sigma must be positive");
  const int d = static_cast<int>(samples[0].x.size());
  TrainVariant v = options.variants.empty() ? TrainVariant{} : options.variants.front();
  if (Status st = check_variant(v, d); !st.ok()) return st;
  const std::vector<Sample> used = select_features(samples, &v);
  Classifier out;
  out.impl_ = std::make_shared<const Impl>(make_impl(used, classes, c, sigma, options, v, d));
  return out;
}

namespace {

struct Search {
  NelderMeadResult best;
  int evaluations = 0;
  int folds = 0;
};

// The Nelder-Mead search of (C, sigma) over group-fold cross-validation (7.2.2.2-3) on samples
// that hold the variant's features.
Search search(const std::vector<Sample>& samples, int classes, const TrainOptions& options,
              bool balanced) {
  std::vector<int> groups;
  for (const auto& s : samples) groups.push_back(s.group);
  const std::vector<int> fold = group_folds(groups, options.folds, options.seed);
  const int folds = *std::max_element(fold.begin(), fold.end()) + 1;
  // The linear part of each fold does not depend on (C, sigma): fitted once per fold.
  struct Split {
    cv::Mat xt, yt, xv, yv;
  };
  std::vector<Split> splits;
  for (int f = 0; f < folds && folds > 1; ++f) {
    std::vector<int> tr, va;
    for (std::size_t i = 0; i < samples.size(); ++i)
      (fold[i] == f ? va : tr).push_back(static_cast<int>(i));
    if (tr.empty() || va.empty()) continue;
    const Linear lin = fit_linear(samples, tr, classes, options);
    splits.push_back({project_rows(lin, samples, tr), labels_of(samples, tr),
                      project_rows(lin, samples, va), labels_of(samples, va)});
  }
  // f(x) of 7.2.2.2: the cross-validated frame error at x = [C, sigma]; outside the domain the
  // worst error plus the distance into it, so the simplex walks back.
  const Objective objective = [&](const std::vector<double>& x) {
    if (x[0] <= 0 || x[1] <= 0) return 1.0 + std::max(0.0, -x[0]) + std::max(0.0, -x[1]) + 1e-3;
    if (splits.empty()) return 0.0;
    int wrong = 0, total = 0;
    for (const Split& s : splits) {
      auto svm = train_svm(s.xt, s.yt, x[0], x[1], balanced);
      cv::Mat pred;
      svm->predict(s.xv, pred);
      for (int r = 0; r < s.xv.rows; ++r)
        wrong += static_cast<int>(std::lround(pred.at<float>(r))) != s.yv.at<int>(r);
      total += s.xv.rows;
    }
    return static_cast<double>(wrong) / total;
  };
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> u(0, 1);
  auto log_uniform = [&](double lo, double hi) {
    return std::exp(std::log(lo) + u(rng) * (std::log(hi) - std::log(lo)));
  };
  std::vector<std::vector<double>> starts;
  for (int i = 0; i < std::max(1, options.starts); ++i) {
    const double c = log_uniform(options.c_lo, options.c_hi);
    starts.push_back({c, log_uniform(options.sigma_lo, options.sigma_hi)});
  }
  NelderMeadOptions nm;
  nm.max_evals = options.max_evals;
  nm.tol_f = 1e-4;
  nm.tol_x = 1e-3;
  std::vector<NelderMeadResult> each;
  Search out;
  out.best = nelder_mead_starts(objective, starts, nm, &each);
  for (const auto& r : each) out.evaluations += r.evals;
  out.folds = static_cast<int>(splits.size());
  return out;
}

}  // namespace

Result<Classifier> Classifier::train(const std::vector<Sample>& samples,
                                     const std::vector<std::string>& classes,
                                     const TrainOptions& options, TrainReport* report) {
  if (Status st = check(samples, classes); !st.ok()) return st;
  const int d = static_cast<int>(samples[0].x.size());
  std::vector<TrainVariant> variants = options.variants;
  if (variants.empty()) variants.emplace_back();
  TrainReport rep;
  std::optional<Search> best;
  TrainVariant chosen;
  std::vector<Sample> chosen_samples;
  for (TrainVariant v : variants) {
    if (Status st = check_variant(v, d); !st.ok()) return st;
    std::vector<Sample> used = select_features(samples, &v);
    Search r = search(used, static_cast<int>(classes.size()), options, v.balanced);
    rep.evaluations += r.evaluations;
    rep.variant_errors.emplace_back(v.name, r.best.f);
    if (!best || r.best.f < best->best.f) {
      best = r;
      chosen = v;
      chosen_samples = std::move(used);
    }
  }
  rep.c = best->best.x[0];
  rep.sigma = best->best.x[1];
  rep.cv_error = best->best.f;
  rep.folds = best->folds;
  rep.variant = chosen.name;
  if (report) *report = rep;
  Impl impl = make_impl(chosen_samples, classes, rep.c, rep.sigma, options, chosen, d);
  impl.cv_error = rep.cv_error;
  Classifier out;
  out.impl_ = std::make_shared<const Impl>(std::move(impl));
  return out;
}

int Classifier::predict(const std::vector<double>& x) const {
  const Eigen::VectorXd p = impl_->project(x);
  cv::Mat row(1, static_cast<int>(p.size()), CV_32F);
  for (int k = 0; k < p.size(); ++k) row.at<float>(0, k) = static_cast<float>(p[k]);
  return static_cast<int>(std::lround(impl_->svm->predict(row)));
}

const std::vector<std::string>& Classifier::classes() const { return impl_->classes; }
int Classifier::feature_count() const { return impl_->input_count; }
const std::string& Classifier::variant() const { return impl_->variant.name; }
double Classifier::c() const { return impl_->c; }
double Classifier::sigma() const { return impl_->sigma; }

std::string Classifier::serialize() const {
  cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "svm"
     << "{";
  impl_->svm->write(fs);
  fs << "}";
  nlohmann::json lda = nlohmann::json::array();
  for (int r = 0; r < impl_->lda.rows(); ++r) {
    const Eigen::VectorXd row = impl_->lda.row(r).transpose();
    lda.push_back(to_vec(row));
  }
  const TrainOptions& o = impl_->options;
  nlohmann::json j = {{"format", kModelFormat},
                      {"version", kModelVersion},
                      {"classes", impl_->classes},
                      {"feature_count", feature_count()},
                      {"variant", impl_->variant.name},
                      {"features", impl_->variant.features},
                      {"balanced", impl_->variant.balanced},
                      {"mean", to_vec(impl_->mean)},
                      {"scale", to_vec(impl_->scale)},
                      {"lda", lda},
                      {"C", impl_->c},
                      {"sigma", impl_->sigma},
                      {"cv_error", impl_->cv_error},
                      {"options",
                       {{"lda_dims", o.lda_dims},
                        {"lda_ridge", o.lda_ridge},
                        {"folds", o.folds},
                        {"starts", o.starts},
                        {"max_evals", o.max_evals},
                        {"seed", o.seed}}},
                      {"svm", fs.releaseAndGetString()}};
  return j.dump(1);
}

Result<Classifier> Classifier::deserialize(const std::string& text) {
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    if (!j.is_object() || j.value("format", "") != kModelFormat)
      return Status::InvalidArgument(std::string("emotion model: not an ") + kModelFormat +
                                     " file");
    const int version = j.value("version", 0);
    if (version != kModelVersion)
      return Status::NotSupported("emotion model: version " + std::to_string(version) +
                                  ", this build reads version " + std::to_string(kModelVersion) +
                                  " (retrain with hri emotion "
                                  "train)");
    Impl impl;
    impl.classes = j.at("classes").get<std::vector<std::string>>();
    const auto mean = j.at("mean").get<std::vector<double>>();
    const auto scale = j.at("scale").get<std::vector<double>>();
    const auto lda = j.at("lda").get<std::vector<std::vector<double>>>();
    impl.input_count = j.at("feature_count").get<int>();
    impl.variant.name = j.at("variant").get<std::string>();
    impl.variant.features = j.at("features").get<std::vector<int>>();
    impl.variant.balanced = j.at("balanced").get<bool>();
    const int d = static_cast<int>(impl.variant.features.size());
    if (static_cast<int>(mean.size()) != d || static_cast<int>(scale.size()) != d || lda.empty() ||
        impl.classes.size() < 2 || !check_variant(impl.variant, impl.input_count).ok())
      return Status::InvalidArgument("emotion model: inconsistent sizes");
    impl.mean = Eigen::Map<const Eigen::VectorXd>(mean.data(), d);
    impl.scale = Eigen::Map<const Eigen::VectorXd>(scale.data(), d);
    impl.lda.resize(static_cast<Eigen::Index>(lda.size()), d);
    for (std::size_t r = 0; r < lda.size(); ++r) {
      if (static_cast<int>(lda[r].size()) != d)
        return Status::InvalidArgument("emotion model: inconsistent sizes");
      impl.lda.row(static_cast<Eigen::Index>(r)) =
          Eigen::Map<const Eigen::VectorXd>(lda[r].data(), d).transpose();
    }
    impl.c = j.at("C").get<double>();
    impl.sigma = j.at("sigma").get<double>();
    impl.cv_error = j.value("cv_error", -1.0);
    cv::FileStorage fs(j.at("svm").get<std::string>(),
                       cv::FileStorage::READ | cv::FileStorage::MEMORY);
    impl.svm = cv::ml::SVM::create();
    impl.svm->read(fs["svm"]);
    if (!impl.svm->isTrained() || impl.svm->getVarCount() != impl.lda.rows())
      return Status::InvalidArgument("emotion model: the SVM does not decode");
    Classifier out;
    out.impl_ = std::make_shared<const Impl>(std::move(impl));
    return out;
  } catch (const std::exception& e) {
    return Status::InvalidArgument(std::string("emotion model: ") + e.what());
  }
}

Status Classifier::save(const std::string& path) const {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return Status::IoError("emotion model: cannot write '" + path + "'");
  f << serialize();
  return f ? Status::Ok() : Status::IoError("emotion model: write failed '" + path + "'");
}

Result<Classifier> Classifier::load(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status::NotFound("emotion model: cannot open '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  auto r = deserialize(ss.str());
  if (!r.ok()) return r.status().with_context(path);
  return r;
}

int vote(const std::vector<int>& decisions, int classes) {
  if (decisions.empty()) return -1;
  std::vector<int> count(classes, 0), last(classes, -1);
  for (std::size_t i = 0; i < decisions.size(); ++i) {
    if (decisions[i] < 0 || decisions[i] >= classes) continue;
    ++count[decisions[i]];
    last[decisions[i]] = static_cast<int>(i);
  }
  int best = -1;
  for (int c = 0; c < classes; ++c)
    if (count[c] > 0 &&
        (best < 0 || count[c] > count[best] || (count[c] == count[best] && last[c] > last[best])))
      best = c;
  return best;
}

const std::vector<HandRule>& default_hand_rules() {
  static const std::vector<HandRule> rules = {{"victory", "happy", 2}, {"thumbs_up", "happy", 1}};
  return rules;
}

std::optional<std::string> apply_hand_rules(const std::vector<HandRule>& rules,
                                            const std::string& left_posture,
                                            const std::string& right_posture) {
  const HandRule* best = nullptr;
  for (const auto& r : rules)
    if ((r.posture == left_posture || r.posture == right_posture) &&
        (!best || r.priority > best->priority))
      best = &r;
  if (!best) return std::nullopt;
  return best->emotion;
}

HandShape hand_shape_of(const std::string& left_posture, const std::string& right_posture) {
  auto one = [](const std::string& p) {
    if (p == "fist") return HandShape::kClosed;
    if (p == "open_hand" || p == "five" || p == "stop") return HandShape::kOpen;
    return HandShape::kNone;
  };
  const HandShape l = one(left_posture), r = one(right_posture);
  if (l == HandShape::kClosed || r == HandShape::kClosed) return HandShape::kClosed;
  if (l == HandShape::kOpen || r == HandShape::kOpen) return HandShape::kOpen;
  return HandShape::kNone;
}

}  // namespace hri::emotion
