// `hri eval emotion [--train DIR] --data DIR [--seed N]` (issue 10, "Evaluation"). Any thread.
//
// Data: folders in the Bandai Namco layout (perception/emotion/dataset.h). Each clip gives
// frame samples (SamplingOptions: candidates every 0.2 s, the more expressive half by motion
// energy, motion features over +-0.5 s). A clip's decision is the majority vote of its frames'
// SVM decisions (emotion::vote); accuracy is per clip; frame accuracy is printed beside it.
// With --train: Classifier::train on all of --train (Nelder-Mead over its own 3-fold
// cross-validation by motion content) and every clip of --data is reported.
// Without --train: nested cross-validation on --data. Outer folds: 5 group folds by motion content
// (seeded by --seed), so no outer test clip shares its motion with a training clip; inside each
// outer training part the whole Classifier::train runs (its own content folds, the Nelder-Mead
// search), and the outer fold is predicted once by that model. The reported figure therefore
// comes from clips never used in training or tuning.
// Prints a confusion matrix like Tables 7-2/7-3 (rows: labelled; columns: decided; count and
// row %), the chosen C and sigma per fold, and ends with
// `emotion: accuracy=<clips right/clips> clips=n/m frame_accuracy=… classes=…`.
#pragma once

#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

Result<EvalOutcome> eval_emotion(const EvalArgs& args);

}  // namespace hri
