// `hri eval pointing [--seed N] [--data DIR]`: the thesis's pointing protocol (5.5) in the
// simulator (issue "Pointing", evaluation). No real pointing data set with ground truth is
// available, so the protocol is generated:
//
//   scene    one room (the simulator's default 4.8 × 5 m, 2.6 m ceiling, camera 1 m high at the
//            origin looking along +x) with a desk (0.72 m), a small table (0.45 m), a counter
//            (0.9 m) and a high shelf (2.0 m), and 14 objects spread as the thesis's were: on the
//            floor, on the desk, on the small table, on the counter, on the shelf, two hanging
//            near the ceiling (2.3 m), near the person and up to 3.9 m away; heights low 6,
//            medium 4, high 4 and, from a person at (2.6, 0), distances near 6, middle 5,
//            far 3 (levels of 5.4).
//   people   six simulated people, one scenario each, with their own way of pointing, so that
//            the methods follow Table 5-4 (Kinect; eye/face-hand share T(h, d) per target
//            level: preferred for high, low and far targets, about even for medium-height near
//            and middle ones):
//              ann    always eye_hand, arm outstretched ("some people seemed to never use the
//                     forearm direction", 5.5)
//              emma   always eye_hand, bent
//              ben    eye_hand with probability (6 T - 2) / 4 - 0.2, else forearm; outstretched
//              chloe  as ben (leans to the forearm), bent
//              dev    eye_hand with probability (6 T - 2) / 4 + 0.2 (leans to the eye line),
//                     outstretched
//              femi   as dev, bent for forearm, outstretched for eye_hand
//            (probabilities clamped to [0, 1]), so that each level's expected share over the six
//            is T (the test checks it over 100 seeds). The draws have their own seeded stream.
//            Each points once at each of the 14 objects and once more at a random one (15
//            gestures, 90 in all), in a seeded random order, with the hand on the target's side,
//            holding for clamp(h_p × U(0.6, 1.4), 0.7, 3) s where h_p ~ U(1.2, 2.4) s is the
//            person's typical hold. They stand at x ~ U(2.4, 2.8), y ~ U(−0.2, 0.2) facing the
//            camera, heights U(1.6, 1.9) m, skin, shirts and sleeves varied. The simulator's
//            default aim scatter (3° per axis) and Kinect noise apply.
//            `--seed N` seeds the protocol (order, holds, positions) and the simulator's noise.
//   --data   every *.json scenario in DIR instead; the objects come from the truth's scene,
//            and every point_at at an object is a gesture (floor-spot and point targets count
//            for the angular error only).
//
// Each frame goes through the real face tracker, presence, hands stage and pointing stage, as in
// the server. Per gesture (a point_at's hold phase in the truth) and per method, the vector of
// that method whose [occurred_at, output_at] overlaps the hold (widened by 0.3 s before and
// 0.6 s after; the longest when several; the gesture's hand's, else the other hand's, since the
// hand tracker's filters can trade hands, counted as `hand swaps`) is the gesture's vector:
//   CS / FS  correct / false selection: the object whose hand-object line (from the vector's
//            origin, the tracked hand) makes the smallest angle with the vector is / is not the
//            target (5.5's rule, not 5.6);
//   MD       missed detection: no vector of that method;
//   error    mean over detected gestures of the angle between the vector and the hand-target
//            line (5.5), from the vector's origin; `err_truth_hand` from the truth's palm;
//            `*_own_err` the same over the gestures performed with that method only (each row
//            scores every gesture, as Table 5-2 does).
// "Selection with preferences" (5.6) is fusion's (fusion/selection.h): `server/` hands in a
// selector; without one the report says so and uses, per gesture, the vector of higher quality
// with 5.5's rule. Vectors overlapping no gesture are counted as `spurious`.
// Last line: `pointing: eye_hand_err=… forearm_err=… selected=n/m …` (degrees).
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "storage/events/evaluation.h"
#include "storage/events/pointing_events.h"
#include "storage/events/status.h"

namespace hri {

// What a selector knows of one gesture's scene.
struct PointingEvalScene {
  std::vector<ObjectRegistered> objects;
  Point3 person;     // the pointing person's position on the floor (z = 0), room metres
  std::string user;  // who points (the simulated person's id), for per-person preferences
  // This person's earlier gestures in the run with the object they meant (what a confirmation
  // would have told the robot), oldest first: a selector may learn preferences from them (5.4).
  std::vector<std::pair<std::vector<PointingVector>, std::string>> confirmed;
};

// Picks the object a gesture (its vectors, one per method recognised) refers to; nullopt for
// none.
using PointingSelector = std::function<std::optional<std::string>(
    const std::vector<PointingVector>& gesture, const PointingEvalScene& scene)>;

// The generated protocol's scenarios (hri-scenario/1 JSON), one per simulated person.
std::vector<nlohmann::json> pointing_protocol(std::uint64_t seed);

// The evaluation; `selector` ("" name) is the 5.6 selection when given.
Result<EvalOutcome> eval_pointing(const EvalArgs& args, const PointingSelector& selector = {},
                                  const std::string& selector_name = "");

}  // namespace hri
