// `hri emotion train --data DIR --out MODEL [--seed N]` (issue 10): fits the body-posture emotion
// classifier (perception/emotion/classifier.h) on a folder in the Bandai Namco layout and writes
// the model file. The real data is CC BY-NC-ND: models trained on it are built locally, never
// committed or shipped. Main thread.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/status.h"

namespace hri {

// Returns the process exit code (0 ok, 1 failure, 2 usage).
int emotion_command(const std::vector<std::string>& args);

// The emotion model of the config key `emotion_model`, loaded at start-up, as its /health entry:
// {"state": "no model"} when the key is empty (nothing is estimated: no guessing), else
// {"state": "loaded", "model", "classes", "C", "sigma"}. A model that does not load (missing,
// another version) is an error that stops start-up with the file named.
Result<nlohmann::json> load_emotion_model_status(const std::string& path);

}  // namespace hri
