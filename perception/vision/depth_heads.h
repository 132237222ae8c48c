// Heads from depth alone: a second source of face candidates beside the cascades (the face
// detector confirms them with colour; see face_detector.h). A person in a depth image is a
// foreground region and the head is the top of it: a rounded region about a head wide with
// something much wider (the shoulders) below it.
//
// Method. The depth is sampled every `grid` pixels. The range [min_depth_m, max_depth_m] is
// covered by overlapping slices slice_m thick, every slice_step_m; a slice thin enough to hold a
// head and shoulders but not a hand held ~0.3 m in front of the face, so a raised hand neither
// hides the head's outline nor passes for it. In each slice, each 8-connected region of samples
// is a candidate silhouette and each local minimum of its top profile (the topmost sample per
// column, lowest row within half a head's width either side, not touching the image's top
// edge) a candidate head top. With z = median depth of the silhouette's samples in the head's
// rows (head_height_m below the top, within half a head either side), the candidate is a head
// when
//   - its width half a head below the top (the samples of that row joined across gaps up to
//     max_gap_m and across anything nearer, around the top's column) is within
//     [min_head_width_m, max_head_width_m]; where something nearer (a hand) ends that row on
//     one side, the visible part must be at most max_head_width_m and the row including what
//     hides it at least min_head_width_m, and the head is taken typical_head_m wide from its
//     visible side, and
//   - the silhouette's span shoulder_drop_m below the top (within shoulder_window_m of the
//     head's centre) is at least shoulder_ratio times the head's width and at least
//     min_shoulder_m (a raised forearm or a post is not wider below), and
//   - the outline at mid-height is the head's own on at least one side: the run of silhouette
//     samples there may pass behind something nearer (a hand before the face) but must end in
//     the head's own samples on one side (a strip of wall between two nearer things is no head).
// The same head found in several slices is kept once: the one from the slice centred nearest
// its depth (heads whose 3-D tops are within same_head_m are one).
//
// Thread: any; the function only reads its arguments. A frame without depth has no heads.
#pragma once

#include <vector>

#include "perception/frame.h"

namespace hri {

struct DepthHeadOptions {
  double min_depth_m = 1.0;  // heads searched for between these depths
  double max_depth_m = 4.0;
  double slice_m = 0.45;       // depth slice thickness
  double slice_step_m = 0.15;  // slice spacing
  int grid = 4;                // depth sampled every this many pixels in x and y
  double head_height_m = 0.22;
  double min_head_width_m = 0.10;
  double max_head_width_m = 0.30;
  double typical_head_m = 0.16;     // assumed width of a head whose one side is hidden
  double max_gap_m = 0.03;          // gaps (noise, a hand's shadow) joined in the head's row
  double shoulder_drop_m = 0.37;    // where the shoulders are measured, below the head's top
  double shoulder_window_m = 0.35;  // ... within this of the head's centre, either side
  double shoulder_ratio = 1.5;      // shoulder span / head width, at least
  double min_shoulder_m = 0.26;     // shoulder span, at least (P1-P2: true heads >= 0.27 m)
  double same_head_m = 0.2;
};

struct DepthHead {
  double top_u = 0, top_v = 0;  // pixels: the head's centre column and its top row
  double width_px = 0;          // the head's width at mid-height, pixels
  double depth_m = 0;           // median depth of the head
  double width_m = 0;           // the head's width at mid-height, metres
  double shoulder_m = 0;        // the silhouette's span at shoulder height, metres
  double slice_near_m = 0;      // the slice it was found in
};

// The heads in the frame, nearest first.
std::vector<DepthHead> find_depth_heads(const Frame& frame, const DepthHeadOptions& options = {});

}  // namespace hri
