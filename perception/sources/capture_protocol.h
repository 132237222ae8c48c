// The byte stream from the libfreenect capture child (`hri _freenect-capture`, see
// freenect_capture.h) to the kinect / fakenect source, over a pipe on the child's stdout. Both
// ends run on the same machine from the same binary, so integers are in host byte order.
//
// The stream is a sequence of messages, each a 12-byte header then `payload_bytes` bytes:
//
//   offset size  field
//   0      4     magic "HFC1"
//   4      4     type (uint32): 1 hello, 2 frame, 3 error, 4 end
//   8      4     payload_bytes (uint32), at most kMaxPayload
//
//   hello  payload: CaptureHello. Sent once, after the device is open and streaming.
//   frame  payload: CaptureFrameHeader, then width*height uint16 depth samples (raw 11-bit
//          disparity, or mm registered to colour, per depth_format), then width*height*3 bytes
//          of RGB (R, G, B per pixel, row-major).
//   error  payload: uint32 status code (Status::Code), then a UTF-8 message (no terminator).
//          The child exits after sending it.
//   end    empty payload: a fakenect dump played through. The child exits after sending it.
//
// Anything else (bad magic, unknown type, wrong sizes, EOF mid-message) is a protocol error.
#pragma once

#include <cstdint>

namespace hri::capture {

constexpr char kMagic[4] = {'H', 'F', 'C', '1'};
constexpr std::uint32_t kMaxPayload = 16u << 20;

enum class MsgType : std::uint32_t { kHello = 1, kFrame = 2, kError = 3, kEnd = 4 };
enum class DepthFormat : std::uint32_t {
  kRaw11Bit = 0,      // raw disparity in the depth camera's image (FREENECT_DEPTH_11BIT)
  kRegisteredMm = 1,  // mm along z, registered to colour by libfreenect (DEPTH_REGISTERED)
};

struct MsgHeader {
  char magic[4];
  std::uint32_t type;
  std::uint32_t payload_bytes;
};
static_assert(sizeof(MsgHeader) == 12);

struct CaptureHello {
  std::uint32_t devices;  // freenect_num_devices() when the child opened device 0
  std::uint32_t replay;   // 1 when the child runs the fakenect replay library
};
static_assert(sizeof(CaptureHello) == 8);

struct CaptureFrameHeader {
  std::int64_t depth_time_us;   // CLOCK_REALTIME when the depth callback ran, µs since the epoch
  std::int64_t video_time_us;   // CLOCK_REALTIME when the video callback ran
  std::uint32_t depth_stamp;    // the device's (or the dump's) depth timestamp
  std::uint32_t video_stamp;    // the device's (or the dump's) video timestamp
  std::uint32_t width, height;  // pixels, both images (640x480)
  std::uint32_t depth_format;   // DepthFormat
  std::uint32_t reserved;       // 0
};
static_assert(sizeof(CaptureFrameHeader) == 40);

}  // namespace hri::capture
