// The server's configuration: every option with its documented default (README "Configuration"),
// read from an optional JSON file and then overridden by command-line flags.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "fusion/world.h"  // CameraMount
#include "storage/events/status.h"

namespace hri {

struct Config {
  std::string db = "var/hri.db";          // the event log (SQLite)
  std::string bind = "127.0.0.1";         // HTTP/WebSocket listen address
  int port = 8080;                        // listen port (0: ephemeral, printed at start)
  std::string web_root;                   // dashboard files (default: the source tree's web/)
  std::string schema_dir;                 // extra event schemas <type>.v<N>.json (integrators)
  std::string signing_key;                // Ed25519 key for checkpoints (default: <db>.signing-key)
  int http_threads = 2;                   // API I/O threads
  std::int64_t body_limit = 4 << 20;      // largest request body, bytes
  std::int64_t max_batch = 10000;         // most events in one POST
  std::int64_t ws_queue_limit = 10000;    // events a stream client may lag before it is closed
  std::int64_t queue_capacity = 100000;   // events waiting for the log writer
  std::int64_t max_group_events = 10000;  // events in one group commit
  std::int64_t checkpoint_every = 10000;  // signed log.checkpoint every N events
  std::int64_t reducer_checkpoint_every = 1000;  // reducer state saved every N events
  // Perception. "auto": a Kinect when one is attached, else the bundled demo scenario into
  // demo_db (simulated, never into the robot's own log); "none": no perception; or a source
  // spec: kinect, fakenect:DIR, recorded:DIR, sim:SCENARIO.
  std::string source = "auto";
  std::string demo_db = "var/demo.db";  // the log the auto-fallback demo writes
  std::int64_t stall_after_ms = 2000;   // no frame this long → sensor.status stalled
  std::int64_t sim_seed = 1;            // the simulator's noise and behaviour seed
  // A simulated scene's commands are performed by the reference navigation client, in the
  // server's process, over its own API (issue 12 "The loop"); it takes simulated commands only.
  bool sim_navigation = true;
  bool source_loop = false;  // start a scenario (or recording) again at its end (soaks, demos)
  // Where a scenario's play_motion clips are (the shared data sets; relative: from the working
  // directory, so `../shared/data` from the repository root).
  std::string data_root = "../shared/data";
  bool source_realtime = true;  // pace recordings, dumps and scenarios at their frame rate;
                                // false: as fast as perception runs (tests, batch runs)
  // The moving camera (issue "Pointing", World model): where the camera sits on the robot,
  // {"x", "y", "height_m", "yaw_deg", "tilt_deg"} (metres from the base centre, x forward;
  // degrees relative to the base heading, tilt + looks down; keys left out take CameraMount's
  // defaults 0, 0, 1.0, 0, 0). Set: each frame's camera pose is the robot.pose at the frame's
  // time composed with this mount (fusion/world.h camera_pose_at). null (default): the source's
  // own camera pose, robot.pose ignored by perception.
  std::optional<CameraMount> camera_mount;
  // Speech (server/speech_wiring.h): the robot's voice, its speaker and the live microphone.
  std::string voice = "en-us";                // default espeak-ng voice of robot.say
  std::int64_t voice_rate_wpm = 160;          // default speaking rate, words a minute
  std::int64_t voice_cache_bytes = 16 << 20;  // rendered robot.say WAVs kept in memory
  std::string speaker;             // ALSA playback device that speaks each robot.say ("" = off)
  std::string mic;                 // ALSA capture device of the live microphone ("" = off)
  bool speech_recognition = true;  // load pocketsphinx: the source's and the mic's audio become
                                   // speech.utterance events, POST /api/v1/audio recognises
  // Understanding and dialogue (fusion/dialogue.h): the command table (thesis Table 6-1 and the
  // fusion weights), format hri-command-table/1; "" = the bundled fusion/models/command_table.json.
  std::string command_table;
  // Commands (server/command_webhook.h): POST each live command.issued / command.stop envelope
  // to this URL, http://host:port/path ("" = off; https is refused at start-up).
  std::string command_webhook;
  // People (fusion/people.h, server/people_wiring.h): days raw face images are kept after
  // enrolment when a person's consent keeps them and names no number of its own (templates stay
  // until erasure). 0 = never kept beyond the day.
  std::int64_t face_image_days = 30;
  // Identify people in view by face (perception/identity); false: nobody is identified.
  bool identification = true;
  // Emotion (issue 10): the model file `hri emotion train` wrote ("" = none: the emotion stage
  // reports "no model" in /health and estimates nothing), and the alert rule's persistence of a
  // negative state in seconds of event time (fusion/emotion.h).
  std::string emotion_model;
  double emotion_alert_s = 120;
  // Access (api/auth.h, README "Access"): "on" (default) or "off" (no tokens asked: tests, a
  // developer's loopback). tokens_file holds the tokens' hashes ("" = <db>.tokens.json); on a
  // first start with no admin token one is made and its secret written to admin_token_file
  // ("" = <db>.admin-token), mode 0600. Auditors see personal fields only when
  // auditor_sees_personal. Binding to a non-loopback address needs tls_cert and tls_key (PEM)
  // unless insecure_bind is set.
  std::string auth = "on";
  std::string tokens_file;
  std::string admin_token_file;
  bool auditor_sees_personal = false;
  std::string tls_cert;
  std::string tls_key;
  bool insecure_bind = false;
  // Safety of motion (api/README.md "Heartbeat and stop acknowledgement", fusion/dialogue.h):
  // the command stream's heartbeat bound and stop re-send interval, and the running command's
  // timeouts in seconds of event time (0: none).
  std::int64_t nav_heartbeat_ms = 10000;
  std::int64_t stop_resend_ms = 1000;
  double command_accept_timeout_s = 10;
  double command_done_timeout_s = 600;

  // Reads a JSON object of the options above; unknown keys and wrong types are errors that name
  // the key.
  // `base` gives the values of options the JSON leaves out (the defaults when omitted).
  static Result<Config> from_json(const nlohmann::json& j, Config base);
  static Result<Config> from_json(const nlohmann::json& j);
  static Result<Config> from_file(const std::string& path, Config base);
  static Result<Config> from_file(const std::string& path);
  nlohmann::json to_json() const;
  // Hex SHA-256 of the canonical (sorted-key, compact) JSON of the effective configuration.
  std::string hash() const;
};

}  // namespace hri
