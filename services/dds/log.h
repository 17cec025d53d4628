#pragma once

/// @file
/// The logger of the DDS plumbing: the service's (service_main.h) in a service, else one on
/// stderr, so that a command line's stdout (its results, --json) never holds a log line.

#include <spdlog/logger.h>

namespace octcal::dds {

spdlog::logger& Log();

}  // namespace octcal::dds
