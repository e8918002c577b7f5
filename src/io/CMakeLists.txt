# Mesh I/O (io/mesh_io.h) reads and writes the geometry layer's mesh type.
vecset_library(NAME io DEPS vecset_geometry)
# glTF is read by tinygltf in every build: Debian's shared libtinygltf when present, else its
# single header compiled here (libtinygltf-dev's tiny_gltf.h, with nlohmann_json; a runtime-only
# machine can take it from the same .deb). Writing .glb needs no library.
find_path(VECSET_TINYGLTF_HEADER tiny_gltf.h PATHS ${VECSET_THIRD_PARTY_INCLUDE})
if(TARGET TinyGLTF::TinyGLTF)
  target_link_libraries(vecset_io PRIVATE TinyGLTF::TinyGLTF)
elseif(VECSET_TINYGLTF_HEADER)
  target_include_directories(vecset_io SYSTEM PRIVATE ${VECSET_TINYGLTF_HEADER})
  target_compile_definitions(vecset_io PRIVATE VECSET_TINYGLTF_IMPLEMENTATION=1)
else()
  message(FATAL_ERROR "vecset needs tinygltf to read .glb/.gltf: install libtinygltf-dev (or put "
                      "tiny_gltf.h in one of VECSET_THIRD_PARTY_INCLUDE: ${VECSET_THIRD_PARTY_INCLUDE})")
endif()
# OBJ/PLY/STL/OFF via assimp (not in runtime-only builds).
if(VECSET_HAVE_ASSIMP AND TARGET assimp::assimp)
  target_link_libraries(vecset_io PRIVATE assimp::assimp)
  target_compile_definitions(vecset_io PRIVATE VECSET_HAVE_ASSIMP=1)
endif()
