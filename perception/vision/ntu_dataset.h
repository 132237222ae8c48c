// Reader for the NTU Microsoft Kinect Hand Gesture dataset layout (../shared/data/
// ntu-kinect-hand-gestures/README.md): Image/P<s>/G<g>/<n>.jpg (colour, 640x480) and
// Depth/P<s>/G<g>/<n>.txt.gz (gzip text: 480 lines of 640 comma-separated depths in mm, 0 = no
// reading), the same frame. Any thread; no shared state.
//
// Registration: despite its README, the dataset's depth is the Kinect's unregistered depth image
// (the person's silhouette in depth sits ~40 px left of and above the person in colour). The
// loader registers it to the colour image, as Frame promises, with the affine map
//   u_colour = s * (u_depth - 320) + 320 + dx,  v_colour = s * (v_depth - 240) + 240 + dy
// (nearest neighbour; colour pixels no depth pixel lands on read 0 = no reading). The defaults
// were estimated on 20 frames of subjects P1-P2 by maximising the mean colour gradient magnitude
// under the depth discontinuities (> 150 mm between neighbours) over s in 0.85..1.15, dx, dy in
// -80..40 / -50..50 px; the map fits P3-P4 frames equally well by eye. The depth-dependent
// parallax of the two cameras (~11 px at 1.2 m) is folded into the constant for people at ~1-1.5 m.
#pragma once

#include <string>
#include <vector>

#include "perception/frame.h"
#include "storage/events/status.h"

namespace hri {

struct NtuCase {
  std::string subject;     // "P1"
  std::string gesture;     // "G3"
  int variation = 0;       // 1..10
  std::string image_path;  // .../Image/P1/G3/7.jpg
  std::string depth_path;  // .../Depth/P1/G3/7.txt.gz
};

// Every case under root whose colour image has a depth file, sorted by subject, gesture and
// variation (numerically). NotFound when root has no Image/ folder; a colour image without its
// depth file is an InvalidArgument naming it (never dropped quietly).
Result<std::vector<NtuCase>> list_ntu_cases(const std::string& root);

// Reads one depth file (gzip or plain text) into width*height millimetres, row-major.
// InvalidArgument naming the file and line when it is not height lines of width numbers.
Result<std::vector<std::uint16_t>> read_ntu_depth(const std::string& path, int width = 640,
                                                  int height = 480);

struct NtuRegistration {
  double scale = 0.89;      // s above
  double dx = 21, dy = 15;  // pixels
  bool enabled = true;      // false: the depth exactly as stored (unregistered)
};

// The case as a Frame: colour decoded to BGR, depth read and registered, the default (Kinect v1)
// CameraModel, index and time_us as given.
Result<Frame> load_ntu_frame(const NtuCase& c, std::int64_t index = 0, std::int64_t time_us = 0,
                             const NtuRegistration& registration = {});

}  // namespace hri
