framescope_test(learning_test
  SOURCES average_precision_test.cpp replay_test.cpp head_test.cpp head_gradient_test.cpp trainer_test.cpp
    detection_cadence_test.cpp idle_monitor_test.cpp promotion_test.cpp
  LIBS framescope_learning LABELS unit)
framescope_test(training_set_test SOURCES training_set_test.cpp
  LIBS framescope_learning opencv_imgcodecs LABELS unit)
framescope_test(pretrained_head_test SOURCES pretrained_head_test.cpp
  LIBS framescope_learning framescope_oracle framescope_valuation opencv_videoio LABELS unit)
