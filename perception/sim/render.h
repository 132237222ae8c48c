// Renders a scenario's scene into registered BGR + depth frames: the room, furniture and objects
// (ray-cast once, since the camera does not move within a scenario), then each person's body
// primitives ray-cast inside their screen boxes with a z-buffer, then the Kinect-like sensor
// model (perception/sim/README.md "sensor"). One thread; a Renderer is not shared.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "perception/frame.h"
#include "perception/sim/scenario.h"
#include "perception/sim/script.h"

namespace hri::sim {

// The depth standard deviation the sensor model predicts at distance z (metres): disparity noise
// and 1/8-pixel quantisation through z = b f / d, i.e. σ_z = z² / (b f) · sqrt(σ_d² + (1/8)²/12).
double predicted_depth_sigma_m(const SensorConfig& s, double z_m);

// One depth reading through the disparity model: z (metres) → raw disparity kd (eq. 10.2/10.3),
// plus `noise_px` pixels of disparity noise, quantised to 1/8 pixel, back to millimetres.
// Returns 0 outside the sensor's range.
std::uint16_t disparity_depth_mm(const SensorConfig& s, double z_m, double noise_px);

class Renderer {
 public:
  explicit Renderer(const Scenario& scenario, std::uint64_t seed);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders the present people over the static scene into `frame` (its camera, bgr and
  // depth_mm are set); `frame_seed` seeds this frame's noise. `person_pixels[i]` receives how
  // many pixels show person i.
  void render(const std::vector<PersonState>& people, std::uint64_t frame_seed, Frame& frame,
              std::vector<int>& person_pixels);

  // The noise-free depth of the last render at pixel (u, v), metres along the optical axis.
  double clean_depth_m(int u, int v) const;
  // The person (index + 1) seen at pixel (u, v) in the last render, 0 for none.
  int person_at(int u, int v) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hri::sim
