find_package(SQLite3 REQUIRED)
framescope_module(store SOURCES store.cpp upload_queue.cpp model_registry.cpp sqlite.cpp lifecycle.cpp disk_reserve.cpp
  store_view.cpp DEPS framescope_base framescope_config)
target_link_libraries(framescope_store PRIVATE SQLite::SQLite3)
