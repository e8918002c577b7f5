// Farthest point sampling (FPS) on a float xyz array, torch-free.
//
//   std::vector<int64_t> farthest_point_sampling(xyz, count, k, start = 0)
//     xyz    count x 3 floats, row-major (x0 y0 z0 x1 y1 z1 ...)
//     k      number of points to select, 0 <= k <= count
//     start  index of the first selected point
//   returns k indices in selection order: idx[0] = start, then each next index is the point whose
//   squared distance to the already selected set is largest (the lowest index wins a tie).
//
// Reproduces the CPU kernel of torch_cluster's `fps` (random_start=False) number for number:
// squared distances (dx*dx + dy*dy) + dz*dz in float32, a running minimum over the selected set,
// first-occurrence argmax. A batch of point sets is handled by calling it once per item.
// Cost O(count * k): per selected point one vectorised pass (SSE2; scalar elsewhere) over
// structure-of-arrays coordinates updates the minimum distances and their maximum, then a short
// scan finds the first index holding it. 8192 -> 2048 points takes about 20 ms on one core.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace vecset::geometry {

std::vector<int64_t> farthest_point_sampling(const float* xyz, size_t count, size_t k,
                                             size_t start = 0);

}  // namespace vecset::geometry
