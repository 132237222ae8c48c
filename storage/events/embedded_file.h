// Files compiled into a target by hri_embed() (cmake/HriEmbed.cmake): each generated array is
// {file name, contents} pairs ending with {nullptr, nullptr}. Declare the array you use with
// `extern const EmbeddedFile kName[];` inside namespace hri.
#pragma once

namespace hri {

struct EmbeddedFile {
  const char* name;  // file name without its folder
  const char* text;  // the file's bytes
};

}  // namespace hri
