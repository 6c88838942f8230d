#include "razor/render/image.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include "razor/core/error.h"

namespace razor {

Vec3f Image::mean() const {
  double r = 0, g = 0, b = 0;
  for (const Vec3f& p : pixels) { r += p.x; g += p.y; b += p.z; }
  const double n = std::max<size_t>(1, pixels.size());
  return {float(r / n), float(g / n), float(b / n)};
}

uint64_t filmBytes(int width, int height, int images) {
  return uint64_t(std::max(0, width)) * uint64_t(std::max(0, height)) * uint64_t(std::max(0, images)) * sizeof(Vec3f);
}

void checkFilmSize(int width, int height, int images, const std::string& source, uint64_t availableBytes) {
  const uint64_t pixels = uint64_t(std::max(0, width)) * uint64_t(std::max(0, height));
  const uint64_t bytes = filmBytes(width, height, images);
  constexpr double kGiB = 1024.0 * 1024 * 1024;
  if (pixels > kMaxFilmPixels)
    throw Error("{}: film {}x{} has {} pixels, over the limit of {} (16384 x 16384); its images would need {:.1f} GiB",
                source, width, height, pixels, kMaxFilmPixels, bytes / kGiB);
  if (bytes > availableBytes)
    throw Error("{}: film {}x{} needs {:.1f} GiB for its images ({} RGB float buffers), more than the {:.1f} GiB of "
                "memory available", source, width, height, bytes / kGiB, images, availableBytes / kGiB);
}

static bool isLinearFormat(const std::string& path) {
  auto dot = path.rfind('.');
  std::string ext = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (char& c : ext) c = char(std::tolower(c));
  return ext == "exr" || ext == "hdr" || ext == "tif" || ext == "tiff";
}

void writeImage(const Image& image, const std::string& path, const std::string& shownPath) {
  namespace oiio = OIIO;
  oiio::ImageSpec spec(image.width, image.height, 3, oiio::TypeDesc::FLOAT);
  oiio::ImageBuf buf(spec, const_cast<Vec3f*>(image.pixels.data()));
  oiio::ImageBuf out;
  if (isLinearFormat(path)) {
    out.copy(buf);
  } else {
    out = oiio::ImageBufAlgo::colorconvert(buf, "linear", "sRGB");
    out.set_write_format(oiio::TypeDesc::UINT8);
  }
  if (!out.write(path)) throw Error("cannot write image '{}': {}", shownPath.empty() ? path : shownPath, out.geterror());
}

Image readImage(const std::string& path) {
  namespace oiio = OIIO;
  oiio::ImageBuf in(path);
  if (!in.read(0, 0, true, oiio::TypeDesc::FLOAT)) throw Error("cannot read image '{}': {}", path, in.geterror());
  oiio::ImageBuf linear = isLinearFormat(path) ? in : oiio::ImageBufAlgo::colorconvert(in, "sRGB", "linear");
  const oiio::ImageSpec& spec = linear.spec();
  Image image(spec.width, spec.height);
  std::vector<float> data(size_t(spec.width) * spec.height * spec.nchannels);
  linear.get_pixels(linear.roi(), oiio::TypeDesc::FLOAT, data.data());
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    const float* px = &data[i * spec.nchannels];
    image.pixels[i] = spec.nchannels >= 3 ? Vec3f(px[0], px[1], px[2]) : Vec3f(px[0]);
  }
  return image;
}

}  // namespace razor
