# lib/calib unit tests. The counting operator new lives in its own executable so it does not
# interfere with the others.
magcal_add_gtest(NAME calib_test
  SOURCES estimators_test.cpp montecarlo_test.cpp sgd_paper_test.cpp robustness_test.cpp
          params_test.cpp screening_metrics_test.cpp extras_test.cpp
  LIBS magcal_calib LABELS unit)
magcal_add_gtest(NAME calib_no_alloc_test SOURCES no_alloc_test.cpp
                 LIBS magcal_calib magcal_test_counting_allocator LABELS unit)
# SgdConfig::recordLoss (per-epoch loss for the replay's plot); own target: builds in seconds.
magcal_add_gtest(NAME calib_sgd_loss_test SOURCES sgd_loss_test.cpp LIBS magcal_calib LABELS unit)
# rls with housekeeping terms (RlsHk::ESTIMATE, rls_hk.hpp): truth, NEES, bias without hk.
magcal_add_gtest(NAME calib_rls_hk_test SOURCES rls_hk_test.cpp LIBS magcal_calib LABELS unit)
# The start-free cold start (bootstrap.hpp) and uncertainty on every estimator (uncertainty.hpp,
# undetermined directions, sgd σ, the covariance of B_C).
magcal_add_gtest(NAME calib_coldstart_test SOURCES bootstrap_test.cpp uncertainty_test.cpp
                 LIBS magcal_calib LABELS unit)
# Calls lib/sim and lib/field: the boom-cold acceptance (no start set) and the correlated-error
# Monte-Carlo of the reported covariance.
if(TARGET magcal_sim AND TARGET magcal_field)
  magcal_add_gtest(NAME calib_sim_acceptance_test
                   SOURCES boom_cold_test.cpp correlated_mc_test.cpp
                   LIBS magcal_calib magcal_sim magcal_field magcal_geo magcal_test_support
                   LABELS unit TIMEOUT 300)
endif()
# ekf (efficiency, NEES, hk, checkpoint, process noise) and the change detector's maths.
magcal_add_gtest(NAME calib_ekf_test SOURCES ekf_test.cpp change_detector_test.cpp
                 LIBS magcal_calib LABELS unit)
# TrainingWindow (the daemon's σ of a streaming set at its final point); counting allocator.
magcal_add_gtest(NAME calib_training_window_test SOURCES training_window_test.cpp
                 LIBS magcal_calib magcal_test_counting_allocator LABELS unit)
magcal_add_gtest(NAME calib_ekf_no_alloc_test SOURCES ekf_no_alloc_test.cpp
                 LIBS magcal_calib magcal_test_counting_allocator LABELS unit)
