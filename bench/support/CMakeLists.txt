#An OBJECT library : the replacement operator new must be linked into the
#executable itself, never dropped by the linker as an unused archive member.
add_library(framescope_alloc_counter OBJECT alloc_counter.cpp)
    target_include_directories(framescope_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
        target_link_libraries(framescope_alloc_counter PRIVATE framescope_warnings)
