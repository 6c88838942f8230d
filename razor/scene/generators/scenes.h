// Each generated scene's entry point (one file per scene beside this one); the registry that
// names them is razor/scene/generators.cpp.
#pragma once

#include "razor/scene/generators.h"

namespace razor::generators {

namespace courtyard { Scene generate(const GeneratorOptions& options); }
namespace forest { Scene generate(const GeneratorOptions& options); }
namespace shadow_wall { Scene generate(const GeneratorOptions& options); }
namespace displacement { Scene generate(const GeneratorOptions& options); }

}  // namespace razor::generators
