framescope_module(ipc SOURCES notifier.cpp DEPS framescope_base Threads::Threads)
