# Replay acceptance tests on small simulated files (lib/sim called directly), and a helper
# program that writes a simulated CSV for manual runs and the pipeline benchmark.
add_executable(replay_make_sim_csv make_sim_csv.cpp)
target_link_libraries(replay_make_sim_csv PRIVATE magcal_sim magcal_telemetry)
target_include_directories(replay_make_sim_csv PRIVATE ${PROJECT_SOURCE_DIR}/tools)  # replay/sim_frames.hpp
target_compile_definitions(replay_make_sim_csv PRIVATE MAGCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
magcal_warnings(replay_make_sim_csv)

magcal_add_gtest(NAME replay_acceptance_test SOURCES replay_acceptance_test.cpp
  LIBS magcal_replay magcal_sim magcal_telemetry nlohmann_json::nlohmann_json
  LABELS integration TIMEOUT 120)

# The cold start: `magcal simulate boom-cold` then `magcal replay` with no start set (the
# acceptance), the start-set path, degenerate data as errors, undetermined parameters printed.
magcal_add_gtest(NAME replay_coldstart_test SOURCES replay_coldstart_test.cpp
  LIBS magcal_replay magcal_sim magcal_telemetry nlohmann_json::nlohmann_json
  LABELS integration TIMEOUT 120)
add_dependencies(replay_coldstart_test magcal)
target_compile_definitions(replay_coldstart_test PRIVATE MAGCAL_CLI="$<TARGET_FILE:magcal>")
# --segments and --methods ekf on a step-change recording.
magcal_add_gtest(NAME replay_segments_test SOURCES replay_segments_test.cpp
  LIBS magcal_replay magcal_sim magcal_telemetry
  LABELS integration TIMEOUT 120)
