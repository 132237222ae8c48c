// The shape of an evaluation's input and output (DESIGN "Evaluation convention"). It sits with the
// event vocabulary because both perception and fusion implement tasks that server/ registers for
// `hri eval`, and neither may include server/.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace hri {

struct EvalArgs {
  std::string task;
  std::optional<std::string>
      train;  // where templates/models are fitted; absent: a seeded split of data
  std::optional<std::string>
      data;  // what is evaluated; absent: the task's default or simulated protocol
  // Subsets of --train / --data by the dataset's subject id (e.g. "P1,P2"); empty: all of it.
  std::vector<std::string> train_subjects, data_subjects;
  bool json = false;       // machine-readable output
  std::uint64_t seed = 1;  // seed of the documented split and of any simulation
  bool fast = false;       // --fast: a task's quick test mode (multimodal: event-level errors)
  // A documented deterministic subset of the task's trials (multimodal): every K-th, at most N.
  int every = 1;                 // --every K
  int limit = 0;                 // --limit N; 0: no limit
  std::optional<double> snr_db;  // --snr DB: the simulated speech's noise level (multimodal)
  bool fit = false;              // --fit-snr: fit the task's noise level instead (multimodal)
  bool no_postures = false;      // --no-postures: a diagnostic run without posture events
};

struct EvalOutcome {
  std::string report;                                        // tables, printed before the summary
  std::vector<std::pair<std::string, std::string>> metrics;  // ordered key=value pairs
  nlohmann::json details = nlohmann::json::object();         // everything, for --json and reports
};

}  // namespace hri
