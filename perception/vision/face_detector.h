// Face detection (thesis 3.2.2.1): OpenCV's Viola-Jones/Lienhart cascades from Debian's
// opencv-data (under HRI_OPENCV_DATA_DIR, /usr/share/opencv4; never downloaded), with the
// candidates refined by colour and depth:
//   1. search regions from skin and depth (scale from depth): the depth range [min_depth_m,
//      max_depth_m] is cut into bands (each band_ratio times the last); in each band, the 8x8
//      pixel cells where >= 20% of the sampled pixels are skin with a depth in the band form
//      blobs, and each blob's box, grown by half the largest face, is searched only for the face
//      sizes that band allows (fx * face_width_m / z within size_tolerance, and >= min_size_px).
//      Every configured cascade runs there, for faces of at least full_res_below_px, on the
//      grey image scaled by detect_scale (a cascade finds faces of at least its window /
//      detect_scale there). Far faces, from min_size_px (20 px: a 0.16 m face at ~4 m) up to
//      full_res_below_px, are searched at full resolution only around the depth heads
//      (depth_heads.h) whose depth allows them: a box 3 face widths wide around where the face
//      would be. Both equalised by CLAHE (local contrast: a face against a
//      bright background keeps its detail), with a low neighbour count (recall first; the gates
//      below remove what that lets through). A frame without depth (or reject_missing_depth =
//      false) is searched whole, for every size from full_res_below_px to the size at
//      min_depth_m;
//   2. each candidate is measured: skin_fraction = share of skin pixels in the box (SkinModel's
//      decision), depth = median of the valid depth in the inner half of the box (50% of its
//      width and height, at least 10% of those pixels valid);
//   3. gates: skin_fraction >= min_skin_fraction; depth within [min_depth_m, max_depth_m];
//      box width within a factor size_tolerance of the width a face_width_m box has at that
//      depth (fx * face_width_m / z). A candidate without depth (no reading: too near, too far,
//      or a dark/shiny surface) is rejected unless reject_missing_depth is false, in which case
//      it passes the depth and size gates with depth 0;
//   4. survivors that overlap (intersection over the smaller box >= 0.5) are merged into one
//      face whose box is the vote-weighted mean (votes = the cascades' neighbour counts);
//   5. one face per person: faces whose 3-D centres are closer than same_person_m are the same
//      person, and only the one with the most votes is kept.
//   6. depth heads (depth_heads = true; depth_heads.h): each head found in the depth image
//      proposes a face box of face_width_m at the head's depth (fx * face_width_m / z wide,
//      centred head_face_drop_m below the head's top). It becomes a face only when it is
//      face-like in colour: of the pixels at the head's depth (within head_depth_band_m) in the
//      box's central 60%, at least head_min_face_skin are skin (pixels nearer than the head, a
//      hand held in front of the face, do not count); the strip of the top head_hair_m of the
//      head (central 60% of its width) has depth readings at the head's depth on at least
//      head_min_hair_valid of its pixels and at most head_max_hair_skin of them skin (and, with
//      head_hair_darker, is darker on average than the face pixels: on P1-P2 this lost more
//      faces than it removed false ones, so it is off) (hair above a face; a person seen from
//      behind has hair where the face would be and fails the skin test; a skin-coloured wall fails
//      the hair test). A confirmed head is added only when no cascade face is on that person
//      (same_person_m).
// With refine = false the detector is the raw cascade: the first cascade alone on the full image,
// no gates, no merging (the baseline that `hri eval faces` compares against).
//
// Thread: a FaceDetector is single-threaded (OpenCV cascades keep scratch state); use one per
// thread. Errors: create() returns NotFound naming a missing cascade file; detect() returns
// InvalidArgument for a frame whose buffers do not match its size.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "perception/vision/depth_heads.h"
#include "perception/vision/skin_model.h"
#include "storage/events/status.h"

namespace hri {

struct FaceBox {
  double x = 0, y = 0, w = 0, h = 0;  // pixels in the colour image (top-left corner, size)
};

struct FaceDetectorOptions {
  // Cascade files: absolute, or relative to HRI_OPENCV_DATA_DIR (/usr/share/opencv4).
  // The raw detector uses the first one.
  // Defaults chosen on subjects P1-P2 of the NTU set within the 25 ms budget (alt2 + default
  // found 1% more faces there but took ~32 ms).
  std::vector<std::string> cascades = {"haarcascades/haarcascade_frontalface_alt2.xml",
                                       "lbpcascades/lbpcascade_frontalface.xml"};
  double scale_factor = 1.1;  // pyramid step of detectMultiScale
  int min_neighbours = 2;     // per cascade (refined); the raw detector uses raw_min_neighbours
  int raw_min_neighbours = 3;
  // Smallest face, full-resolution pixels: 20 = the alt2 window, a 0.16 m face at ~4 m.
  int min_size_px = 20;
  int raw_min_size_px = 40;    // the raw baseline's smallest face (a 0.16 m face at ~2 m)
  double detect_scale = 0.5;   // the cascades run on the image scaled by this (refined only) ...
  int full_res_below_px = 40;  // ... except for faces narrower than this: full resolution
  double clahe_clip = 3.0;     // CLAHE clip limit (8x8 tiles) of the refined detector's grey image
  double band_ratio = 1.4;     // depth bands of the search regions: each this times the last
  bool refine = true;          // false: raw first cascade, full resolution, no gates (baseline)

  double min_skin_fraction = 0.2;  // share of skin pixels in the box
  double min_depth_m = 1.0;        // depth gate (thesis: 1 to 4 m)
  double max_depth_m = 4.0;
  bool reject_missing_depth = true;  // a face with no depth reading fails the depth gate
  // A cascade's box around a 0.16 m wide face is ~1.2 times wider (median 1.18 on P1-P2).
  double face_width_m = 0.19;   // expected box width in metres, for the size in pixels
  double size_tolerance = 1.5;  // box width within [1/t, t] x expected; <= 0: no size gate
  double same_person_m = 0.3;   // faces closer than this in 3-D are one person

  // Depth heads (step 6). Thresholds chosen on subjects P1-P2 of the NTU set.
  bool depth_heads = true;
  DepthHeadOptions heads;
  double head_face_drop_m = 0.13;    // face box centre below the head's top
  double head_depth_band_m = 0.12;   // pixels within this of the head's depth are the head's
  double head_min_face_skin = 0.4;   // skin share of the face box's head pixels, at least
  double head_hair_m = 0.06;         // the hair strip: the head's top this many metres
  double head_min_hair_valid = 0.3;  // share of the strip at the head's depth, at least
  double head_max_hair_skin = 0.8;   // skin share of the strip's head pixels, at most
  bool head_hair_darker = false;     // the strip darker than the face pixels on average
};

// One cascade detection, measured and gated; detect() returns the accepted, merged faces.
struct FaceCandidate {
  FaceBox box;
  int votes = 0;             // neighbour counts summed over the merged detections
  double skin_fraction = 0;  // share of skin pixels in the box
  double depth_m = 0;        // median depth of the box's inner half, 0 when unknown
  Vec3 camera_position;      // box centre at depth_m, camera coordinates (metres)
  std::string rejected_by;   // empty when accepted; else "skin", "depth", "size", "person",
                             //   "head-skin", "head-hair" (a depth head not confirmed)
  std::string cascade;       // the file of the (first) detection; "depth-head" for step 6
};

struct FaceDetection {
  std::vector<FaceCandidate> faces;       // accepted, merged, one per person, most votes first
  std::vector<FaceCandidate> candidates;  // every cascade detection, gated (rejected_by says
                                          // which gate; "" = merged into a face), and merged
                                          // faces dropped as a second face of one person
};

class FaceDetector {
 public:
  // Loads the cascades and uses `skin` (nullptr: SkinModel::builtin()); `*skin` must outlive
  // the detector.
  static Result<std::unique_ptr<FaceDetector>> create(const FaceDetectorOptions& options = {},
                                                      const SkinModel* skin = nullptr);
  ~FaceDetector();
  FaceDetector(const FaceDetector&) = delete;
  FaceDetector& operator=(const FaceDetector&) = delete;

  // The accepted faces in this frame, best (most votes) first.
  Result<std::vector<FaceCandidate>> detect(const Frame& frame);
  // The faces and every measured cascade detection behind them. For evaluation and debugging.
  Result<FaceDetection> detect_all(const Frame& frame);

  const FaceDetectorOptions& options() const;
  const SkinModel& skin_model() const;

 private:
  struct Impl;
  explicit FaceDetector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The cascade file path for a name as in FaceDetectorOptions::cascades.
std::string cascade_path(const std::string& name);

}  // namespace hri
