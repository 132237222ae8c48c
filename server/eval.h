// `hri eval TASK [--train DIR] --data DIR [--json] [--seed N]`: the one entry point for every
// evaluation (DESIGN "Evaluation convention"). Each recogniser's issue registers its task in
// eval.cpp's table; a task prints its tables and returns its metrics, and this file prints the
// closing line `TASK: key=value key=value …` (or, with --json, one JSON object).
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

struct EvalTask {
  std::string name;         // e.g. "skin", "postures"
  std::string description;  // one line for `hri eval list`
  std::string data_format;  // which ../shared/data folder format --data takes
  std::function<Result<EvalOutcome>(const EvalArgs&)> run;
};

// Every task in this build.
const std::vector<EvalTask>& eval_tasks();

// The summary line: "TASK: k=v k=v". Values with spaces are quoted.
std::string eval_summary_line(const std::string& task,
                              const std::vector<std::pair<std::string, std::string>>& metrics);

// Parses argv (after "eval") and runs the task. Returns the process exit code: 0 on success,
// 1 when the task failed, 2 for bad usage (with a message on stderr).
int run_eval_command(const std::vector<std::string>& args);

}  // namespace hri
