// Morphology for change masks: on images (erode/dilate with an elliptic structuring element, as
// OpenCV's MORPH_ELLIPSE) and on meshes (grow/shrink a vertex set over the vertex adjacency).
//
// Mesh adjacency joins vertices at bit-identical positions first (weld_groups), so that a mesh
// split along UV seams still behaves as one connected surface.
#pragma once

#include <cstdint>
#include <vector>

#include "core/image.h"
#include "geometry/mesh.h"

namespace vecset::texture {

// A binary structuring element of size k x k (k odd): the ellipse inscribed in the square, as
// cv::getStructuringElement(MORPH_ELLIPSE, {k, k}). Row-major, 1 where set.
std::vector<uint8_t> ellipse_kernel(int k);

// Binary erosion / dilation of a 1-channel mask (a pixel is set when value > 0.5), `iterations`
// times with a k x k ellipse. Pixels outside the image count as unset for dilation and as set for
// erosion (OpenCV's default border behaviour for both). Output values are 0 or 1.
Image erode(const Image& mask, int k, int iterations);
Image dilate(const Image& mask, int k, int iterations);

// Vertex groups: vertices at identical positions share a group id (0 .. groups - 1, in order of
// first appearance).
std::vector<int> weld_groups(const geometry::Mesh& mesh, int* groups);

// Adjacency of the weld groups (compressed rows, neighbours sorted and unique, no self loops).
struct Adjacency {
  std::vector<int> group;   // per vertex: its group
  std::vector<int> offset;  // groups + 1 entries
  std::vector<int> neighbours;
  int groups() const { return static_cast<int>(offset.size()) - 1; }
};
Adjacency mesh_adjacency(const geometry::Mesh& mesh);

// Grows (dilates) or shrinks (erodes) a per-vertex flag over the adjacency by `rings` rings. The
// flags of vertices in one group are made equal first (set when any member is set).
std::vector<uint8_t> grow(const Adjacency& adj, const std::vector<uint8_t>& flags, int rings);
std::vector<uint8_t> shrink(const Adjacency& adj, const std::vector<uint8_t>& flags, int rings);

}  // namespace vecset::texture
