// The hard-case suite: one registry of the cases by name (`razor verify all`, `--only`), each
// run under one guard (a case that throws is a crash, counted and named), and their summary.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "razor/scene/scene.h"
#include "razor/verify/cases.h"

namespace razor::verify {

struct SuiteOptions {
  int rays = 4000;          // per ray experiment (per closed shape and placement)
  std::string corpusDir;    // empty: the corpus case is skipped
  std::vector<std::string> only;  // case names to run; empty: all
};
// The names of the cases runAll runs, in order.
std::vector<std::string> caseNames();
// Runs every case in order; `progress` (optional) is told each case's name before it runs.
std::vector<CaseResult> runAll(const SuiteOptions& options,
                               const std::function<void(const std::string&)>& progress = {});
nlohmann::json suiteJson(const std::vector<CaseResult>& results);
std::string suiteTable(const std::vector<CaseResult>& results);


}  // namespace razor::verify
