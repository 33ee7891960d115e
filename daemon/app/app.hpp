#pragma once
/// @file app.hpp
/// @brief magcald's composition root: the only place that names concrete classes. Set-up order
/// and what each part owns are in daemon/app/README.md; one sample's path in daemon/README.md.

#include "app/run_options.hpp"

namespace magcal::daemon {

/// The daemon: set up, run until stopped (signal, --duration, --orbits, end of scenario), tear
/// down. Returns the process exit code.
int runMagcald(const RunOptions& opt);

}  // namespace magcal::daemon
