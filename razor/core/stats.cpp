#include "razor/core/stats.h"

#include <sys/resource.h>
#include <unistd.h>

#include <fstream>
#include <thread>

namespace razor {

uint64_t& lazyBuildCycles() {
  thread_local uint64_t cycles = 0;
  return cycles;
}

int& LazyBuildClock::depth() {
  thread_local int d = 0;
  return d;
}


uint64_t peakResidentBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return uint64_t(usage.ru_maxrss) * 1024;  // Linux reports KiB
}

uint64_t availableMemoryBytes() {
  // MemAvailable counts what the kernel can hand out without swapping (free memory and
  // reclaimable caches); without it, all physical memory.
  std::ifstream in("/proc/meminfo");
  std::string key;
  uint64_t kib = 0;
  std::string unit;
  while (in >> key >> kib >> unit)
    if (key == "MemAvailable:") return kib * 1024;
  const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGE_SIZE);
  return pages > 0 && pageSize > 0 ? uint64_t(pages) * uint64_t(pageSize) : UINT64_MAX;
}

std::string cpuModelName() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      auto colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
    }
  return "unknown";
}

int logicalCores() { return int(std::max(1u, std::thread::hardware_concurrency())); }

}  // namespace razor
