// The one place that reads the split-shading switch: the variant's default shading mode.
#include "razor/core/config.h"
#include "razor/shade/integrator.h"

namespace razor {

ShadingMode variantShadingMode() { return config::kSplitShading ? ShadingMode::Split : ShadingMode::HitPoint; }

}  // namespace razor
