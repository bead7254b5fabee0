# The unit and the journal catalog, checked with systemd-analyze and journalctl.
add_test(NAME packaging_unit_test
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/unit_test.sh ${PROJECT_SOURCE_DIR} $<TARGET_FILE:framescoped>
  $<TARGET_FILE:framescope-oracle>)
set_tests_properties(packaging_unit_test PROPERTIES LABELS unit TIMEOUT 120)
