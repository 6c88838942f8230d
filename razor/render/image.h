// A linear RGB float image, written as EXR (linear) or PNG (sRGB, 8 bit) through OpenImageIO.
#pragma once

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

// Writes by extension: .exr keeps linear floats, .png/.jpg convert to sRGB. Throws razor::Error.
void writeImage(const Image& image, const std::string& path);
Image readImage(const std::string& path);  // linear floats (PNG is decoded from sRGB)

}  // namespace razor
