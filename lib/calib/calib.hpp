#pragma once
/// @file calib.hpp
/// @brief Umbrella header of lib/calib: models, estimators, screening, metrics and the bound.

#include "calib/bootstrap.hpp"
#include "calib/fisher.hpp"
#include "calib/metrics.hpp"
#include "calib/nlls.hpp"
#include "calib/params.hpp"
#include "calib/rls.hpp"
#include "calib/screening.hpp"
#include "calib/sgd.hpp"
#include "calib/training_window.hpp"
#include "calib/twostep.hpp"
#include "calib/types.hpp"
#include "calib/uncertainty.hpp"
