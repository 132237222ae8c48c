// Gesture-speech alignment (thesis 6.2.3, equation 6.3): which deictic gesture (a pointing vector
// or an attention direction) grounds a spoken keyword. Not simply the nearest in time: each
// candidate i gets
//     P_i = 0                                   if |ΔT_i| > T_w
//     P_i = w1 · Q_i + w2 · exp(−ΔT_i² / T_w²)  otherwise
// with Q_i its quality (5.5) and ΔT_i the time from the gesture's occurrence to the word's,
// less the person's typical lag (their alignment pattern: 0 for people who point while they
// speak; positive for those who point first). The best candidate is coupled when its P is over
// the threshold; gestures coupled to no keyword are filtered out as false positives (Figure
// 6-5). Times are occurrence times (DESIGN "Time"). Pure functions.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "storage/events/event.h"

namespace hri {

struct AlignmentParams {
  double window_s = 2.5;   // T_w
  double w_quality = 0.5;  // w1
  double w_time = 0.5;     // w2
  double threshold = 0.3;  // least P_j to couple
  double lag_s = 0;        // the person's typical gesture-before-word lag
};

// A deictic gesture as alignment sees it.
struct GestureRef {
  std::int64_t seq = 0;  // its event (the first, for a gesture recognised by several methods)
  Micros at = 0;         // occurrence time
  double quality = 0;    // 0..1
};

// 6.3 for one gesture and one anchor time (a word's, or a pointing gesture's for attention).
double coupling_prs(const GestureRef& g, Micros anchor_at, const AlignmentParams& p);

struct Coupling {
  int index = -1;           // into the candidates; -1 when none reached the threshold
  double prs = 0;           // P_j of the coupled one
  std::vector<double> all;  // P_i of every candidate, in their order
};

// argmax_i P_i over `candidates` (ties: the earlier in the list) when it reaches the threshold.
Coupling couple(const std::vector<GestureRef>& candidates, Micros anchor_at,
                const AlignmentParams& p);

// A person's alignment pattern (profile.alignment): simultaneous or sequential, and the typical
// lag from gesture to word.
struct AlignmentPattern {
  std::string pattern = "simultaneous";  // simultaneous | sequential
  double lag_s = 0;
};

}  // namespace hri
