// The multiresolution engine (razor/accel/multires_engine.h) as the renderer's FrameEngine: it
// builds the frame's tree with the variant's build switches, answers the rays and reports what
// the frame made. The switches arrive as a MultiresVariant from the factory (engine_factory.h),
// the one place that reads them.
#pragma once

#include <memory>

#include "razor/accel/frame_engine.h"

namespace razor {

// What a variant decides about the multiresolution engine (razor/core/config.h; the defaults are
// the `full` variant's).
struct MultiresVariant {
  bool lazyBuild = true;          // paper 4.2.2: subtrees built when a ray first reaches them
  bool hierarchicalBuild = true;  // over the scene hierarchy's proxies
  bool scanBuild = true;          // the scan SAH (off: the sorting SAH)
  bool perThreadTrees = false;    // the paper's tree per thread (off: one shared tree)
  bool multiScaleTree = true;     // paper 4.2.1's merged levels (off: patch lattices)
  int packetWidth = 8;            // lanes per packet; 1: every ray alone
  bool countTraversal = false;    // per-ray-type traversal counters (variants/counters)
};

// Adaptive: per-ray levels and geomorphs; otherwise every ray of a frame at the one level the
// nearest visible geometry asks for (the paper's uniform LOD, Figure 9).
std::unique_ptr<FrameEngine> multiresFrameEngine(bool adaptive, const MultiresVariant& variant);

}  // namespace razor
