# magcal_replay: the `magcal replay` pipeline (read, reference, screen, split, fit, compare),
# its Markdown/JSON report and gnuplot plots. In tools/ because it does file I/O, runs a
# subprocess and uses threads, which lib/ may not.
find_package(Threads REQUIRED)
# One file per unit of the pipeline (README "Files"): options, ingest, split, fit, the report's
# figures; the row arithmetic they share; the text report, plots, truth file and the command.
add_library(magcal_replay STATIC pipeline.cpp options.cpp ingest.cpp split.cpp fit.cpp rows.cpp
            report_figures.cpp report.cpp plots.cpp replay.cpp truth.cpp)
target_include_directories(magcal_replay PUBLIC ${PROJECT_SOURCE_DIR}/tools)
target_link_libraries(magcal_replay PUBLIC magcal_core magcal_calib magcal_telemetry
                      PRIVATE magcal_geo magcal_field nlohmann_json::nlohmann_json Threads::Threads)
# The cold start (start-set check, bootstrap, screen against the first set).
target_sources(magcal_replay PRIVATE coldstart.cpp)
magcal_warnings(magcal_replay)
