// The simple hand detector by depth of thesis 4.2.1 (equations 4.1 and 4.2): the hand is taken
// to be the nearest thing to the camera that is big enough not to be noise. It assumes the
// gesturing hand is held in front of the body (as people do when they want a robot to see a
// posture); with no hand in front, the nearest big enough surface (the body, a chair) is what it
// reports, so callers must not read "found" as "a hand is there" without other cues.
//
// Method. Over the valid depths (non-zero, within [min_depth_m, max_depth_m]) of the region of
// interest, d_min is the smallest depth; N (4.1) counts the points with
// d_min <= depth <= d_min + thickness_m. When N is below the threshold those points are noise,
// the set S1 of 4.2, and d_min becomes the smallest depth outside S1. Interpretation: S1 is the
// whole band that was counted in N (4.1 counts it, 4.2 excludes it), so the next d_min lies
// beyond d_min + thickness_m; the points of a rejected band never join a later band. The loop
// ends at the first band with N at least the threshold (the hand: its points are the band's) or
// when no points are left (found = false).
//
// Threshold. A hand covers fewer pixels far away, so the threshold is an area in square metres
// seen at d_min: max(min_points, min_area_m2 * fx * fy / d_min^2) pixels.
//
// Cost: one pass over the region to build a 1 mm depth histogram, band counts from its prefix
// sums (exact, no re-scanning per d_min), one more pass to average the hand's points.
//
// Thread: any; the function only reads its arguments.
#pragma once

#include "perception/frame.h"
#include "storage/events/sensing_events.h"  // PixelBox
#include "storage/events/status.h"

namespace hri {

struct HandDepthOptions {
  // T of 4.1, metres: the band behind d_min taken as the hand. The thesis gives no value; 0.08 m
  // holds a palm (~0.03 m) with curled or spread fingers and the Kinect's depth noise at 1-2 m
  // (a few cm), and is shallower than the ~0.3 m between a presented hand and the chest.
  double thickness_m = 0.08;
  // The N threshold of 4.1: a band is a hand when it has at least
  // max(min_points, min_area_m2 * fx * fy / d_min^2) points. 0.006 m^2 is a third of an open
  // hand (0.1 x 0.18 m), about a fist seen from the front: 646 px at 1.6 m, 2,584 px at 0.8 m.
  double min_area_m2 = 0.006;
  int min_points = 50;
  double min_depth_m = 0.5;  // depths outside [min_depth_m, max_depth_m] are ignored
  double max_depth_m = 4.0;
  // Region searched, pixels; w or h <= 0 means the whole frame. Clipped to the frame; a region
  // wholly outside it is an InvalidArgument.
  PixelBox roi;
};

struct HandDetection {
  bool found = false;
  Vec3 camera_position;    // mean of the hand's points in camera coordinates, metres
  double depth_m = 0;      // d_min of the hand's band, metres
  int points = 0;          // N of the hand's band
  double u = 0, v = 0;     // mean pixel of the hand's points
  PixelBox box;            // bounding box of the hand's points, pixels
  int rejected_bands = 0;  // bands nearer than the hand taken as noise (S1 sets)
};

// InvalidArgument when the frame's depth is not width*height values, its size is not positive,
// the options are out of range (thickness <= 0, min_depth >= max_depth) or the region misses the
// frame. A frame without readings in range gives found = false.
Result<HandDetection> detect_hand_by_depth(const Frame& frame,
                                           const HandDepthOptions& options = {});

}  // namespace hri
