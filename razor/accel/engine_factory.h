// The one place that reads the variant's compile-time switches for the visibility engines
// (razor/core/config.h, variants/*.cmake): which engine this binary renders with, and how.
#pragma once

#include <memory>

#include "razor/accel/frame_engine.h"

namespace razor {

// The engine of this binary's variant (razor/core/config.h): the multiresolution engine with
// per-ray adaptive level of detail, or at one uniform level (adaptive_lod=0).
std::unique_ptr<FrameEngine> makeFrameEngine();

// Whether this binary's variant traces ray packets (all but variants/single_ray): the renderer then
// also hands the engine its camera rays in blocks of pixels.
bool variantRayPackets();

// The multiresolution engine with this variant's build switches, adaptive (per-ray LOD) or at
// one uniform level per frame, whatever the variant's LOD switch (for tests and tools that
// compare the two in one binary).
std::unique_ptr<FrameEngine> makeMultiresFrameEngine(bool adaptive);

}  // namespace razor
