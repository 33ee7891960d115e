# Unit tests of the replay pipeline on small simulated files (split, screen counts by reason,
# report schema, atomic output) and of its progress line on a pseudo-terminal (runs the magcal
# binary under forkpty, so it depends on it).
magcal_add_gtest(NAME replay_unit_test SOURCES replay_unit_test.cpp
  LIBS magcal_replay magcal_sim magcal_telemetry nlohmann_json::nlohmann_json util
  LABELS unit TIMEOUT 120)
add_dependencies(replay_unit_test magcal)
target_compile_definitions(replay_unit_test PRIVATE MAGCAL_CLI="$<TARGET_FILE:magcal>")
# lib/calib's NLLS fixed-size accumulation against its generic path (see the file for why here).
magcal_add_gtest(NAME replay_nlls_fast_path_test SOURCES nlls_fast_path_test.cpp
  LIBS magcal_calib LABELS unit)
# One test per unit of the replay pipeline (tools/replay: ingest, split, fit, report), on
# hand-made rows and small hand-written files.
magcal_add_gtest(NAME replay_split_test SOURCES split_test.cpp LIBS magcal_replay LABELS unit)
magcal_add_gtest(NAME replay_fit_test SOURCES fit_test.cpp LIBS magcal_replay magcal_calib
  LABELS unit)
magcal_add_gtest(NAME replay_report_test SOURCES report_test.cpp
  LIBS magcal_replay magcal_calib nlohmann_json::nlohmann_json LABELS unit)
magcal_add_gtest(NAME replay_ingest_test SOURCES ingest_test.cpp
  LIBS magcal_replay magcal_calib magcal_field magcal_geo LABELS unit)
