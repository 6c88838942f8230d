// The hard-case suite (issues 7 and 14): every numerical and bad-input case we know to break
// ray tracers, as reusable functions that build their own geometry, run it through the
// binary's own engine (EngineProbe: makeFrameEngine, so `razor verify` in any variant's binary
// verifies that variant's engine: in `full` the lazy multi-scale kD-tree, geomorphs, packets and
// Catmull-Clark limit surfaces) and count what went wrong (engine_probe.h says how, and defines
// misses, double hits, winding errors and wrong closest hits). The tests (verify_test.cpp) assert
// on the counts; `razor verify` prints them for a user's own meshes; `razor verify all` writes them
// to the robustness report.
#pragma once

// The verifier's interface, room by room:
#include "razor/verify/cases.h"       // the hard cases and their CaseResult
#include "razor/verify/engine_probe.h"  // the engine probe and the judgement of rays
#include "razor/verify/shapes.h"      // generated meshes, topology, the closed-shape catalogue
#include "razor/verify/suite.h"       // the registry that runs the cases by name
#include "razor/verify/watertight.h"  // the watertightness check and sweep
