# Tests mirror src/: tests/<layer>/*_test.cpp (tests/research/<layer> for the research tier), one
# executable per layer. Test names carry their
# tier as a label: unit (fast, no data), parity (golden data), e2e (whole commands).
include(GoogleTest)
# The time limit of each GoogleTest test (scripts/sanitize.sh raises it: the sanitizers slow the
# tiny-model e2e tests down several times).
set(VECSET_TEST_TIMEOUT 1200 CACHE STRING "seconds each GoogleTest test may run")
# One discovery per tier, each with its label (a test of another prefix is discovered unlabelled),
# so that `ctest -L unit` runs the Unit* tests of every program.
function(vecset_discover target)
  foreach(tier Unit Parity E2E)
    string(TOLOWER ${tier} label)
    gtest_discover_tests(${target} TEST_FILTER "${tier}*" DISCOVERY_TIMEOUT 120
                         PROPERTIES TIMEOUT ${VECSET_TEST_TIMEOUT} LABELS ${label})
  endforeach()
  gtest_discover_tests(${target} TEST_FILTER "-Unit*:Parity*:E2E*" DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT ${VECSET_TEST_TIMEOUT})
endfunction()

function(vecset_test_dir folder)
  get_filename_component(layer ${folder} NAME)
  file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(NOT _srcs)
    return()
  endif()
  add_executable(test_${layer} ${_srcs} ${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp)
  # Tests of the layers below io read and write their fixtures with it.
  target_link_libraries(test_${layer} PRIVATE vecset_${layer} vecset_io GTest::gtest GTest::gmock)
  target_include_directories(test_${layer} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(test_${layer} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  # -fPIC (not -fPIE) so that the shared precompiled header of the libraries stays valid.
  target_compile_options(test_${layer} PRIVATE -fPIC)
  vecset_use_pch(test_${layer} UNITY)
  target_compile_definitions(test_${layer} PRIVATE
    VECSET_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
    VECSET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    VECSET_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    VECSET_BINARY="${PROJECT_BINARY_DIR}/vecset")
  # Labels come from the test-suite name prefix: Unit*, Parity*, E2E* (vecset_discover).
  vecset_discover(test_${layer})
endfunction()
foreach(folder core geometry io render model sampling texture edit research/toy research/eval
               research/train)
  vecset_test_dir(${folder})
endforeach()

# The public library as a host program sees it: <vecset/...> headers only, libvecset.so only (no
# precompiled LibTorch header, no src/ include path).
add_executable(test_api ${CMAKE_CURRENT_SOURCE_DIR}/api/api_test.cpp
                        ${CMAKE_CURRENT_SOURCE_DIR}/api/api_main.cpp)
target_link_libraries(test_api PRIVATE vecset_shared GTest::gtest)
target_compile_options(test_api PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_compile_definitions(test_api PRIVATE VECSET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
vecset_discover(test_api)

# The installed package: cmake --install into a fresh prefix, the exported symbols, and
# examples/consumer built against it with find_package(vecset).
add_test(NAME E2EPackage.TheInstalledLibraryBuildsAndRunsAProgramOutsideTheTree
         COMMAND bash ${PROJECT_SOURCE_DIR}/tests/package/install_test.sh ${PROJECT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(E2EPackage.TheInstalledLibraryBuildsAndRunsAProgramOutsideTheTree
                     PROPERTIES LABELS e2e TIMEOUT 900)

# The GPU machine scripts on this machine (tests/scripts/gpu_scripts_test.sh): build-cuda.sh
# --check-only names what a CUDA build lacks and configures nothing; gpu-bench.sh --cpu-smoke
# writes a complete JSON of its measurements at reduced sizes.
add_test(NAME E2EScripts.TheGpuScriptsCheckAndSmokeOnACpu
         COMMAND bash ${PROJECT_SOURCE_DIR}/tests/scripts/gpu_scripts_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(E2EScripts.TheGpuScriptsCheckAndSmokeOnACpu PROPERTIES LABELS e2e TIMEOUT 600)

# The layer graph (scripts/check_layers.py): every include points down it, and the check fails on
# a tree with deliberate upward includes.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME UnitLayers.EveryIncludePointsDownTheGraph
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layers.py
                 ${PROJECT_SOURCE_DIR})
add_test(NAME UnitLayers.TheCheckFailsOnUpwardIncludes
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layers.py --self-test)
set_tests_properties(UnitLayers.EveryIncludePointsDownTheGraph
                     UnitLayers.TheCheckFailsOnUpwardIncludes PROPERTIES LABELS unit)

# Every fuzz target's seeds and regressions replayed through the target itself, without fuzzing
# (fuzz/replay_main.cpp; fuzz/README.md): a crash or an escaping exception fails the test.
foreach(target ply obj glb image safetensors config toycase)
  set(_inputs ${target})
  add_executable(fuzz_replay_${target} ${PROJECT_SOURCE_DIR}/fuzz/${target}_fuzz.cpp
                                        ${PROJECT_SOURCE_DIR}/fuzz/replay_main.cpp)
  target_link_libraries(fuzz_replay_${target} PRIVATE vecset_sampling vecset_toy)
  set(_dirs)
  foreach(kind seeds regressions)
    if(EXISTS ${PROJECT_SOURCE_DIR}/fuzz/${kind}/${_inputs})
      list(APPEND _dirs ${PROJECT_SOURCE_DIR}/fuzz/${kind}/${_inputs})
    endif()
  endforeach()
  add_test(NAME UnitFuzzReplay.${target} COMMAND fuzz_replay_${target} ${_dirs})
  set_tests_properties(UnitFuzzReplay.${target} PROPERTIES LABELS unit TIMEOUT 300)
endforeach()

# The server's request checks (fuzz/serve_fuzz.cpp) replayed the same way; its libFuzzer build
# is fuzz/build_over_library.sh, over this build's libraries.
if(TARGET vecset_serve)
  add_executable(fuzz_replay_serve ${PROJECT_SOURCE_DIR}/fuzz/serve_fuzz.cpp
                                   ${PROJECT_SOURCE_DIR}/fuzz/replay_main.cpp)
  target_include_directories(fuzz_replay_serve PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(fuzz_replay_serve PRIVATE vecset_serve vecset_core)
  add_test(NAME UnitFuzzReplay.serve COMMAND fuzz_replay_serve ${PROJECT_SOURCE_DIR}/fuzz/seeds/serve)
  set_tests_properties(UnitFuzzReplay.serve PROPERTIES LABELS unit TIMEOUT 300)
endif()

# The benchmark files (fuzz/bench_fuzz.cpp) replayed the same way; its libFuzzer build is
# fuzz/build_over_library.sh too.
add_executable(fuzz_replay_bench ${PROJECT_SOURCE_DIR}/fuzz/bench_fuzz.cpp
                                 ${PROJECT_SOURCE_DIR}/fuzz/replay_main.cpp)
target_link_libraries(fuzz_replay_bench PRIVATE vecset_eval)
add_test(NAME UnitFuzzReplay.bench COMMAND fuzz_replay_bench ${PROJECT_SOURCE_DIR}/fuzz/seeds/bench
                                           ${PROJECT_SOURCE_DIR}/fuzz/regressions/bench)
set_tests_properties(UnitFuzzReplay.bench PROPERTIES LABELS unit TIMEOUT 300)

# Bad and hostile inputs against the program on the bundled model (tests/robustness/bad_inputs.py;
# the table of docs/robustness.md): each case's exit code and message, and no file written.
add_test(NAME E2EBadInputs.EveryCaseIsRefusedWithItsCodeAndWritesNothing
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/robustness/bad_inputs.py
                 ${PROJECT_BINARY_DIR}/vecset ${PROJECT_SOURCE_DIR}/models/vecset-tiny)
set_tests_properties(E2EBadInputs.EveryCaseIsRefusedWithItsCodeAndWritesNothing PROPERTIES
                     LABELS e2e SKIP_RETURN_CODE 77 TIMEOUT 600)

# vecset serve under faults (tests/robustness/serve_faults.py): killed during a job and restarted,
# clients that leave mid-upload and mid event stream, and a bounded flood of bad requests on
# 127.0.0.1 with the server's memory read before and after.
if(TARGET vecset_serve)
  add_test(NAME E2EServeFaults.KilledJobsClientsThatLeaveAndABadRequestFloodLeaveTheServerWhole
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/robustness/serve_faults.py
                   ${PROJECT_BINARY_DIR}/vecset ${PROJECT_SOURCE_DIR}/models/vecset-tiny)
  set_tests_properties(E2EServeFaults.KilledJobsClientsThatLeaveAndABadRequestFloodLeaveTheServerWhole
                       PROPERTIES LABELS e2e SKIP_RETURN_CODE 77 TIMEOUT 900)
endif()

# Outputs that cannot be written (tests/robustness/disk_faults.py): a file-size limit, a full
# 16 KB tmpfs and a read-only one (the two mounts where root may mount) under render, roundtrip
# and edit: exit 1 naming the output and the reason, nothing left, the inputs unchanged.
add_test(NAME E2EDiskFaults.AnOutputThatCannotBeWrittenIsNamedAndNothingIsLeft
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/robustness/disk_faults.py
                 ${PROJECT_BINARY_DIR}/vecset ${PROJECT_SOURCE_DIR}/models/vecset-tiny)
set_tests_properties(E2EDiskFaults.AnOutputThatCannotBeWrittenIsNamedAndNothingIsLeft PROPERTIES
                     LABELS e2e TIMEOUT 600)

# SIGKILL at random points of a bench run and of an edit (tests/robustness/kill_resume.py): no
# file cut short under its final name, and the resumed run gives the uninterrupted run's figures.
add_test(NAME E2EKillResume.AKilledRunLeavesNoCutFileAndResumesToTheSameFigures
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/robustness/kill_resume.py
                 ${PROJECT_BINARY_DIR}/vecset ${PROJECT_SOURCE_DIR}/models/vecset-tiny)
set_tests_properties(E2EKillResume.AKilledRunLeavesNoCutFileAndResumesToTheSameFigures PROPERTIES
                     LABELS e2e TIMEOUT 900)

# vecset serve (apps/serve): the HTTP API in process, on 127.0.0.1.
if(TARGET vecset_serve)
  add_executable(test_serve ${CMAKE_CURRENT_SOURCE_DIR}/serve/serve_test.cpp
                            ${CMAKE_CURRENT_SOURCE_DIR}/api/api_main.cpp)
  target_link_libraries(test_serve PRIVATE vecset_serve GTest::gtest)
  target_compile_options(test_serve PRIVATE -Wall -Wextra -Wno-unused-parameter)
  target_compile_definitions(test_serve PRIVATE VECSET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  vecset_discover(test_serve)

  # The web editor in a real headless Chromium (tests/browser/run.sh; scripts/setup-web.sh
  # installs Chromium and the npm packages).
  add_test(NAME Browser.TheEditorDoesAWholeEditInChromium
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh ${PROJECT_BINARY_DIR}/vecset
                   ${PROJECT_SOURCE_DIR}/models/vecset-tiny ${PROJECT_BINARY_DIR}/browser-artefacts)
  set_tests_properties(Browser.TheEditorDoesAWholeEditInChromium PROPERTIES LABELS browser
                       TIMEOUT 1200)

  # The Blender add-on (integrations/blender): its HTTP client against a live server, and the
  # add-on in a headless Blender (scripts/setup-blender.sh installs Debian's blender).
  add_test(NAME Blender.ClientAgainstServe
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/blender/test_client.py
                   ${PROJECT_BINARY_DIR}/vecset ${PROJECT_SOURCE_DIR}/models/vecset-tiny)
  set_tests_properties(Blender.ClientAgainstServe PROPERTIES LABELS blender TIMEOUT 1200)
  add_test(NAME Blender.AddonDoesAWholeEditInBlender
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/blender/run_blender_test.sh
                   ${PROJECT_BINARY_DIR}/vecset ${PROJECT_SOURCE_DIR}/models/vecset-tiny
                   ${PROJECT_BINARY_DIR}/blender-artefacts)
  set_tests_properties(Blender.AddonDoesAWholeEditInBlender PROPERTIES LABELS blender TIMEOUT 1200)
endif()

# vecset bench slurm / bench merge against a real one-node Slurm started by the test
# (scripts/setup-slurm.sh installs slurm-wlm and munge; exit 77: skipped, with its reason).
add_test(NAME Slurm.TheArrayMergesToTheSingleRunAndResumesAfterACancel
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/research/slurm/run_slurm_test.sh
                 ${PROJECT_BINARY_DIR}/vecset ${PROJECT_BINARY_DIR}/slurm-artefacts)
set_tests_properties(Slurm.TheArrayMergesToTheSingleRunAndResumesAfterACancel PROPERTIES
                     LABELS slurm SKIP_RETURN_CODE 77 TIMEOUT 1800)
