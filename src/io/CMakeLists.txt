# Mesh I/O (io/mesh_io.h) reads and writes the geometry layer's mesh type.
vecset_library(NAME io DEPS vecset_geometry)
# glTF: Debian's shared libtinygltf when present, else the single header compiled here, else the
# reader of our own (io/gltf_native.cpp); writing .glb needs no library.
find_path(VECSET_TINYGLTF_HEADER tiny_gltf.h PATHS ${VECSET_THIRD_PARTY_INCLUDE})
if(TARGET TinyGLTF::TinyGLTF)
  target_link_libraries(vecset_io PRIVATE TinyGLTF::TinyGLTF)
  target_compile_definitions(vecset_io PRIVATE VECSET_HAVE_TINYGLTF=1)
elseif(VECSET_TINYGLTF_HEADER)
  target_include_directories(vecset_io SYSTEM PRIVATE ${VECSET_TINYGLTF_HEADER})
  target_compile_definitions(vecset_io PRIVATE VECSET_HAVE_TINYGLTF=1
                             VECSET_TINYGLTF_IMPLEMENTATION=1)
else()
  message(STATUS "tinygltf not found: .glb/.gltf files are read by vecset's own parser")
endif()
# OBJ/PLY/STL/OFF via assimp (not in runtime-only builds).
if(VECSET_HAVE_ASSIMP AND TARGET assimp::assimp)
  target_link_libraries(vecset_io PRIVATE assimp::assimp)
  target_compile_definitions(vecset_io PRIVATE VECSET_HAVE_ASSIMP=1)
endif()
