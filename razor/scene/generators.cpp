#include "razor/scene/generators.h"

#include <string>
#include <utility>
#include <vector>

#include "razor/core/error.h"
#include "razor/scene/generators/scenes.h"

namespace razor {

namespace {

// The registry: every generated scene by name (each one's file: razor/scene/generators/).
using Generator = Scene (*)(const GeneratorOptions&);

const std::vector<std::pair<std::string, Generator>>& registry() {
  static const std::vector<std::pair<std::string, Generator>> table{
      {"courtyard", generators::courtyard::generate},
      {"forest", generators::forest::generate},
      {"shadow_wall", generators::shadow_wall::generate},
      {"displacement", generators::displacement::generate},
  };
  return table;
}

}  // namespace

std::vector<std::string> generatorNames() {
  std::vector<std::string> names;
  for (const auto& [name, generator] : registry()) names.push_back(name);
  return names;
}

bool isGeneratorName(const std::string& name) {
  for (const auto& [known, generator] : registry())
    if (known == name) return true;
  return false;
}

Scene generateScene(const std::string& name, const GeneratorOptions& options) {
  for (const auto& [known, generator] : registry()) {
    if (known != name) continue;
    if (options.size < 1 || options.size > kMaxGeneratorSize)
      throw Error("scene generator '{}': size {} is out of range (1..{})", name, options.size,
                  kMaxGeneratorSize);
    return generator(options);
  }
  std::string valid;
  for (const std::string& known : generatorNames()) valid += (valid.empty() ? "" : ", ") + known;
  throw Error("unknown scene generator '{}' (valid: {})", name, valid);
}

}  // namespace razor
