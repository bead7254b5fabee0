framescope_test(valuation_test
  SOURCES ntk_test.cpp temporal_scorer_test.cpp mmd_test.cpp selector_test.cpp feature_csv_test.cpp
  LIBS framescope_valuation LABELS unit)
# Its own binary: it counts every allocation of the process.
framescope_test(valuation_long_stream_test SOURCES long_stream_test.cpp
  LIBS framescope_valuation framescope_alloc_counter LABELS unit)
framescope_test(valuation_backbone_test SOURCES backbone_test.cpp LIBS framescope_valuation framescope_hal
  LABELS unit)
