geosem_auto_module(core DEPS Eigen3::Eigen Threads::Threads TBB::tbb)
