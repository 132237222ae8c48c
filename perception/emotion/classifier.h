// The emotion classifier of thesis 7.2: standardised features -> LDA (7.2.1.3) -> RBF-SVM
// (7.2.2.1, OpenCV ml, one-vs-one pairwise voting; gamma = 1/(2 sigma^2)) with C and sigma found
// by Nelder-Mead (7.2.2.2) minimising the k-fold cross-validated frame error (7.2.2.3); and the
// hand-shape priority rules (7.2.1.2). Training and loading: any thread. A trained classifier is
// immutable and may be shared by threads.
//
// Model file (JSON, version kModelVersion): {"format": "hri-emotion-model", "version", "classes",
// "feature_count" (the input's size), "variant", "features" (the input indices used), "balanced",
// "mean", "scale" (standardisation of the used features), "lda" (dims rows of the used count),
// "C", "sigma", "cv_error", "options", "svm" (OpenCV's YAML of the SVM)}.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "perception/emotion/body.h"
#include "storage/events/status.h"

namespace hri::emotion {

inline constexpr int kModelVersion = 2;
inline constexpr char kModelFormat[] = "hri-emotion-model";

struct Sample {
  std::vector<double> x;  // frame_features()
  int label = 0;          // index into the classes
  int group = 0;          // the fold unit kept whole (a motion content)
  int clip = 0;           // the clip the frame belongs to
};

// Fold of each sample (0..k-1): whole groups go to folds, the largest first to the fold with the
// fewest samples so far (ties in size in a seeded random order). With fewer groups than k the
// folds are the groups. Folds are disjoint and cover every sample.
std::vector<int> group_folds(const std::vector<int>& groups, int k, std::uint64_t seed);

// One candidate of the model's discrete choices. train() runs the (C, sigma) search for each and
// keeps the one of least cross-validated error (ties: the earlier), so these choices are made by
// the same inner cross-validation as C and sigma, never by a test figure.
struct TrainVariant {
  std::string name = "all";
  std::vector<int> features;  // indices of the input vector used, ascending (empty: all)
  bool balanced = false;      // class weights n / (k n_c) on C: a rarer class costs more
};

struct TrainOptions {
  int lda_dims = 4;         // thesis 4 (7.2.1.3); at most classes - 1 directions carry
                            // between-class spread, so min(lda_dims, classes - 1) are kept
  double lda_ridge = 1e-3;  // within-class scatter + ridge * trace/d * I (singular W)
  int folds = 3;            // k of the cross-validation (7.2.2.3: 3 for the thesis's own data)
  int starts = 5;           // Nelder-Mead random starts
  int max_evals = 40;       // evaluations per start
  double c_lo = 0.1, c_hi = 100;         // start box for C (log-uniform)
  double sigma_lo = 0.1, sigma_hi = 10;  // start box for sigma, in LDA units
  std::uint64_t seed = 1;                // starts and folds
  std::vector<TrainVariant> variants;    // empty: one variant, every feature, unweighted
};

struct TrainReport {
  double c = 0, sigma = 0;  // chosen
  double cv_error = 0;      // the cross-validated frame error at the choice
  int evaluations = 0;      // objective evaluations over all starts
  int folds = 0;            // folds actually used
  std::string variant;      // the variant chosen
  std::vector<std::pair<std::string, double>> variant_errors;  // each variant's cv error
};

class Classifier {
 public:
  // Fits on `samples` (labels index `classes`); C and sigma by the Nelder-Mead search over
  // group-fold cross-validation. InvalidArgument for no samples, ragged vectors, a label outside
  // the classes or a class without samples.
  static Result<Classifier> train(const std::vector<Sample>& samples,
                                  const std::vector<std::string>& classes,
                                  const TrainOptions& options, TrainReport* report = nullptr);
  // Fits with given C and sigma (no search), with the first of options.variants (if any).
  static Result<Classifier> fit(const std::vector<Sample>& samples,
                                const std::vector<std::string>& classes, double c, double sigma,
                                const TrainOptions& options = {});

  // The class index of one feature vector (its size must be feature_count()).
  int predict(const std::vector<double>& x) const;
  const std::vector<std::string>& classes() const;
  int feature_count() const;  // the input vector's size
  const std::string& variant() const;
  double c() const;
  double sigma() const;

  std::string serialize() const;
  // InvalidArgument for text that is not a model; NotSupported for another version.
  static Result<Classifier> deserialize(const std::string& text);
  Status save(const std::string& path) const;
  static Result<Classifier> load(const std::string& path);

  struct Impl;

 private:
  std::shared_ptr<const Impl> impl_;
};

// Majority vote of frame decisions (class indices) over `classes`; a tie goes to the tied class
// that was voted for last (the most recent, which online is the current state). -1 when empty.
int vote(const std::vector<int>& decisions, int classes);

// Hand-shape priority rules (7.2.1.2): a deliberate hand posture decides the emotion outright.
struct HandRule {
  std::string posture;  // a posture recogniser's name ("victory", "thumbs_up")
  std::string emotion;  // the class it decides
  int priority = 0;     // higher wins when both hands show a rule
};
// victory -> happy (priority 2), thumbs_up -> happy (1).
const std::vector<HandRule>& default_hand_rules();
// The emotion decided by the postures shown (either hand; "" for none), by the highest-priority
// rule that matches; nullopt when none matches (then the SVM decides).
std::optional<std::string> apply_hand_rules(const std::vector<HandRule>& rules,
                                            const std::string& left_posture,
                                            const std::string& right_posture);
// The hand-shape variable v of a posture name: open_hand, five, stop -> open; fist -> closed;
// others and "" -> none. Of two hands, closed outranks open.
HandShape hand_shape_of(const std::string& left_posture, const std::string& right_posture);

}  // namespace hri::emotion
