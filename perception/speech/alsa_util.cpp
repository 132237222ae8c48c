#include "perception/speech/alsa_util.h"

#include <alsa/asoundlib.h>

namespace hri::speech {
namespace {

void ignore_alsa_error(const char*, int, const char*, int, const char*, ...) {}

}  // namespace

void quiet_alsa_errors() {
  static const bool once = [] {
    snd_lib_error_set_handler(ignore_alsa_error);
    return true;
  }();
  (void)once;
}

}  // namespace hri::speech
