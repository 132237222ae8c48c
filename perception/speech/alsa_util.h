// What the ALSA users of perception (the robot's speaker in voice.cpp, the live microphone in
// sources/alsa_mic.cpp) share. Any thread.
#pragma once

namespace hri::speech {

// ALSA prints its own complaints on stderr (a missing card, an unknown PCM); the Status the
// callers return says the same, once, where it is reported. Installs a silent handler once.
void quiet_alsa_errors();

}  // namespace hri::speech
