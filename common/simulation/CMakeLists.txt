octcal_library(simulation SOURCES random.cc oct_renderer.cc simulated_world.cc simulate_dataset.cc
               scene_variety.cc scanner_profile.cc
               DEPS octcal::volume octcal::distortion octcal::io Threads::Threads)
octcal_test(simulation_test SOURCES oct_renderer_test.cc simulated_world_test.cc scene_variety_test.cc scanner_profile_test.cc
            DEPS octcal::simulation)
