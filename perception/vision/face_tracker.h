// Face tracking (thesis 3.2.2.2): faces found by the FaceDetector are followed by CAMSHIFT on
// the hue histogram of the detected face (pixels of low saturation or value masked out), with
// the back-projection weighted by the skin probability p(a, b) (rescaled to 0..1) and (ours)
// cleared where the depth reading lies more than depth_band_m from the face's. Each track works
// on a region around its last box only, so tracking stays cheap.
//
// A track is lost (and the detector runs again on that frame) when
//   (a) its centre has stayed within stationary_px of one spot for stationary_seconds of frame
//       time (frame.time_us), as when CAMSHIFT sticks to a skin-coloured background object;
//   (b) its box holds less than min_skin_fraction skin pixels;
//   (c) its depth (median of the inner half of the box) leaves [min_depth_m, max_depth_m] (no
//       depth reading counts as out of range unless detector.reject_missing_depth is false);
//   (d) its box grows or shrinks by more than max_growth against its size at detection, or
//       less than half of it stays inside the image;
//   (e) (ours) its box grows by more than depth_growth against its size at detection scaled by
//       the depth change since (a face twice as near is twice as wide; a window that spread over
//       an arm at one depth is not a face). Shrinking is left to (d): a head turning away
//       narrows its skin.
// The detector also runs every redetect_seconds of frame time (or every redetect_frames frames,
// whichever comes first), and whenever no face is tracked: a detected face that does not overlap
// a current track starts a new track. Each new track gets a new local number (1, 2, 3 ... per
// FaceTracker, never reused); a track that continues keeps its number; a lost track simply stops
// appearing.
//
// Thread: call from the perception thread only (with async_detection the detector runs on a
// thread the tracker owns). Errors: create() returns the
// detector's Status (a missing cascade file is NotFound); process() returns InvalidArgument for a
// frame whose buffers do not match its size or whose size differs from the earlier frames'.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "perception/frame.h"
#include "perception/vision/face_detector.h"
#include "perception/vision/skin_model.h"
#include "storage/events/status.h"

namespace hri {

struct FaceObservation {
  int track = 0;             // local face-track number: new for each (re)detection, never reused
  FaceBox box;               // pixels in the colour image
  bool detected = false;     // this frame's box came from the detector (else from CAMSHIFT)
  double skin_fraction = 0;  // share of skin pixels in the box
  double depth_m = 0;        // face depth (z, metres), 0 when unknown
  Vec3 camera_position;      // face centre in camera coordinates, metres (0 when depth unknown)
  double confidence = 0;     // 0..1, how sure the tracker is
};

struct FaceTrackerOptions {
  FaceDetectorOptions detector;     // its depth gate is also the tracker's (c)
  double stationary_seconds = 5.0;  // (a): how long a centre may stay put
  double stationary_px = 2.0;       // (a): moving less than this from the spot is staying put
  double min_skin_fraction = 0.15;  // (b): lower than the detector's gate (a turned head)
  double max_growth = 2.0;          // (d): box width within [1/g, g] x its width at detection
  double redetect_seconds = 0.5;    // periodic detection for new faces, frame time
  int redetect_frames = 15;         // ... or every this many frames (0: time only)
  int hue_bins = 16;                // hue histogram bins (OpenCV hue 0..180)
  int min_saturation = 40;          // pixels below are left out of the hue histogram and
  int min_value = 40;               //   the back-projection (hue is meaningless there)
  bool weight_by_skin = true;       // multiply the back-projection by p(a, b) / max p
  double search_margin = 0.5;       // CAMSHIFT region: the box grown by this times its size
                                    //   on each side
  // (e): box width at most g x its width at detection times depth at detection / depth
  // (0: off). With depth_band_m a false detection on a waving hand (demo, frame 334) was followed
  // over the forearm from 50 to 93 px at one depth, under max_growth, and became a second person.
  double depth_growth = 1.5;
  // Ours: back-projection pixels whose depth reading lies more than this from the face's last
  // depth are not the face (0: off). A palm held before the chin is skin of the face's hue a
  // forearm nearer the camera: without the band CAMSHIFT's window spread over it (48 to 104 px in
  // four frames), the track was lost and found again 64 times in 10 s, and the hand tracker's face
  // region, which is this box, covered the palm.
  double depth_band_m = 0.15;
  // Detection on a thread of its own (ours): a due detection takes a copy of the frame to the
  // detector thread and process() returns at once with the tracks; its faces join in the first
  // process() after it finished (their tracks started on the frame they were found in, then
  // followed onto the current one). The cascade costs ~30 ms a run here, which on the
  // per-frame path broke the 33 ms frame budget every half second (bench_loop: face p99 32 ms,
  // frame p99 34-46 ms). Off: detection inline, frame by frame deterministic (evaluations,
  // tests, unpaced sources); the pipeline turns it on for paced sources.
  bool async_detection = false;
};

class FaceTracker {
 public:
  static Result<std::unique_ptr<FaceTracker>> create(const FaceTrackerOptions& options = {});
  ~FaceTracker();
  FaceTracker(const FaceTracker&) = delete;
  FaceTracker& operator=(const FaceTracker&) = delete;

  // The faces in this frame (tracks that continue keep their number; a lost track just stops
  // appearing).
  Result<std::vector<FaceObservation>> process(const Frame& frame);

  // Work done on the last process() call, for benchmarks: whether the detector ran.
  bool last_frame_detected() const;
  const SkinModel& skin_model() const;

 private:
  struct Impl;
  explicit FaceTracker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hri
