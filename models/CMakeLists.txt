# Two libraries, so that what serves a model carries nothing of what makes one:
# gsh_runtime: the model bundle (read and written here only) and ClassifyCloud; the server links
#   this alone.
# gsh_training: the data-set scan, the feature cache, training and evaluation; the trainer and
#   evaluator executables (src/*_main.cpp) build on it.
# The layering test (tests/layering_test.sh) fails when a forbidden include appears.
add_library(gsh_runtime STATIC src/bundle.cpp src/classify.cpp)
target_include_directories(gsh_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gsh_runtime PUBLIC gsh_core PRIVATE gsh_proto)
set_target_properties(gsh_runtime PROPERTIES POSITION_INDEPENDENT_CODE ON)
gsh_target_warnings(gsh_runtime)

# gsh_training also holds what makes a codebook and an SVM (k-means, libsvm's solver, the grid
# searches); core keeps only what serves them, and starts no threads.
add_library(gsh_training STATIC src/codebook_training.cpp src/dataset.cpp src/evaluation.cpp
  src/feature_cache.cpp src/linear_svm.cpp src/svm_training.cpp src/training.cpp)
target_link_libraries(gsh_training PUBLIC gsh_runtime gsh_core gsh_io PRIVATE gsh_proto ${GSH_LIBSVM})
target_include_directories(gsh_training SYSTEM PRIVATE ${GSH_LIBSVM_INCLUDE})
target_compile_definitions(gsh_training PRIVATE GSH_VERSION="${PROJECT_VERSION}")
set_target_properties(gsh_training PROPERTIES POSITION_INDEPENDENT_CODE ON)
gsh_target_warnings(gsh_training)

find_package(CLI11 CONFIG REQUIRED)
add_executable(gsh-train src/train_main.cpp)
target_link_libraries(gsh-train PRIVATE gsh_training gsh_io gsh::pcl_core CLI11::CLI11)
set_target_properties(gsh-train PROPERTIES OUTPUT_NAME gsh-train)
gsh_target_warnings(gsh-train)

add_executable(gsh-eval src/eval_main.cpp)
target_link_libraries(gsh-eval PRIVATE gsh_training gsh_io gsh::pcl_core CLI11::CLI11)
set_target_properties(gsh-eval PROPERTIES OUTPUT_NAME gsh-eval)
gsh_target_warnings(gsh-eval)
