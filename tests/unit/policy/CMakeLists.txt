# daemon/policy unit tests: bounds, manual/auto activation, rollback, observability gate,
# commands and idempotency, the A/B comparison against an offline recomputation.
magcal_add_gtest(NAME policy_test SOURCES policy_test.cpp LIBS magcal_policy magcal_calib
                 LABELS unit TIMEOUT 120)
# The counting operator new lives in its own executable.
magcal_add_gtest(NAME policy_no_alloc_test SOURCES no_alloc_test.cpp LIBS magcal_policy magcal_calib
                 LABELS unit)
