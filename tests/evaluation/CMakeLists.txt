framescope_test(transform_test SOURCES transform_test.cpp LIBS framescope_evaluation LABELS unit)
framescope_test(scenario_test SOURCES scenario_test.cpp LIBS framescope_evaluation LABELS unit)
framescope_test(bdd100k_test SOURCES bdd100k_test.cpp
  LIBS framescope_evaluation opencv_imgcodecs opencv_imgproc opencv_videoio nlohmann_json::nlohmann_json
  LABELS unit)
framescope_test(eval_parts_test SOURCES eval_parts_test.cpp LIBS framescope_evaluation LABELS unit)
