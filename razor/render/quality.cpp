#include "razor/render/quality.h"

#include "razor/core/error.h"

namespace razor {

const QualityPreset& qualityPreset(const std::string& name) {
  for (const QualityPreset& q : kQualityPresets)
    if (name == q.name) return q;
  throw Error("unknown quality '{}': expected fast, balanced, high or batch", name);
}

}  // namespace razor
