// `razor verify`: the hard-case suite (razor/verify) as commands a user can run on their own
// meshes (`razor verify watertight MESH.obj ...`) or in full (`razor verify all ...`).
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace razor {

// Adds the `verify` subcommand and its own subcommands to `app`. After app.parse(), *run is
// set when `verify` was chosen: calling it runs the check and returns the exit code (0: every
// check passed; 3: a check failed). Bad input throws razor::Error, which main reports (exit 1).
void addVerifyCommands(CLI::App& app, std::function<int()>* run);

}  // namespace razor
