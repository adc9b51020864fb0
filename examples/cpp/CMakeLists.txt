# The C++ examples, built against an installed restir (find_package(restir)).
#
#   cmake -S examples/cpp -B build-examples -DCMAKE_PREFIX_PATH=/usr/local
#   cmake --build build-examples
cmake_minimum_required(VERSION 3.16)
project(restir_examples LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(restir 0.1 REQUIRED)

foreach(example render_gltf from_arrays restir_options misuse)
  add_executable(${example} ${example}.cpp)
  target_link_libraries(${example} PRIVATE restir::restir)
  target_compile_options(${example} PRIVATE -Wall -Wextra -Werror)
endforeach()
