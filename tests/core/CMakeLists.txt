add_executable(test_core
  main.cpp test_rng.cpp test_camera.cpp test_image_io.cpp test_scene_loader.cpp
  test_accel.cpp test_bsdf.cpp test_bsdf_models.cpp test_path_tracer.cpp test_vcm.cpp test_vcm_mis.cpp test_envmap.cpp
  test_shading.cpp test_sky.cpp test_texture.cpp test_scenes.cpp test_inputs.cpp
  test_mesh_formats.cpp test_smooth_normals.cpp test_convergence.cpp)
target_include_directories(test_core PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_core PRIVATE lumenfarm::core Catch2::Catch2 ZLIB::ZLIB
  lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(test_core PRIVATE
  LUMENFARM_TEST_SCENES="${PROJECT_SOURCE_DIR}/tests/scenes"
  LUMENFARM_SCENES="${PROJECT_SOURCE_DIR}/scenes"
  LUMENFARM_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/core/data")
catch_discover_tests(test_core PROPERTIES TIMEOUT 300)
# Every algorithm on the analytic scenes, and the light set and hash grid on their own.
target_sources(test_core PRIVATE test_integrators.cpp test_lights.cpp test_hash_grid.cpp)
# The 32-byte light vertex of BPT and VCM.
target_sources(test_core PRIVATE test_vcm_light_vertex.cpp)
# The streamed camera pass of BPT and VCM: a path's estimate is its own.
target_sources(test_core PRIVATE test_vcm_camera.cpp)
# The BSDF at a fixed direction (merging) against the separate evaluations.
target_sources(test_core PRIVATE test_bsdf_at_wo.cpp)
