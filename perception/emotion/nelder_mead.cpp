#include "perception/emotion/nelder_mead.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace hri::emotion {
namespace {

using Pt = std::vector<double>;

Pt lerp(const Pt& a, const Pt& b, double t) {  // a + t (b - a)
  Pt r(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) r[i] = a[i] + t * (b[i] - a[i]);
  return r;
}

}  // namespace

NelderMeadResult nelder_mead(const Objective& f, const std::vector<double>& x0,
                             const NelderMeadOptions& o) {
  const std::size_t n = x0.size();
  std::vector<Pt> x(n + 1, x0);
  std::vector<double> fx(n + 1);
  int evals = 0;
  auto eval = [&](const Pt& p) {
    ++evals;
    return f(p);
  };
  for (std::size_t i = 0; i < n; ++i) x[i + 1][i] = x0[i] != 0 ? 1.05 * x0[i] : 0.00025;
  for (std::size_t i = 0; i <= n; ++i) fx[i] = eval(x[i]);
  std::vector<std::size_t> order(n + 1);
  auto sort_simplex = [&] {
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return fx[a] < fx[b]; });
    std::vector<Pt> xs(n + 1);
    std::vector<double> fs(n + 1);
    for (std::size_t i = 0; i <= n; ++i) {
      xs[i] = x[order[i]];
      fs[i] = fx[order[i]];
    }
    x.swap(xs);
    fx.swap(fs);
  };
  sort_simplex();  // 1. Order
  while (evals < o.max_evals) {
    bool converged = true;
    for (std::size_t i = 1; i <= n && converged; ++i) {
      if (std::abs(fx[i] - fx[0]) > o.tol_f) converged = false;
      for (std::size_t c = 0; c < n && converged; ++c)
        if (std::abs(x[i][c] - x[0][c]) > o.tol_x * std::max(1.0, std::abs(x[0][c])))
          converged = false;
    }
    if (converged) break;
    Pt m(n, 0.0);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t c = 0; c < n; ++c) m[c] += x[i][c] / n;
    const Pt r = lerp(m, x[n], -1.0);  // 2. Reflect: r = 2m - x(n+1)  (7.6)
    const double fr = eval(r);
    bool shrink = false;
    if (fx[0] <= fr && fr < fx[n - 1]) {
      x[n] = r, fx[n] = fr;
    } else if (fr < fx[0]) {
      const Pt s = lerp(m, x[n], -2.0);  // 3. Expand: s = m + 2(m - x(n+1))  (7.7)
      const double fs = eval(s);
      if (fs < fr)
        x[n] = s, fx[n] = fs;
      else
        x[n] = r, fx[n] = fr;
    } else if (fr < fx[n]) {
      const Pt c = lerp(m, r, 0.5);  // 4a. Contract outside: c = m + (r - m)/2  (7.8)
      const double fc = eval(c);
      if (fc < fr)
        x[n] = c, fx[n] = fc;
      else
        shrink = true;
    } else {
      const Pt cc = lerp(m, x[n], 0.5);  // 4b. Contract inside: cc = m + (x(n+1) - m)/2  (7.9)
      const double fcc = eval(cc);
      if (fcc < fx[n])
        x[n] = cc, fx[n] = fcc;
      else
        shrink = true;
    }
    if (shrink) {  // 5. Shrink: v(i) = x(1) + (x(i) - x(1))/2
      for (std::size_t i = 1; i <= n; ++i) {
        x[i] = lerp(x[0], x[i], 0.5);
        fx[i] = eval(x[i]);
      }
    }
    sort_simplex();
  }
  return {x[0], fx[0], evals};
}

NelderMeadResult nelder_mead_starts(const Objective& f,
                                    const std::vector<std::vector<double>>& starts,
                                    const NelderMeadOptions& o,
                                    std::vector<NelderMeadResult>* each) {
  NelderMeadResult best;
  bool any = false;
  for (const auto& s : starts) {
    NelderMeadResult r = nelder_mead(f, s, o);
    if (each) each->push_back(r);
    if (!any || r.f < best.f) best = r, any = true;
  }
  return best;
}

}  // namespace hri::emotion
