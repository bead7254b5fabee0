framescope_test(store_test SOURCES store_test.cpp LIBS framescope_store LABELS unit)
framescope_test(upload_queue_test SOURCES upload_queue_test.cpp LIBS framescope_store
  LABELS unit)
framescope_test(model_registry_test SOURCES model_registry_test.cpp LIBS framescope_store
  LABELS unit)
framescope_test(store_lifecycle_test SOURCES lifecycle_test.cpp LIBS framescope_store
  LABELS unit)
