find_package(SQLite3 REQUIRED)
# store.cpp opens the store and adds frames; schema.cpp migrates;
# reconcile.cpp repairs after a crash; lifecycle.cpp is retention's side.
framescope_module(store SOURCES store.cpp schema.cpp reconcile.cpp reference_row.cpp statistics_row.cpp spool_dir.cpp
  upload_queue.cpp model_registry.cpp sqlite.cpp lifecycle.cpp disk_reserve.cpp store_view.cpp DEPS framescope_base framescope_config)
target_link_libraries(framescope_store PRIVATE SQLite::SQLite3)
