// `hri eval identity [--train DIR] --data DIR [--seed N] [--json]`: face identification (issue 8
// "People", evaluation) on folders in the orl-faces format (`<person>/<image>`, PNG, JPEG or
// binary PNM images; the person is the folder's name). Every image goes through
// FaceIdentifier::encode_crop as a whole face photo.
//
// With --train: every image of every person in --train is enrolled, every image in --data is
//   identified with the IdentityOptions defaults. rank1 = decisions naming the right person over
//   the images of enrolled people; false_accept = decisions naming anyone over the images of people
//   not in --train (they must come out unknown or ambiguous).
// Without --train (10 seeded splits of --data, seeds N .. N + 9, --seed N default 1; the first
//   split's tables in full, then every split's report half pooled, with the defaults' figures and
//   the fit halves pooled beside): in each split the people are shuffled and cut into a fit
//   half and a report half; in each half every 4th person (after shuffling) is a
//   stranger, never enrolled. For k = 1, 3, 5 each other person enrols k of their images (chosen
//   by the same seed) and the rest are identified against the gallery of every enrolled person of
//   both halves. The thresholds (accept_distance, ambiguity_margin) are chosen on the fit half's
//   probes (the highest open-set rank-1 with false accepts <= 5%) and reported on the report half's
//   alone; the report half's figures with the IdentityOptions defaults are printed beside them.
//   People with fewer than k + 1 images are strangers only at that k.
// Per k: closed-set rank-1 (the best candidate, no rejection), open-set rank-1, enrolled probes
//   rejected (unknown) or ambiguous, strangers accepted / ambiguous / unknown.
// Beside, per k: the same recogniser with Hellinger distances only (its thresholds fitted the same
//   way). Then the baseline protocol: the first 5 images (in numeric order) of every
//   person with 8 enrolled, the other 3 identified, closed-set rank-1 (LBPH 0.949, Eigenfaces
//   0.957, Fisherfaces 0.897 in the issue).
// Last line: `identity: rank1=… false_accept=… closed_rank1=…` (k = 5, the 10 report halves
//   pooled, each with its own split's fitted thresholds; with --train: the defaults) then
//   k-specific keys `rank1_k1=…`, …, `baseline_protocol_rank1=…`. One report half is 45 probes at
//   k = 5 (one error = 2.2 points), hence the pooling over splits.
#pragma once

#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

Result<EvalOutcome> eval_identity(const EvalArgs& args);

}  // namespace hri
