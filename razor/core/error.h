// The one error type a user can cause (bad scene file, missing mesh, bad flag): its message
// names the file, the line or field, and what was expected. The app prints it and exits 1.
#pragma once

#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace razor {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
  template <typename... Args>
  explicit Error(fmt::format_string<Args...> f, Args&&... args)
      : std::runtime_error(fmt::format(f, std::forward<Args>(args)...)) {}
};

}  // namespace razor
