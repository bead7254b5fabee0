add_executable(framescopectl main.cpp gallery.cpp)
target_link_libraries(framescopectl PRIVATE framescope_ipc framescope_config framescope_store
  opencv_imgcodecs opencv_imgproc framescope_warnings)
install(TARGETS framescopectl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
