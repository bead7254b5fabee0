framescope_test(models_test SOURCES models_test.cpp LIBS opencv_dnn opencv_videoio opencv_imgproc opencv_core
  LABELS unit)
