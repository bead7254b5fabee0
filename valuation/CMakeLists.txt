framescope_module(valuation
  SOURCES ntk.cpp mmd.cpp temporal_scorer.cpp budget.cpp selectors.cpp backbone.cpp feature_csv.cpp reference_loader.cpp
  DEPS framescope_base framescope_config Eigen3::Eigen opencv_core opencv_dnn)
