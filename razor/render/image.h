// A linear RGB float image, written as EXR (linear) or PNG (sRGB, 8 bit) through OpenImageIO.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "razor/core/vecmath.h"

namespace razor {

struct Image {
  int width = 0, height = 0;
  std::vector<Vec3f> pixels;  // row-major, top row first

  Image() = default;
  Image(int w, int h) : width(w), height(h), pixels(size_t(w) * h, Vec3f(0.f)) {}
  Vec3f& at(int x, int y) { return pixels[size_t(y) * width + x]; }
  const Vec3f& at(int x, int y) const { return pixels[size_t(y) * width + x]; }
  Vec3f mean() const;
};

// The largest film Razor renders: 2^28 pixels (16384 x 16384, 3 GiB per RGB float image). A
// documented cap, so a typo of a resolution is refused at once and the same everywhere rather
// than after minutes of allocation or by the machine's memory.
inline constexpr uint64_t kMaxFilmPixels = uint64_t(1) << 28;

// Bytes `images` RGB float images of width x height take.
uint64_t filmBytes(int width, int height, int images);
// Refuses (razor::Error naming `source`, the value and the limit) a width x height film when it
// has over kMaxFilmPixels pixels or when `images` images of it exceed `availableBytes`.
void checkFilmSize(int width, int height, int images, const std::string& source, uint64_t availableBytes);

// Writes by extension: .exr keeps linear floats, .png/.jpg convert to sRGB. Throws razor::Error
// naming `shownPath` (default: `path`; the final name when `path` is a staged temporary).
void writeImage(const Image& image, const std::string& path, const std::string& shownPath = "");
Image readImage(const std::string& path);  // linear floats (PNG is decoded from sRGB)

}  // namespace razor
