// `hri emotion train --data DIR --out MODEL [--seed N]` (issue 10): fits the body-posture emotion
// classifier (perception/emotion/classifier.h) on a folder in the Bandai Namco layout and writes
// the model file. The real data is CC BY-NC-ND: models trained on it are built locally, never
// committed or shipped. Main thread.
#pragma once

#include <string>
#include <vector>

namespace hri {

// Returns the process exit code (0 ok, 1 failure, 2 usage).
int emotion_command(const std::vector<std::string>& args);

}  // namespace hri
