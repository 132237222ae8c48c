// Emotion clips from a folder in the Bandai-Namco-Research-Motiondataset-1 layout
// (../shared/data/bandai-namco-motion-emotion/README.md): data/<stem>.bvh + data/<stem>.json
// ({"content": C, "style": S}), cfg/content_label.txt and cfg/style_label.txt (line index = id).
// The files are read unmodified and converted in memory (the licence forbids committing
// converted data). Styles kept: angry, happy, sad and normal (as "neutral"); clips of other
// styles are counted as skipped. Any thread.
#pragma once

#include <string>
#include <vector>

#include "perception/emotion/body.h"
#include "perception/emotion/classifier.h"
#include "storage/events/status.h"

namespace hri::emotion {

// The classes in the order every report uses.
const std::vector<std::string>& emotion_classes();  // angry, happy, neutral, sad

struct Clip {
  std::string stem;     // file name without extension
  std::string content;  // "walk", "bow", ...
  int label = 0;        // index into emotion_classes()
  double dt_s = 0;      // frame time
  std::vector<Body> frames;
};

struct ClipSet {
  std::vector<Clip> clips;  // sorted by stem
  int skipped = 0;          // clips of other styles
};

// InvalidArgument/NotFound naming the file for a missing cfg, a BVH that does not parse or a
// skeleton that lacks joints (the "bandai" mapping).
Result<ClipSet> load_clips(const std::string& dir);

// How a clip becomes frame samples (the same rule offline and online).
struct SamplingOptions {
  double step_s = 0.2;         // candidates every 0.2 s
  double window_s = 0.5;       // motion features over +-0.5 s
  double keep_fraction = 0.5;  // the more expressive half of the candidates by motion energy (7.4)
};

// The choices train() makes by its inner cross-validation for frame_features() vectors:
// Table 7-1 with the hand shape and motion features (0..44), or with the trunk features as well
// (all), each without and with balanced class weights.
std::vector<TrainVariant> default_variants();

// The expressive frames of a clip as samples (group = its content's index in `contents`, which
// grows as new contents appear; clip = `clip_index`).
std::vector<Sample> clip_samples(const Clip& clip, int clip_index,
                                 std::vector<std::string>* contents, const SamplingOptions& o = {});

}  // namespace hri::emotion
