#include "fusion/alignment.h"

#include <cmath>

namespace hri {

double coupling_prs(const GestureRef& g, Micros anchor_at, const AlignmentParams& p) {
  const double dt = double(anchor_at - g.at) / 1e6 - p.lag_s;
  if (p.window_s <= 0 || std::abs(dt) > p.window_s) return 0;
  return p.w_quality * g.quality + p.w_time * std::exp(-(dt * dt) / (p.window_s * p.window_s));
}

Coupling couple(const std::vector<GestureRef>& candidates, Micros anchor_at,
                const AlignmentParams& p) {
  Coupling c;
  double best = 0;
  int best_i = -1;
  for (size_t i = 0; i < candidates.size(); ++i) {
    const double v = coupling_prs(candidates[i], anchor_at, p);
    c.all.push_back(v);
    if (v > best) {
      best = v;
      best_i = int(i);
    }
  }
  if (best_i >= 0 && best >= p.threshold) {
    c.index = best_i;
    c.prs = best;
  }
  return c;
}

}  // namespace hri
