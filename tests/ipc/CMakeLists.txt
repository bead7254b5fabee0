framescope_test(ipc_spsc_ring_test SOURCES spsc_ring_test.cpp frame_pool_test.cpp LIBS framescope_ipc LABELS unit)
framescope_test(ipc_spsc_ring_stress_test SOURCES spsc_ring_stress_test.cpp LIBS framescope_ipc
  LABELS "concurrency;unit")
framescope_test(ipc_control_protocol_test SOURCES control_protocol_test.cpp LIBS framescope_ipc
  LABELS unit)
