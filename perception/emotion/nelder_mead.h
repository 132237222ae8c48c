// The Nelder-Mead simplex search exactly as thesis 7.2.2.2 (after Lagarias et al. and MATLAB's
// fminsearch): the initial simplex adds 5% of each component of x0 to x0 (0.00025 for a zero
// component), then each iteration orders, reflects (7.6), expands (7.7), contracts outside (7.8)
// or inside (7.9), or shrinks towards the best point. Several random starts guard against local
// minima. Any thread; no state.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

namespace hri::emotion {

struct NelderMeadOptions {
  int max_evals = 200;  // function evaluations per start
  double tol_f = 1e-4;  // stop when every vertex's f is within tol_f of the best ...
  double tol_x = 1e-4;  // ... and every vertex within tol_x (relative to max(1, |best|), per
                        // component) of the best
};

struct NelderMeadResult {
  std::vector<double> x;  // the best point found
  double f = 0;
  int evals = 0;
};

using Objective = std::function<double(const std::vector<double>&)>;

NelderMeadResult nelder_mead(const Objective& f, const std::vector<double>& x0,
                             const NelderMeadOptions& o = {});

// One search from each start; the lowest f wins (the earliest start on a tie).
NelderMeadResult nelder_mead_starts(const Objective& f,
                                    const std::vector<std::vector<double>>& starts,
                                    const NelderMeadOptions& o,
                                    std::vector<NelderMeadResult>* each = nullptr);

}  // namespace hri::emotion
