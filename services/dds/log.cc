#include "services/dds/log.h"

#include <memory>

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

namespace octcal::dds {

spdlog::logger& Log() {
  static const std::shared_ptr<spdlog::logger> stderr_logger = spdlog::stderr_logger_mt("octcal dds");
  const auto& main = spdlog::default_logger();
  return main->name().empty() ? *stderr_logger : *main;
}

}  // namespace octcal::dds
