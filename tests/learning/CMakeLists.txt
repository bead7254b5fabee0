framescope_test(learning_test
  SOURCES average_precision_test.cpp replay_test.cpp head_test.cpp trainer_test.cpp
  LIBS framescope_learning LABELS unit)
